"""Regenerate the golden replay traces — only on purpose, and say why in the commit.

    python -m tests.golden.regenerate            # rewrite outputs from the committed inputs
    python -m tests.golden.regenerate --inputs   # also rewrite the inputs (new streams)

Each trace is a committed input stream (``NAME.input.csv``), a parameter file
(``NAME.params.json``), the decision rows of its replay (``NAME.events.csv``:
every row with an event, a pulse or an adaptation, readable in a diff) and
the SHA-256 of the whole output CSV (``NAME.sha256``). The inputs are
committed rather than regenerated because numpy's sin may differ in the last
bit between CPUs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from legswing.host.analysis.replay import read_stream, run, write_outputs, write_stream
from legswing.host.params_file import load_params
from legswing.sim.reference.replay import OUTPUT_NAMES, Outputs
from legswing.sim.synthetic import swinging_stream

HERE = Path(__file__).resolve().parent

TRACES: dict[str, dict[str, float | int]] = {
    "swing_1mo": {"variant": 0, "alpha_theta": 0.5, "alpha_omega": 0.5},
    "swing_2mo2ad_delta": {"variant": 2, "formulation": 0},
    "swing_rig_omega": {
        "variant": 0, "perf": 1, "z0": 3.14, "a1": 0.7, "a1_lo": 0.7, "a1_hi": 1.0,
        "b1": 0.1546, "b1_lo": 0.15, "b1_hi": 0.3, "lambda_a": 0.2, "lambda_b": 0.8,
        "u_min": 0.0, "u_max": 5.0, "torque_limit": 5.0, "alpha_theta": 0.3, "alpha_omega": 0.3,
    },
}


def decision_rows(outputs: Outputs) -> str:
    columns = [outputs[name].tolist() for name in OUTPUT_NAMES]
    lines = [",".join(OUTPUT_NAMES)]
    for row in zip(*columns):
        d = dict(zip(OUTPUT_NAMES, row))
        if d["event"] or d["acted"] or d["adapted"]:
            lines.append(",".join(map(repr, row)))
    return "\n".join(lines) + "\n"


def replay_trace(name: str, impl: str, out_csv: Path) -> tuple[str, str]:
    """(decision rows, sha256 of the full output CSV) of one trace."""
    params = load_params(HERE / f"{name}.params.json")
    outputs = run(impl, params, read_stream(HERE / f"{name}.input.csv"))
    write_outputs(out_csv, outputs)
    return decision_rows(outputs), hashlib.sha256(out_csv.read_bytes()).hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--inputs", action="store_true", help="also regenerate input streams")
    args = parser.parse_args()
    for i, (name, overrides) in enumerate(TRACES.items()):
        if args.inputs:
            stream = swinging_stream(8000, seed=40 + i, amplitude=1.1, period_s=0.9, noise=0.004)
            write_stream(HERE / f"{name}.input.csv", stream)
            (HERE / f"{name}.params.json").write_text(json.dumps(overrides, indent=2) + "\n")
        events, digest = replay_trace(name, "python", HERE / f"{name}.output.csv.tmp")
        (HERE / f"{name}.output.csv.tmp").unlink()
        (HERE / f"{name}.events.csv").write_text(events)
        (HERE / f"{name}.sha256").write_text(digest + "\n")
        print(f"{name}: {events.count(chr(10)) - 1} decision rows, sha256 {digest[:16]}…")


if __name__ == "__main__":
    main()
