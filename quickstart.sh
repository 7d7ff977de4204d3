#!/usr/bin/env bash
# One command for a new machine: make .venv, install legswing (compiling the
# native core), and run the main job. Re-running reuses the environment.
set -euo pipefail
cd "$(dirname "$0")"
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test]'
out=$(mktemp -d "${TMPDIR:-/tmp}/legswing.XXXXXX")
.venv/bin/legswing replay examples/swing.csv --impl native --out "$out/replay.csv"
echo "output: $out/replay.csv"
