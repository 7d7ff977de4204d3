"""Turn a byte stream from the device into a run folder, continuously.

One :class:`Recorder` per run, fed by the live logger (``legswing log``) or
by a raw capture (``legswing decode``): bytes in, CSV rows and sidecar out.
Replies found in the stream fill the sidecar (Identity -> ``firmware``,
Config -> ``config``, OdriveInfo -> ``odrive``, ParamAll -> ``params`` and
``param_snapshots``), so a raw capture, which holds the logger's start-up
handshake too, decodes into the same sidecar.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import os
import platform
import socket
import sys
import time
from collections.abc import Callable, Iterator
from importlib import metadata
from pathlib import Path
from typing import Any

from legswing.host.device.identity import Same, compare
from legswing.host.record.checks import invalid_reason
from legswing.host.record.status import Snapshot
from legswing.host.run import bulk_rows
from legswing.host.run.columns import NAMES
from legswing.host.run.folder import (
    CSV_NAME,
    RAW_NAME,
    SIDECAR_NAME,
    open_exclusive,
    write_json_atomic,
)
from legswing.host.run.rows import marked_rows, telemetry_rows
from legswing.host.run.swings import COLUMNS as SWING_COLUMNS
from legswing.host.run.swings import SWINGS_NAME, SwingCsv, SwingTracker, decision_fields
from legswing.host.run.tickcsv import RawCapture, TickCsv, format_row
from legswing.host.run.units import UNITS_NAME, write_units
from legswing.host.run.writer import RunWriter
from legswing.host.wire import bulk
from legswing.host.wire import codec as P
from legswing.host.wire.sequence import SequenceTracker
from legswing.sim.reference.params import INTEGER_PARAMS, param_mapping

SIDECAR_EVERY_S = 1.0
# Space kept aside in the run folder from the start, freed when a write
# fails, so that the last run.json (ended, counters) fits on a full disk.
RESERVE_BYTES = 64 * 1024
RESERVE_NAME = ".reserve"


class RecordError(RuntimeError):
    """A run file could not be written (disk full, I/O error): one line."""
FORMAT = "legswing-run 1"

ReplyListener = Callable[[P.Message], None]
TelemetryListener = Callable[[P.Telemetry, list[dict[str, Any]]], None]  # frame, its swing rows


def _version() -> str:
    try:
        return metadata.version("legswing")
    except metadata.PackageNotFoundError:
        return "unknown"


_FIELD_ERRORS = (ValueError, OverflowError, TypeError, KeyError, IndexError, ZeroDivisionError)
_TICK0_US = slice(P.HEADER_SIZE, P.HEADER_SIZE + 4)  # t_us of a frame's first tick
_TELEMETRY_STREAM = P.STREAM_OF_TYPE[P.Telemetry.TYPE]


class _Batch:
    """Telemetry frames of one read whose rows are written together."""

    __slots__ = ("frames", "marked", "counted")

    def __init__(self) -> None:
        self.frames: list[bulk.PlainTelemetry] = []  # plain layout (plain_of for the others)
        self.marked: dict[int, bytes] = {}  # row in the batch -> its line (entries, decisions)
        self.counted = 0  # frames[:counted] are counted (frames, sequence gaps)


def _fields(msg: P.Message) -> dict[str, Any]:
    """A reply's payload fields (not the header's seq/t_us, not req_seq)."""
    d = dataclasses.asdict(msg)
    for key in ("req_seq", "seq", "t_us"):
        d.pop(key, None)
    return d


class Recorder:
    """Writes ``ticks.csv``, ``run.json`` and optionally ``raw.bin`` in ``run``."""

    def __init__(self, run: Path, *, source: str, raw_capture: bool = False,
                 host_clock: bool = True, background: bool = False) -> None:
        """``background``: the file I/O runs on a :class:`RunWriter`'s threads, so
        feed() and service() never wait on storage (the live logger)."""
        self.run = run
        self.decoder: P.Decoder = bulk.BulkFrameDecoder()
        now = time.monotonic()
        self._reserve = run / RESERVE_NAME
        try:
            _make_reserve(self._reserve)
            self.csv = TickCsv(run / CSV_NAME, NAMES, now=now)
            self.raw = RawCapture(run / RAW_NAME, now=now) if raw_capture else None
            self.swings = SwingCsv(run / SWINGS_NAME)
            write_units(run, {CSV_NAME: NAMES, SWINGS_NAME: SWING_COLUMNS})
        except OSError as exc:
            raise RecordError(_describe(exc)) from None
        self.status = Snapshot()
        self.reply_listeners: list[ReplyListener] = []
        # called after each frame is written (the live view, for one): frame, its swings rows
        self.telemetry_listeners: list[TelemetryListener] = []
        self._swing_tracker = SwingTracker()
        # telemetry frames recorded (the decoder's count less those the checks refused)
        self.telemetry_frames = 0
        self.invalid_messages = 0  # intact frames whose fields failed the checks: skipped
        self.repeated_snapshots = 0  # ParamAll replies equal to the last snapshot
        self.last_invalid: str | None = None
        self._last_seq: int | None = None  # of the last telemetry frame recorded: "after_seq"
        self._z0: float | None = None
        self._variant = 0
        self._last_sidecar = now
        started = time.time()
        self.sidecar: dict[str, Any] = {
            "format": FORMAT,
            "source": source,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(started)),
            "started_unix": started if host_clock else None,
            "host": {
                "hostname": socket.gethostname(),
                "platform": platform.platform(),
                "python": sys.version.split()[0],
                "legswing": _version(),
                "pid": os.getpid(),
            },
            "protocol_version": P.PROTOCOL_VERSION,
            "files": {"csv": CSV_NAME, "swings": SWINGS_NAME, "units": UNITS_NAME,
                      "raw": RAW_NAME if raw_capture else None},
            "firmware": None,
            "config": None,
            "params": None,
            "param_snapshots": [],
            "counters": {},
            "gaps": [],
            "ended": None,
        }
        self._writer: RunWriter | None = None
        if background:
            self._writer = RunWriter()
            for f in (self.csv, self.raw, self.swings):
                if f is not None:
                    f.hand_to(self._writer)
        self.write_sidecar()

    # ------------------------------------------------------------ input
    def feed(self, data: bytes, host_s: float | None) -> None:
        """Record ``data``; RecordError if a run file cannot be written."""
        with self._writing():
            self._feed(data, host_s)

    def _feed(self, data: bytes, host_s: float | None) -> None:
        if not data:
            return
        if self.raw is not None:
            self.raw.write(data)
        # A live view or UDP stream listens to every frame: it gets them decoded
        # in full (the bulk path is for recording alone).
        bulk_ok = not self.telemetry_listeners
        batch = _Batch()
        append = batch.frames.append
        # swings.csv's clock starts at the run's first tick, plain frame or not: it
        # reads the first plain frame of a feed and the first after any other message
        clock_next = True
        for msg in self.decoder.feed(data):
            if type(msg) is bulk.PlainTelemetry:
                if bulk_ok:
                    if clock_next:
                        self._swing_tracker.clock(int.from_bytes(msg.raw[_TICK0_US], "little"))
                        clock_next = False
                    append(msg)
                    continue
                msg = P.decode_raw_frame(msg.raw)
            clock_next = True
            reason = invalid_reason(msg)
            if bulk_ok and reason is None and type(msg) is P.Telemetry:
                # its rows join the batch: only the ticks its entries or decisions
                # write to are formatted here
                self._batched_telemetry(msg, host_s, batch)
                continue
            if batch.frames:
                self._plain_telemetry(batch, host_s)
                batch = _Batch()
                append = batch.frames.append
            if reason is not None:
                self.invalid_messages += 1
                self.last_invalid = reason
                if isinstance(msg, P.Telemetry):
                    self._last_seq = msg.seq  # received (the decoder counted it); its rows skipped
                continue
            try:
                if isinstance(msg, P.Telemetry):
                    self._telemetry(msg, host_s)
                else:
                    self._reply(msg)
            except _FIELD_ERRORS as exc:  # a field the checks missed: never fatal
                self._field_error(msg, exc)
        if batch.frames:
            self._plain_telemetry(batch, host_s)

    def _field_error(self, msg: P.Message, exc: Exception) -> None:
        self.invalid_messages += 1
        self.last_invalid = f"{type(msg).__name__}: {type(exc).__name__}: {exc}"

    def _count_frames(self, frames: list[bulk.PlainTelemetry]) -> None:
        """``frames`` are recorded (their sequence numbers: the decoder's tracker)."""
        if frames:
            self.telemetry_frames += len(frames)
            self._last_seq = frames[-1].seq

    # The telemetry sequence as the decoder counted it (host/wire/sequence.py).
    @property
    def dropped(self) -> int:
        """Telemetry frames missing in sequence gaps."""
        return self._telemetry_seq().lost

    @property
    def seq_gaps(self) -> int:
        """Sequence discontinuities, resyncs included (each starts an outage in "gaps")."""
        seq = self._telemetry_seq()
        return seq.gaps + seq.resyncs

    @property
    def restarts(self) -> int:
        """Telemetry seq went backwards: the firmware rebooted."""
        return self._telemetry_seq().restarts

    @property
    def seq_resyncs(self) -> int:
        """Seq jumped ahead by more than MAX_SEQ_GAP (not counted as drops)."""
        return self._telemetry_seq().resyncs

    def _telemetry_seq(self) -> SequenceTracker:
        return self.decoder.stats.counts(_TELEMETRY_STREAM)

    def _plain_telemetry(self, batch: _Batch, host_s: float | None) -> None:
        """Write a batch's rows (what _telemetry does for frames without entries or decisions)."""
        frames = batch.frames
        self._count_frames(frames[batch.counted:])
        batch.counted = len(frames)
        self.csv.write_text(bulk_rows.csv_text(frames, host_s, batch.marked),
                            bulk.TICKS_PER_FRAME * len(frames))
        last = frames[-1].fields()
        self._swing_tracker.mode(int(last["mode"]))  # a fault between decisions ends the trial
        st = self.status
        st.frames = self.telemetry_frames
        st.rows = self.csv.rows
        st.mode = int(last["mode"])
        st.errors = int(last["errors"])
        m = 0 if self._variant == 0 else 1
        st.a, st.b = float(last["a"][m]), float(last["b"][m])

    def _batched_telemetry(self, msg: P.Telemetry, host_s: float | None, batch: _Batch) -> None:
        """_telemetry for a frame with entries or decisions whose rows join ``batch``.

        The same steps in the same order (frames before it counted first), so
        a field error stops it where it stopped _telemetry; its rows, and the
        status they set, are written with the batch.
        """
        self._count_frames(batch.frames[batch.counted:])
        try:
            self.telemetry_frames += 1
            self._last_seq = msg.seq
            self._track_param_ops(msg)
            base = bulk.TICKS_PER_FRAME * len(batch.frames)
            marked = {base + k: format_row(row).encode()
                      for k, row in marked_rows(msg, host_s).items()}
            plain = bulk.plain_of(msg)
            if batch.frames:  # the mode the frame before it ended in (written with the batch)
                self._swing_tracker.mode(int(batch.frames[-1].fields()["mode"]))
            batch.marked.update(marked)
            batch.frames.append(plain)
            batch.counted = len(batch.frames)
            for d in msg.decisions:
                if d.event != 0 and self._z0:
                    self.status.last_error_pct = 100.0 * (d.z - self._z0) / self._z0
            self._swing_rows(msg)
        except _FIELD_ERRORS as exc:  # a field the checks missed: never fatal
            batch.counted = len(batch.frames)
            self._field_error(msg, exc)
        except OSError:
            # swings.csv failed: the rows before it reach ticks.csv first, as on the row path
            if batch.frames:
                self._plain_telemetry(batch, host_s)
            raise

    def _telemetry(self, msg: P.Telemetry, host_s: float | None) -> None:
        self.telemetry_frames += 1
        self._last_seq = msg.seq
        self._track_param_ops(msg)
        rows = telemetry_rows(msg, host_s)
        self.csv.write_rows(rows)
        st = self.status
        st.frames = self.telemetry_frames
        st.rows = self.csv.rows
        st.mode = msg.mode
        st.errors = msg.errors
        m = 0 if self._variant == 0 else 1
        st.a, st.b = msg.a[m], msg.b[m]
        for d in msg.decisions:
            if d.event != 0 and self._z0:
                st.last_error_pct = 100.0 * (d.z - self._z0) / self._z0
        swing_rows = self._swing_rows(msg)
        for listener in list(self.telemetry_listeners):
            listener(msg, swing_rows)

    def _swing_rows(self, msg: P.Telemetry) -> list[dict[str, Any]]:
        """Append this frame's decisions to swings.csv; the rows written."""
        tracker = self._swing_tracker
        if msg.ticks:
            tracker.clock(msg.ticks[0].t_us)
        written = []
        # in tick order; a command is applied before the tick it precedes
        for kind, item in sorted([(0, c) for c in msg.cmds] + [(1, d) for d in msg.decisions],
                                 key=lambda e: (e[1].tick, e[0])):
            if kind == 0:
                tracker.command(item.op, item.param_id, item.value, item.status)
            elif item.tick < len(msg.ticks):
                row = tracker.row(msg.ticks[item.tick].t_us, decision_fields(item))
                self.swings.add(row)
                written.append(row)
        tracker.mode(msg.mode)
        return written

    def _track_param_ops(self, msg: P.Telemetry) -> None:
        """Keep sidecar "params" the set in force: accepted set_param ops update it."""
        params = self.sidecar["params"]
        if params is None:
            return
        changed = False
        for c in msg.cmds:
            if c.op == P.Op.SET_PARAM and c.status == 0:
                name = P.param_name(c.param_id)
                params[name] = int(c.value) if name in INTEGER_PARAMS else c.value
                changed = True
        if changed:
            self._set_in_force(params)

    def _set_in_force(self, values: dict[str, float | int]) -> None:
        self.sidecar["params"] = values
        z0 = values.get("z0")
        self._z0 = float(z0) if z0 is not None else None
        self._variant = int(values.get("variant", 0))

    def _reply(self, msg: P.Message) -> None:
        if isinstance(msg, P.Identity):
            self._identity(msg)
        elif isinstance(msg, P.Config):
            self.sidecar["config"] = _fields(msg)
        elif isinstance(msg, P.OdriveInfo):  # the settings the firmware read (odrive_check)
            if msg.complete or "odrive" not in self.sidecar:
                self.sidecar["odrive"] = _fields(msg)
        elif isinstance(msg, P.ParamAll):
            values = param_mapping(msg.values)
            # a snapshot records a change: the set already in force (the last
            # snapshot and the logged set_param since) read again after a gap
            # on a lossy link is counted, not stored
            in_force = self.sidecar["params"]
            if in_force is not None and _same(in_force, values):
                self.repeated_snapshots += 1
            else:
                self.sidecar["param_snapshots"].append(
                    {"row": self.csv.rows, "after_seq": self._last_seq, "values": values})
            self._set_in_force(dict(values))
            self._swing_tracker.snapshot(values)
        for listener in list(self.reply_listeners):
            listener(msg)

    def _identity(self, msg: P.Identity) -> None:
        """The first Identity is the run's ``firmware``; it is never rewritten.

        A later one of the same device booted again goes to ``reboots``; one
        of another device or firmware (only in a raw capture: the live
        logger refuses those, host/record/identity_gate.py) to
        ``foreign_identities``.
        """
        ident = _fields(msg)
        if self._accepted is None:
            self._accepted = msg
            self.sidecar["firmware"] = ident
            return
        verdict = compare(self._accepted, msg)
        if verdict.same is Same.SAME:
            return
        entry = {"row": self.csv.rows, "after_seq": self._last_seq, "reason": verdict.reason,
                 "boot_id": msg.boot_id}
        if verdict.same is Same.REBOOT:
            self._accepted = msg
            self.sidecar.setdefault("reboots", []).append(entry)
        else:
            entry["identity"] = ident
            self.sidecar.setdefault("foreign_identities", []).append(entry)
        self.write_sidecar()

    _accepted: P.Identity | None = None

    # ------------------------------------------------------------ output
    def counters(self) -> dict[str, Any]:
        st = self.decoder.stats
        return {
            "bytes": st.bytes,
            "frames": st.frames,
            "telemetry_frames": self.telemetry_frames,
            "rows": self.csv.rows,
            "dropped_frames": self.dropped,
            "seq_gaps": self.seq_gaps,
            "firmware_restarts": self.restarts,
            "seq_resyncs": self.seq_resyncs,
            "bad_frames": st.bad_frames,
            "cobs_errors": st.cobs_errors,
            "short_frames": st.short_frames,
            "crc_errors": st.crc_errors,
            "version_errors": st.version_errors,
            "unknown_types": st.unknown_types,
            "payload_errors": st.payload_errors,
            "overflows": st.overflows,
            "resyncs": st.resyncs,
            "invalid_messages": self.invalid_messages,
            "repeated_param_snapshots": self.repeated_snapshots,
            "last_invalid": self.last_invalid,
            "raw_bytes": self.raw.bytes if self.raw is not None else None,
        }

    def refresh_status(self) -> Snapshot:
        st = self.decoder.stats
        s = self.status
        s.dropped = self.dropped
        s.crc_errors = st.crc_errors
        s.damaged = st.bad_frames
        s.resyncs = st.resyncs
        s.gaps = len(self.sidecar["gaps"])
        return s

    def write_sidecar(self) -> None:
        """Replace run.json (on the writer's sync thread, after the rows it counts)."""
        with self._writing():
            self._check_writer()
            self.sidecar["counters"] = self.counters()
            if self._writer is None:
                write_json_atomic(self.run / SIDECAR_NAME, self.sidecar)
                return
            for f in (self.csv, self.raw):
                if f is not None:
                    f.flush()  # the rows it counts go to the data thread first
            path, snapshot = self.run / SIDECAR_NAME, copy.deepcopy(self.sidecar)
            self._writer.sync(lambda: write_json_atomic(path, snapshot), key="sidecar")

    def _check_writer(self) -> None:
        """A write that failed on the writer's threads, raised here (in _writing)."""
        if self._writer is not None and self._writer.error is not None:
            raise self._writer.error

    def service(self, now: float) -> None:
        """Flush on schedule (every loop turn, data or not)."""
        with self._writing():
            self._check_writer()
            self.csv.service(now)
            if self.raw is not None:
                self.raw.service(now)
        if now - self._last_sidecar >= SIDECAR_EVERY_S:
            self._last_sidecar = now
            self.write_sidecar()

    def close(self, reason: str) -> None:
        """Close the files and write the final sidecar (``ended`` set).

        After a failed write the reserve is freed first, so the final
        sidecar, with counters of what the files really hold, still fits.
        RecordError only if even that cannot be written (the old run.json
        then stays, whole).
        """
        errors = []
        if self._writer is not None:
            # Ctrl-C flushes everything: what waits on the threads is written
            # and synced, then the files close here
            with contextlib.suppress(OSError):
                for f in (self.csv, self.raw):
                    if f is not None:
                        f.flush()
            self._writer.close()
            if self._writer.error is not None:
                errors.append(self._writer.error)
            self._writer = None
            for g in (self.csv, self.raw, self.swings):
                if g is not None:
                    g.hand_to(None)
        for f in (self.csv, self.swings, self.raw):
            if f is None:
                continue
            try:
                f.close()
            except OSError as exc:
                errors.append(exc)
        with contextlib.suppress(OSError):
            os.unlink(self._reserve)
        self.sidecar["ended"] = {"reason": reason, "at": time.time()}
        self.write_sidecar()
        if errors and self.write_error is None:
            self.write_error = _describe(errors[0])

    write_error: str | None = None

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        try:
            yield
        except OSError as exc:
            if self.write_error is None:
                self.write_error = _describe(exc)
            with contextlib.suppress(OSError):
                os.unlink(self._reserve)  # room for the final sidecar
            raise RecordError(self.write_error) from None


def _describe(exc: OSError) -> str:
    where = f"{exc.filename}: " if exc.filename else ""
    return f"cannot write the run: {where}{exc.strerror or exc}"


def _make_reserve(path: Path) -> None:
    fd = open_exclusive(path, 0o600)
    try:
        os.posix_fallocate(fd, 0, RESERVE_BYTES)
    finally:
        os.close(fd)


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal parameter sets, NaN-safe: compared as JSON text."""
    return json.dumps(a, allow_nan=True) == json.dumps(b, allow_nan=True)
