"""Write examples/rig_params.json: the controller ``legswing twin --plant rig`` runs.

Only the values that differ from the firmware's defaults (a freshly booted
device then runs exactly the twin's set after ``legswing params load``).
``--check`` exits 1 if the file is not what this would write
(tests/test_params_export.py checks the same).

    python tools/gen_rig_params.py [--check]
"""

from __future__ import annotations

import sys
from pathlib import Path

from generated_file import write_or_check  # tools/

from legswing.host.params_file import params_text
from legswing.host.twin.twin import TwinOptions, build_setup
from legswing.sim.reference.params import params_to_mapping

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "rig_params.json"


def rig_twin_text() -> str:
    params = build_setup(TwinOptions(plant="rig")).params
    return params_text(params_to_mapping(params), changed_only=True)


def main(argv: list[str]) -> int:
    return write_or_check(EXAMPLE, rig_twin_text(), argv, "tools/gen_rig_params.py")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
