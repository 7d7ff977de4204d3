"""Reproductions of issues 25 and 24 against a checkout's own legswing.

Run (as root: other uids, tmpfs mounts):
    python3 bench/attacks/run.py --tree PATH [--python PATH/.venv/bin/python] [--only 25.1,24.3a]
Prints one line per attack, `attack_ID: HELD|FAILED (detail with the measured figure)`
(`ERROR` when the set-up itself failed). Every process is the tree's real CLI
(`python -m legswing`: twin --serve --link, log, estop, plot, ...); verdicts come
from what a user sees: exit codes, messages, the run folder's files and the
twin's telemetry recorded by `legswing log` (mode, errors, torque in ticks.csv;
with the recording logger dead, a fresh 1.5 s `log` reads it). Every wait is
bounded: a hang is reported FAILED (hang, timeout N s). Another uid runs the
tree's venv (or, if that sits under /root, the system Python 3 of the same minor
version over the venv's site-packages). ATTACK_REPLAY_IMPL=python makes 25.7
replay through the Python reference instead of the native core.

Issue 25 (an e-stop is never lost), HELD means:
  25.1   8 clients fill the relay's cap, a 9th goes on probation, the 8 leave, the 9th
         sends Estop: the twin is e-stopped and the logger still alive.
  25.2a  logger started with XDG_RUNTIME_DIR, `estop` from a shell without it: exit 0 and
         the twin e-stopped.
  25.2b  logger on the link, `estop --port /dev/pts/N`: exit 0, twin e-stopped.
  25.2c  root's logger, `estop` run as nobody: exit 0, twin e-stopped.
  25.3   the logger's fsync takes 1.5 s (LD_PRELOAD shim): 4 of 4 `estop --timeout 1` exit 0
         (wall times reported) and the twin is e-stopped.
  25.4a  3 times, one connection sends 2000 GetParam frames (paced over 0.8 s), reads no
         reply, then Estop: 3 of 3 acknowledged on their connection, the twin e-stopped.
  25.4b  4 rounds of 5 clients each sending one Estop back to back (several per loop turn):
         20 of 20 acknowledged.
  25.5a  logger suspended (SIGSTOP), 6 connections waiting: `estop --timeout 1` returns
         within 4 s.
  25.5b  8 idle relay connections: `params get z0` still exits 0.
  25.6   kill -9 of `legswing twin`'s logger: the twin exits non-zero within 25 s, no traceback.
  25.7a  a frozen reading (same values, marked fresh) mid-trial, `legswing replay`: the core
         faults (errors != 0).
  25.7b  θ noise sd 0.3 rad, θ̇ noise sd 2 rad/s, `legswing replay`: the core faults.
  25.8   the served twin on the link is replaced by another firmware (--target odrive) while a
         logger records: no row from the other device recorded, run.json firmware unchanged.
  25.9   logger under umask 000: the run folder is not group/other-writable and nobody's
         run.json.tmp symlink does not overwrite a victim file.
  25.10  `twin --target qemu --swings 1`, 4 starts under 2 busy loops: none hangs (90 s).
  25.11a `plot` of a run `log` recorded from the served twin (the SIH image): no text on the
         figures says "hardware".
  25.11b a twin started with SIGINT ignored (a `&` job), `kill -INT`: exits within 12 s.
  25.11c SIGTERM to a running twin: none of its processes (the plotter) outlives it.
  25.11d kill -9 of a recording logger, 4 times: `verify RUN` passes 4 of 4.
  25.11e another process opens the port the logger holds and writes a raw Stop: refused, or
         docs/host.md no longer calls the advisory lock TIOCEXCL.
  25.11f logger under `ulimit -n 16`, 12 relay connections: it keeps recording and answers
         `params get`.
  25.11g a device (a man in the middle of the twin) whose firmware string holds terminal
         escapes: no raw ESC byte in `log`'s output.
  25.11h the same device with jumping telemetry sequence numbers: `log`'s "dropped frames" is
         at most twice the frames sent.
  25.11i `params set alpha_theta 5e-324` is refused (exit 2).
  25.11j `params set lambda_a 5e-324` is refused (exit 2).
  25.11k `twin --swings 100000000` is refused (exit 2, < 1 MB written) within 15 s.
  25.11l `twin --out` on a full disk: exit 2 and the message says the disk is full.

Issue 24 (nothing a user does ...), HELD means:
  24.1   logger on /dev/pts/N, `estop --port LINK`: exit 0, twin e-stopped.
  24.2   trial, stop, `params set z0 6`, trial: `plot` draws swing 0 at its logged error_pct.
  24.3a  a rejected `params set lambda_a nan` during the run: `legswing.load_run` reads it.
  24.3b  ticks.csv cut mid-row halfway: `load_run` warns (or fails) and `plot` warns.
  24.4   `twin --swings 200` on a tmpfs filled by another process mid-run: exit 2 within
         60 s, no traceback.
  24.5a  `check` while a trial runs: non-zero exit saying a trial runs, no theta_offset advice.
  24.5b  `check` on a fresh served twin before Start: no "motion" failure.
  24.7a  Ctrl-C (SIGINT to the group) during `twin`: exit 130, no traceback.
  24.7b  `kill -INT` of a background twin: exits within 12 s.
  24.8a  `sim laws --out D` into a D holding an earlier laws.md: that file is kept.
  24.8b  a second `twin --serve --link X`: refused, and X still points to the first twin.
  24.9a  `log --udp nohost.invalid:9870`: exit 2, not "internal error", no run folder left.
  24.9b  `twin --udp nohost.invalid:9870`: exit 2, no word of the relay, no run folder left.
  24.9c  `start --timeout 0`: the exit code agrees with whether the trial runs.
  24.9d  a UTF-8 BOM CSV to `replay`: replayed, or the message names the BOM.
  24.9e  `twin --serve --law gradient`: says what it does with --law (or refuses).
  24.9f  `params set lambda_a 5` / `theta_max 5`: the message names the parameter's range.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import estop25  # noqa: E402
import harness as H  # noqa: E402
import user24  # noqa: E402

ATTACKS = {**estop25.ATTACKS, **user24.ATTACKS}
ATTACK_LIMIT_S = 300  # a watchdog over each attack's own bounded waits


class _Watchdog(Exception):
    pass


def _alarm(signum: int, frame: object) -> None:
    raise _Watchdog


def _commit(tree: Path) -> str:
    r = subprocess.run(["git", "-C", str(tree), "log", "-1", "--format=%h %s"],
                       capture_output=True, text=True, timeout=10)
    dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--untracked-files=no",
                            "--", ".", ":!bench", ":!docs/lab"],
                           capture_output=True, text=True, timeout=10).stdout.strip()
    code = subprocess.run(["git", "-C", str(tree), "log", "-1", "--format=%h", "--", ".",
                           ":!bench", ":!docs/lab"], capture_output=True, text=True, timeout=10)
    return (r.stdout.strip()[:90] + f"; legswing itself as of {code.stdout.strip()}"
            + (" (with uncommitted changes)" if dirty else ""))


def _select(only: str | None) -> list[str]:
    if not only:
        return list(ATTACKS)
    wanted = [w.strip().removeprefix("attack_") for w in only.split(",") if w.strip()]
    picked = [k for k in ATTACKS if any(k == w or k.startswith(w + ".") or
                                        (k.startswith(w) and not k[len(w)].isdigit())
                                        for w in wanted)]
    unknown = [w for w in wanted if not any(k == w or k.startswith(w) for k in ATTACKS)]
    if unknown:
        sys.exit(f"run.py: unknown attack(s) {unknown}; known: {', '.join(ATTACKS)}")
    return picked


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", type=Path, required=True, help="the checkout to attack")
    ap.add_argument("--python", type=Path, help="its venv's python (default TREE/.venv/bin/python)")
    ap.add_argument("--only", help="comma-separated ids: 25.1,24.3a (25.11 = all of 25.11x)")
    args = ap.parse_args()
    root = args.tree.resolve()
    py = args.python or root / ".venv" / "bin" / "python"
    if not os.access(py, os.X_OK):
        sys.exit(f"run.py: {py} is not an executable python (set up the tree's .venv)")
    ids = _select(args.only)
    work = Path(tempfile.mkdtemp(prefix="legswing-attacks-"))
    os.chmod(work, 0o755)
    tree = H.Tree(root, py, work)
    H.NEUTRAL_CWD = work
    print(f"tree: {root} at {_commit(root)}", flush=True)
    print(f"date: {time.strftime('%Y-%m-%d %H:%M:%S %Z')}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    t_all = time.monotonic()
    counts = {"HELD": 0, "FAILED": 0, "ERROR": 0}
    try:
        for key in ids:
            t0 = time.monotonic()
            old = signal.signal(signal.SIGALRM, _alarm)
            signal.alarm(ATTACK_LIMIT_S)
            try:
                held, detail = ATTACKS[key](tree)
                verdict = "HELD" if held else "FAILED"
            except _Watchdog:
                verdict, detail = "FAILED", f"hang, timeout {ATTACK_LIMIT_S} s (the whole attack)"
            except H.AttackError as exc:
                verdict, detail = "ERROR", f"set-up: {exc}"
            except Exception as exc:  # a broken reproduction is reported, the rest still run
                verdict, detail = "ERROR", f"{type(exc).__name__}: {exc}"
            finally:
                signal.alarm(0)
                signal.signal(signal.SIGALRM, old)
                H.kill_all()
            counts[verdict] += 1
            detail = " ".join(detail.split())
            print(f"attack_{key}: {verdict} ({detail}) [{time.monotonic() - t0:.0f} s]",
                  flush=True)
    finally:
        H.kill_all()
        with contextlib.suppress(OSError):
            subprocess.run(["rm", "-rf", str(work)], timeout=60)
    print(f"summary: {counts['HELD']} held, {counts['FAILED']} failed, {counts['ERROR']} errors "
          f"in {time.monotonic() - t_all:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
