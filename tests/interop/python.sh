#!/usr/bin/env bash
# The Python package (python/): built by maturin as one abi3 wheel over the
# release artifacts `cargo test --release` left (only pyo3 and the bindings
# compile here), installed into a virtual environment made here with pytest,
# numpy, pyarrow, pandas and matplotlib (failing if any cannot be installed),
# then its pytest suite against the command line's --json answers and
# docs/python.md's pasted output, and the ik benchmark printed beside the
# Rust one.
set -euo pipefail
cd "$(dirname "$0")/../.."

venv=target/python/venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import maturin, pytest, numpy, pyarrow, pandas, matplotlib' 2>/dev/null; then
  python3 -m venv "$venv" && "$venv/bin/pip" install -q "maturin>=1.7,<2" pytest numpy pyarrow pandas matplotlib \
    || { echo "error: could not install maturin, pytest, numpy, pyarrow, pandas and matplotlib"; exit 1; }
fi
rm -rf target/python/wheels
PYO3_PYTHON="$venv/bin/python" "$venv/bin/maturin" build --release --quiet \
  -m python/Cargo.toml -i "$venv/bin/python" -o target/python/wheels
"$venv/bin/pip" install -q --force-reinstall --no-deps target/python/wheels/needle_twin-*-abi3-*.whl
# From outside the source tree, so the installed wheel is what is tested.
"$venv/bin/python" -c 'import needle_twin, sys; print("needle_twin", needle_twin.__version__, "from", needle_twin.__file__)'
NEEDLE_TWIN_BIN="$PWD/target/release/needle-twin" "$venv/bin/python" -m pytest -q -p no:cacheprovider python/tests
"$venv/bin/python" python/bench/ik.py
