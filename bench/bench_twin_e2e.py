"""`legswing twin` end to end: the old tree against this one, side by side.

Each run is a fresh `python -m legswing twin` (start-up, logger, verify and
plots included, as a user waits for it), timed from outside. The old path is
another checkout's interpreter (``--old-python``, e.g. the main tree's
.venv/bin/python before this work); runs alternate old, new so both see the
same machine load. Prints ``name: value unit`` lines (medians).

    python bench/bench_twin_e2e.py --old-python /path/to/old/.venv/bin/python [--repeats 3]
"""

from __future__ import annotations

import argparse
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def twin_wall(python: str, swings: int | None, out: Path) -> float:
    cmd = [python, "-m", "legswing", "twin", "--out", str(out)]
    if swings is not None:
        cmd += ["--swings", str(swings)]
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    # A job started from a non-interactive shell inherits SIGINT ignored; the
    # old tree stops its logger with SIGINT, so give the runs the default. The
    # working directory is neutral: a checkout there would shadow the package.
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=out,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    wall = time.perf_counter() - t0
    if done.returncode != 0 or "verify: passed" not in done.stdout:
        raise SystemExit(f"{python}: twin failed: {done.stderr.strip() or done.stdout.strip()}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--old-python", required=True, help="interpreter of the old tree")
    parser.add_argument("--repeats", type=int, default=3, help="runs per path of the default twin")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for name, swings, repeats in (("default", None, args.repeats), ("swings200", 200, 1)):
            old, new = [], []
            for _ in range(repeats):
                old.append(twin_wall(args.old_python, swings, out / "old"))
                new.append(twin_wall(sys.executable, swings, out / "new"))
            t_old, t_new = statistics.median(old), statistics.median(new)
            print(f"twin_{name}_old_wall: {t_old:.2f} s")
            print(f"twin_{name}_new_wall: {t_new:.2f} s")
            print(f"twin_{name}_new_over_old: {100 * t_new / t_old:.0f} %")


if __name__ == "__main__":
    main()
