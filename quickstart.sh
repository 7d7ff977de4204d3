#!/usr/bin/env bash
# One command for a new machine: make .venv, install legswing (compiling the
# native core), and run the main job. Re-running reuses the environment: the
# install is skipped while a hash of what it is built from (setup.py,
# pyproject.toml, platformio.ini, the firmware and binding sources) matches the
# stamp the last install left in .venv.
set -euo pipefail
cd "$(dirname "$0")"
stamp=.venv/.legswing-install-stamp
inputs_hash() {
  { echo "$(python3 --version 2>&1)"
    find setup.py pyproject.toml platformio.ini firmware/lib bindings -type f \
         \( -name '*.py' -o -name '*.toml' -o -name '*.ini' -o -name '*.cpp' -o -name '*.hpp' -o -name '*.h' \) \
         -print0 | LC_ALL=C sort -z | xargs -0 sha256sum; } | sha256sum | cut -d' ' -f1
}
want=$(inputs_hash)
if [[ -x .venv/bin/legswing && -f $stamp && "$(cat "$stamp")" == "$want" ]] \
   && .venv/bin/python -c 'import legswing._native' 2>/dev/null; then
  echo "quickstart: .venv is up to date (delete $stamp to force a reinstall)"
else
  python3 -m venv .venv
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e '.[test]'
  echo "$want" > "$stamp"
fi
# The main job: the firmware's own code swinging a simulated pendulum,
# recorded through a pseudo-terminal by `legswing log`, then verified.
.venv/bin/legswing twin --out runs "$@"
echo "quickstart: to use legswing in this shell: source .venv/bin/activate"
