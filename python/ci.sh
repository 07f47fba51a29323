#!/usr/bin/env bash
# CI for the Python binding, from a clean clone: a fresh virtual environment,
# the pinned tools of requirements-ci.txt, the package built from ./python by
# pip (maturin, release build, the committed Cargo.lock), then its tests.
# Needs python3 (3.10+) with venv and pip, the Rust toolchain, and access to
# PyPI and crates.io. Run from anywhere: `bash python/ci.sh`.
#
#   PYTHON=python3.12 bash python/ci.sh   # another interpreter
#   CI_VENV=/tmp/venv bash python/ci.sh   # another venv folder (it is recreated)
set -euo pipefail
cd "$(dirname "$0")"
start=$SECONDS

PYTHON=${PYTHON:-python3}
VENV=${CI_VENV:-.venv-ci}
rm -rf "$VENV"
"$PYTHON" -m venv "$VENV"
VENV=$(cd "$VENV" && pwd)
# maturin's PEP 517 hooks run the `maturin` executable found on PATH.
export PATH="$VENV/bin:$PATH"
"$VENV/bin/python" --version
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements-ci.txt
echo "ci.sh: tools installed ($((SECONDS - start)) s)"

# --no-build-isolation: build with the pinned maturin just installed.
# --locked: refuse to build if Cargo.lock is out of date.
MATURIN_PEP517_ARGS="--locked" \
    "$VENV/bin/python" -m pip install --disable-pip-version-check --no-build-isolation --no-deps .
echo "ci.sh: package built and installed ($((SECONDS - start)) s)"

# From outside the source folder, so that the installed package is imported.
(cd tests && "$VENV/bin/python" -c 'import underwater_nav, sys; print("testing", underwater_nav.__file__)')
"$VENV/bin/pytest" -q tests
echo "ci.sh: done in $((SECONDS - start)) s"
