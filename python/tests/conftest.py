"""Shared fixtures: the repository, the command line the package is checked
against, and a runner of it that returns its --json answer."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ASSETS = ROOT / "assets"


def cli_path() -> Path:
    given = os.environ.get("NEEDLE_TWIN_BIN")
    path = Path(given) if given else ROOT / "target" / "release" / "needle-twin"
    if not path.exists():
        pytest.exit(f"the command line is not built: {path} (cargo build --release, or set NEEDLE_TWIN_BIN)", 2)
    return path


@pytest.fixture(scope="session")
def cli():
    """``cli(*args)``: the command line's --json answer, run from the
    repository root; ``cli.fails(*args)``: its error and exit code."""
    exe = str(cli_path())

    class Cli:
        def __call__(self, *args):
            p = subprocess.run([exe, "--json", *map(str, args)], cwd=ROOT, capture_output=True, text=True)
            if p.returncode != 0:
                raise AssertionError(f"needle-twin {' '.join(map(str, args))} failed ({p.returncode}): {p.stderr}")
            return json.loads(p.stdout)

        def fails(self, *args):
            p = subprocess.run([exe, "--json", *map(str, args)], cwd=ROOT, capture_output=True, text=True)
            assert p.returncode != 0, f"needle-twin {' '.join(map(str, args))} succeeded"
            return json.loads(p.stdout.strip().splitlines()[-1]), p.returncode

    return Cli()


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    """The package is run from the repository root, as the command line is,
    so that relative paths mean the same to both."""
    monkeypatch.chdir(ROOT)
