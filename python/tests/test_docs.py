"""docs/python.md's pasted output is what its command prints: the noise
study of examples/python/noise_study.py, run as the document shows it,
line for line (the figure goes to a temporary folder, so its one line
names that file instead)."""

import re
import subprocess
import sys

from conftest import ROOT

COMMAND = "python examples/python/noise_study.py --out docs/screenshots/python-noise.png"


def pasted_output():
    """The `text` block that follows the command's `sh` block."""
    doc = (ROOT / "docs" / "python.md").read_text()
    m = re.search(r"```sh\n" + re.escape(COMMAND) + r"\n```\n\n```text\n(.*?)```", doc, re.S)
    assert m, f"docs/python.md no longer shows `{COMMAND}` followed by its output"
    return m.group(1)


def test_the_noise_study_prints_what_docs_python_md_shows(tmp_path):
    figure = tmp_path / "python-noise.png"
    p = subprocess.run(
        [sys.executable, "examples/python/noise_study.py", "--out", str(figure)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    assert figure.stat().st_size > 10_000
    printed = p.stdout.replace(f"figure: {figure}", "figure: docs/screenshots/python-noise.png")
    assert printed == pasted_output(), (
        "docs/python.md's noise study output is stale: paste what "
        f"`{COMMAND}` prints\n--- printed:\n{printed}"
    )
