"""Telemetry frames -> tick rows, and a raw capture -> a run folder, offline.

:func:`legswing.host.run.rows.telemetry_rows` is the one place that maps the wire's Telemetry
message onto the CSV columns of :mod:`legswing.host.run.columns`; the live
logger and ``legswing decode`` both go through :class:`legswing.host.record.recorder.Recorder`,
so a raw capture decodes into the same folder the logger wrote (``host_s``
aside: a raw capture carries no host clock, so it is left empty).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from legswing.host.record.recorder import Recorder, RecordError
from legswing.host.run.folder import RunFolderError, create_run_dir

_CHUNK = 1 << 16


@dataclass(frozen=True)
class DecodeSummary:
    run: Path
    bytes: int
    frames: int
    rows: int
    bad_frames: int
    crc_errors: int
    dropped: int
    resyncs: int
    invalid: int = 0  # intact frames whose fields failed the checks (skipped)


def decode_raw(raw: Path, out: Path) -> DecodeSummary:
    """Decode the capture ``raw`` into a new run folder under ``out``."""
    try:
        handle = raw.open("rb")
    except OSError as exc:
        raise RunFolderError(f"cannot read {raw}: {exc.strerror}") from None
    run = create_run_dir(out)
    with handle:
        try:
            rec = Recorder(run, source=f"decode {raw}", host_clock=False)
        except RecordError as exc:
            raise RunFolderError(f"{exc} (in {run})") from None
        reason = "end of capture"
        try:
            while chunk := handle.read(_CHUNK):
                rec.feed(chunk, None)
        except RecordError as exc:
            reason = f"write failed: {exc}"
    try:
        rec.close(reason)
    except RecordError as exc:
        raise RunFolderError(f"{exc}; run.json could not be finalised ({run})") from None
    if rec.write_error is not None:
        raise RunFolderError(f"{rec.write_error}; decoding stopped, the run is closed with "
                             f"what reached the disk ({run})")
    st = rec.decoder.stats
    return DecodeSummary(run, st.bytes, st.frames, rec.csv.rows, st.bad_frames, st.crc_errors,
                         rec.dropped, st.resyncs, rec.invalid_messages)
