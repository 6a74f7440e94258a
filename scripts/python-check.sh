#!/usr/bin/env bash
# CI: the Python package built and installed as a user installs it
# (`pip install ./python`, in a virtual environment that sees the system's
# packages, so that pyarrow is not downloaded again where it is installed),
# and its tests run against the CLI that `cargo test` built.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
python3 -m venv --system-site-packages "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "./python[test]"
UH1H_FIT_BIN="$PWD/target/debug/uh1h-fit" "$venv/bin/python" -m pytest -q python/tests
