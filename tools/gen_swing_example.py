"""Write examples/swing.csv: the core inputs of one twin trial, from its Start to its Stop.

The twin runs the paper's law (``--law gradient``, the core's default
parameters), so ``legswing replay examples/swing.csv`` with no ``--params``
makes the decisions the twin made. ``--check`` exits 1 if the file is not
what today's twin records (tests/test_examples.py runs it).

    python tools/gen_swing_example.py [--check]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from generated_file import write_or_check  # tools/

from legswing.host.run.read import read_run
from legswing.host.twin.twin import TwinOptions, run_twin
from legswing.host.wire import codec as P

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "swing.csv"
OPTIONS = TwinOptions(swings=8, law="gradient")  # examples/README.md says these


def twin_stream() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        cols = read_run(run_twin(OPTIONS, Path(tmp)).run).columns
    ops = cols["op"]
    start = ops.index(P.Op.START)
    stop = ops.index(P.Op.STOP, start)
    t0 = int(cols["t_us"][start])  # t_us from the Start
    lines = ["t_us,theta,omega,fresh"]
    for i in range(start, stop):
        lines.append(f"{int(cols['t_us'][i]) - t0},{cols['theta'][i]!r},{cols['omega'][i]!r},"
                     f"{cols['fresh'][i]}")
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    return write_or_check(EXAMPLE, twin_stream(), argv, "tools/gen_swing_example.py")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
