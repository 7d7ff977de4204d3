#!/usr/bin/env bash
# One command for a new machine: make .venv, install legswing (compiling the
# native core), and run the main job. Re-running reuses the environment.
set -euo pipefail
cd "$(dirname "$0")"
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test]'
# The main job: the firmware's own code swinging a simulated pendulum,
# recorded through a pseudo-terminal by `legswing log`, then verified.
.venv/bin/legswing twin --out runs "$@"
