"""The recorder: Zenoh samples in, dive file sets out, on a writer thread of its own.

Zenoh's thread only calls ``on_sample``, which stamps the arrival time and enqueues (never
waits on the disk). The writer thread takes everything queued, feeds the dive trigger, writes
MCAP, and every ``flush_interval_s`` closes the open chunk and hands it to the OS: a kill -9
loses at most that interval plus what was queued. It also splits parts by size and time,
touches the dive's heartbeat and fsyncs now and then (power loss). A write error (disk full)
drops samples, counts them and retries a new part every few seconds.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import msgspec

from services.logger.channels import ChannelCatalog
from services.logger.divefiles import (
    FETCH_MARGIN_NS,
    NS,
    Attachment,
    DiveRecord,
    DiveStore,
    PartSettings,
    PartWriter,
    part_numbers,
    part_path,
    utc,
)
from services.logger.samplequeue import Sample, SampleQueue, digest
from services.logger.trigger import DiveTrigger, TriggerMode, TriggerRule
from shared.runtime.logtime import LogTime
from shared.topics import CLOCK, CLOCK_TWINS, topic

MAX_LIVE_DIGESTS = 500_000  # ~ minutes of a dive's samples while the history is fetched
log = logging.getLogger("seapick.logger")


@dataclass(frozen=True)
class RecorderSettings:
    directory: Path
    vehicle: str
    trigger: TriggerMode = "always"
    rule: TriggerRule | None = None
    stop_delay_s: float = 10.0
    pre_roll_s: float = 2.0
    pre_roll_bytes: int = 64 << 20
    part: PartSettings = field(default_factory=PartSettings)
    flush_interval_s: float = 0.5
    fsync_interval_s: float = 5.0
    resume_window_s: float = 120.0
    queue_bytes: int = 256 << 20
    queue_samples: int = 200_000
    retry_s: float = 5.0
    metadata: dict[str, str] = field(default_factory=dict)  # into every part's seapick.dive
    extra_metadata: dict[str, dict[str, str]] = field(default_factory=dict)  # e.g. calibration
    attachments: tuple[Attachment, ...] = ()
    # sim: the dive's log ends with the mission's summary (what follows is the stack's
    # shutdown, whose timing is the machine's): two runs of one seed log the same samples
    stop_at_summary: bool = False


@dataclass(frozen=True)
class RecorderStatus:
    recording: bool = False
    dive_id: str = ""
    part: int = 0
    path: str = ""
    messages: int = 0  # written in this dive
    bytes: int = 0  # on disk for this dive
    channels: int = 0
    received: int = 0  # samples Zenoh gave us, ever
    dropped_queue: int = 0  # queue full: the disk could not keep up
    dropped_write: int = 0  # write errors (disk full, ...)
    unknown_schema: int = 0  # channels of a JSON schema name seapick does not know
    not_json: int = 0  # channels kept without schema (not JSON)
    after_end: int = 0  # samples after the mission's summary, not recorded (stop_at_summary)
    clock_repeats: int = 0  # ticks the sim clock published again, recorded once
    frames_missed: int = 0  # publisher frame counters that skipped
    write_error: str = ""
    queue_fill: float = 0.0


class Recorder:
    def __init__(self, settings: RecorderSettings, catalog: ChannelCatalog | None = None) -> None:
        self.settings = settings
        self.queue = SampleQueue(settings.queue_bytes, settings.queue_samples)
        self.catalog = catalog or ChannelCatalog()
        self.trigger = DiveTrigger(settings.trigger, settings.stop_delay_s)
        rule = settings.rule
        self._trigger_key = ""
        if rule is not None:
            self._trigger_key = (
                rule.key
                if rule.key.startswith("seapick/")
                else f"seapick/{settings.vehicle}/{rule.key}"
            )
        self._store = DiveStore(settings.directory, settings.vehicle, settings.resume_window_s)
        self._dive: DiveRecord | None = None
        self._folder: Path | None = None
        self._resumed = False
        self._note = ""
        self._part: PartWriter | None = None
        self._part_no = 0
        self._sequences: dict[tuple[str, str], int] = {}
        self._closed_bytes = 0
        self._dive_messages = 0
        self._closed_frames_missed = 0
        self._kinds: dict[tuple[str, str], str] = {}
        self._pre_roll: deque[Sample] = deque()
        self._pre_roll_size = 0
        self._dropped_write = 0
        self._write_error = ""
        self._retry_at = 0.0
        self._commands: deque[tuple[int, str, str, threading.Event, list[Any]]] = deque()
        self._stopping = threading.Event()
        self._end_dive = True
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._status = RecorderStatus()
        self.failure: BaseException | None = None
        # Resuming a dive a killed logger left open: since when to fetch what it missed, the
        # fetched samples waiting for the writer, and what came live meanwhile (not twice).
        self._resume_since_ns = 0
        self._backfills: deque[tuple[int, list[Sample]]] = deque()
        self._live_digests: set[int] | None = None
        self.backfilled = 0
        # the log's timeline: sim time in a lockstep simulation, wall time elsewhere
        self.log_time = LogTime()
        self._clock_key = f"seapick/{settings.vehicle}/{CLOCK.key}"
        # a tick the clock published again (nobody had acknowledged it yet) is not news: the
        # repeats are the machine's timing, not the dive's
        twins = f"seapick/{settings.vehicle}/{CLOCK_TWINS.key}"
        self._last_clock = {self._clock_key: b"", twins: b""}
        self.clock_repeats = 0
        self._summary_key = f"seapick/{settings.vehicle}/{topic('sequencer/summary').key}"
        self._end_ns: int | None = None  # the summary's log time (stop_at_summary)
        self.after_end = 0

    # -- Zenoh's thread -----------------------------------------------------------------
    def on_sample(
        self, key: str, encoding: str, payload: bytes, attachment: bytes | None = None
    ) -> None:
        last_clock = self._last_clock.get(key)
        if last_clock is not None:
            if payload == last_clock:
                self.clock_repeats += 1
                return
            self._last_clock[key] = payload
            if key == self._clock_key:
                self.log_time.on_clock(payload)
        log_time_ns = self.log_time.of(attachment)
        if self._end_ns is not None and log_time_ns > self._end_ns:
            self.after_end += 1
            return
        if self.settings.stop_at_summary and key == self._summary_key:
            self._end_ns = log_time_ns  # the first summary: everything stamped later is the tail
        self.queue.push(Sample(key, encoding, payload, log_time_ns))

    # -- control (any thread) -----------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._main, name="logger-writer", daemon=True)
        self._thread.start()

    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def request(self, action: str, note: str = "", timeout_s: float = 10.0) -> RecorderStatus:
        """start / stop / split, done on the writer thread; returns the status after it."""
        if action not in ("start", "stop", "split"):
            raise ValueError(f"unknown dive action {action!r} (start, stop, split)")
        done, result = threading.Event(), []
        self._commands.append((time.time_ns(), action, note, done, result))
        self.queue.wake()
        if not done.wait(timeout_s):
            raise TimeoutError(f"the writer did not handle {action!r} within {timeout_s:g} s")
        if result and isinstance(result[0], BaseException):
            raise result[0]
        return self.status()

    def take_resume(self) -> int:
        """Once per resumed dive: the log time after which the killed logger's samples were
        lost (fetch them and hand them to ``backfill``); 0 otherwise."""
        with self._lock:
            since, self._resume_since_ns = self._resume_since_ns, 0
        return since

    def backfill(self, samples: list[Sample]) -> None:
        """Write samples fetched from the launcher's history (their own log times), except
        those that also came live; an empty list ends the wait for them."""
        self._backfills.append((time.time_ns(), samples))
        self.queue.wake()

    def stop(self, end_dive: bool = True, timeout_s: float = 1.2) -> None:
        """Drain what is queued (bounded), close the part; ``end_dive=False`` keeps the dive
        open so that a restarted logger continues it."""
        self._end_dive = end_dive
        self._stopping.set()
        self.queue.wake()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def status(self) -> RecorderStatus:
        with self._lock:
            status = self._status
        return replace(
            status,
            received=self.queue.pushed,
            after_end=self.after_end,
            clock_repeats=self.clock_repeats,
            dropped_queue=self.queue.dropped_total,
            queue_fill=round(min(self.queue.fill(), 1.0), 4),
        )

    # -- the writer thread --------------------------------------------------------------
    def _main(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # surfaced by the service as a failure (restart)
            self.failure = exc
            log.exception("logger writer thread failed")
            self._close_part("writer failed")

    def _loop(self) -> None:
        s = self.settings
        self._apply(self.trigger.begin(self.log_time.now()), "")
        next_flush = time.monotonic() + s.flush_interval_s
        next_fsync = (
            time.monotonic() + s.fsync_interval_s if s.fsync_interval_s > 0 else float("inf")
        )
        drain_until = None
        while True:
            stopping = self._stopping.is_set()
            if stopping and drain_until is None:
                drain_until = time.monotonic() + 0.8
            wait = 0.0 if stopping else max(0.0, next_flush - time.monotonic())
            batch = self.queue.pop_all(wait)
            for sample in batch:
                self._handle(sample)
            self._run_commands()
            self._run_backfills()
            now = time.monotonic()
            if now >= next_flush:
                self._periodic(now)
                next_flush = now + s.flush_interval_s
            if now >= next_fsync:
                self._fsync()
                next_fsync = now + s.fsync_interval_s
            if stopping and (not batch or now > drain_until):
                break
        if self._end_dive:
            self._apply("stop" if self.trigger.recording else None, "")
        else:
            self._close_part("logger stopped; the dive stays open")
        self._publish_status()

    def _handle(self, sample: Sample) -> None:
        if self._live_digests is not None:
            self._live_digests.add(digest(sample.key, sample.payload))
            if len(self._live_digests) > MAX_LIVE_DIGESTS:  # the history never came
                self._live_digests = None
        if sample.key == self._trigger_key and self.settings.rule is not None:
            try:
                message = msgspec.json.decode(sample.payload)
            except msgspec.DecodeError:
                message = None
            self._apply(
                self.trigger.observe(self.settings.rule.active(message), sample.log_time_ns), ""
            )
        if self.trigger.recording:
            self._write(sample)
        elif self.settings.pre_roll_s > 0:
            self._keep_pre_roll(sample)

    def _write(self, sample: Sample) -> None:
        if self._part is None:
            self._dropped_write += 1
            return
        try:
            spec = self._part.write(sample)
        except OSError as exc:
            self._write_failed(exc)
            self._dropped_write += 1
            return
        self._dive_messages += 1
        if self._part.size() >= self.settings.part.split_size_bytes:
            # by what was written, not when the next flush tick comes: a starved writer thread
            # would otherwise pour a whole backlog into one part
            self._rotate("split by size")
        ident = (sample.key, sample.encoding)
        if ident not in self._kinds:
            self._kinds[ident] = spec.status
            if spec.status != "known":
                log.warning(
                    "recording %s (%s) %s",
                    sample.key,
                    sample.encoding,
                    "with a permissive schema: unknown schema name"
                    if spec.status == "unknown_schema"
                    else "without schema: not JSON",
                )

    def _run_backfills(self) -> None:
        while self._backfills:
            asked_ns = self._backfills[0][0]
            oldest = self.queue.oldest_ns()
            if oldest is not None and oldest <= asked_ns and not self._stopping.is_set():
                return  # the live samples that came before it are judged first
            _asked, samples = self._backfills.popleft()
            seen = self._live_digests or set()
            fresh = [s for s in samples if digest(s.key, s.payload) not in seen]
            if self.trigger.recording:
                for sample in fresh:
                    self._write(sample)
            self._live_digests = None
            self.backfilled += len(fresh)
            if samples:
                log.info(
                    "wrote %d samples the killed logger missed (%d it had, or came live too)",
                    len(fresh),
                    len(samples) - len(fresh),
                )

    def _keep_pre_roll(self, sample: Sample) -> None:
        self._pre_roll.append(sample)
        self._pre_roll_size += len(sample.payload)
        horizon = sample.log_time_ns - int(self.settings.pre_roll_s * NS)
        while self._pre_roll and (
            self._pre_roll[0].log_time_ns < horizon
            or self._pre_roll_size > self.settings.pre_roll_bytes
        ):
            self._pre_roll_size -= len(self._pre_roll.popleft().payload)

    def _run_commands(self) -> None:
        while self._commands:
            asked_ns = self._commands[0][0]
            oldest = self.queue.oldest_ns()
            if oldest is not None and oldest <= asked_ns and not self._stopping.is_set():
                return  # samples that arrived before the request go first (into the dive it stops)
            _asked, action, note, done, result = self._commands.popleft()
            try:
                if action == "split":
                    if self._dive is not None:
                        self._rotate("split by request")
                else:
                    self._apply(self.trigger.command(action), note)
            except Exception as exc:
                result.append(exc)
            self._publish_status()
            done.set()

    def _periodic(self, now: float) -> None:
        self._apply(self.trigger.tick(self.log_time.now()), "")
        if self._part is not None:
            try:
                size = self._part.flush()
            except OSError as exc:
                self._write_failed(exc)
            else:
                part = self.settings.part
                age_ns = time.time_ns() - self._part.started_ns
                if size >= part.split_size_bytes or age_ns >= part.split_time_ns:
                    self._rotate(
                        "split by size" if size >= part.split_size_bytes else "split by time"
                    )
            if self._part is not None:
                self._store.heartbeat(self._part.flushed_ns, self._part.flushed_tail)
        elif self.trigger.recording and now >= self._retry_at:
            if self._dive is None:
                self._begin_dive()
            else:
                self._open_part()
        self._publish_status()

    def _fsync(self) -> None:
        if self._part is not None:
            try:
                self._part.fsync()
            except OSError as exc:
                self._write_failed(exc)

    # -- dives and parts ----------------------------------------------------------------
    def _apply(self, decision: str | None, note: str) -> None:
        if decision == "start":
            self._note = note
            self._sequences.clear()
            self._closed_bytes = self._dive_messages = self._closed_frames_missed = 0
            self._begin_dive()
        elif decision == "stop" and self._dive is not None and self._folder is not None:
            self._close_part("dive ended")
            self._store.close_dive(self._dive, self._folder, time.time_ns())
            log.info("dive %s ended: %d messages", self._dive.dive_id, self._dive_messages)
            self._dive = self._folder = None
            self._publish_status()

    def _begin_dive(self) -> None:
        """Open the dive's folder (or the one to resume) and its first part here."""
        try:
            self._dive, self._folder, self._resumed = self._store.open_dive(
                time.time_ns(), self.settings.trigger
            )
        except OSError as exc:  # retried by _periodic while the trigger says "diving"
            self._write_failed(exc)
            return
        if self._note:
            self._dive.notes.append(self._note)
        self._part_no = max(part_numbers(self._folder), default=0)
        if self._resumed and self._store.resumed_flushed_ns:
            # fetched from a little before the flushed mark (the launcher's clock may have
            # stamped those samples later than ours did); what was flushed is skipped by digest
            self._live_digests = set(self._store.resumed_tail)
            with self._lock:
                self._resume_since_ns = self._store.resumed_flushed_ns - FETCH_MARGIN_NS
        self._open_part()
        pre_roll, self._pre_roll, self._pre_roll_size = self._pre_roll, deque(), 0
        for sample in pre_roll:
            self._write(sample)
        log.info(
            "dive %s started (%s%s)",
            self._dive.dive_id,
            self.settings.trigger,
            ", resumed after a restart" if self._resumed else "",
        )

    def _open_part(self) -> None:
        assert self._dive is not None and self._folder is not None
        now = time.time_ns()
        self._part_no += 1
        path = part_path(self._folder, self._dive.dive_id, self._part_no)
        dive_meta = {
            **self.settings.metadata,
            "dive_id": self._dive.dive_id,
            "vehicle": self.settings.vehicle,
            "trigger": self.settings.trigger,
            "part": str(self._part_no),
            "dive_started": utc(self._dive.started_ns),
            "part_started": utc(now),
            "resumed": str(self._resumed and self._part_no > 1).lower(),
            "note": self._note,
        }
        try:
            self._part = PartWriter(
                path,
                self.settings.part,
                self.catalog,
                {"seapick.dive": dive_meta, **self.settings.extra_metadata},
                self.settings.attachments,
                now,
                self._sequences,
            )
        except OSError as exc:
            self._part = None
            self._write_failed(exc)
            return
        self._write_error = ""
        self._dive.parts.append(
            {"part": self._part_no, "file": path.name, "started_ns": now, "resumed": self._resumed}
        )
        self._save_dive()

    def _close_part(self, reason: str) -> None:
        part, self._part = self._part, None
        if part is None:
            return
        try:
            part.close(
                {"reason": reason, "messages": str(part.messages), "ended": utc(time.time_ns())}
            )
            if part.messages == 0 and self._part_no > 1 and self._dive is not None:
                # a split just before the end left nothing in it: no empty part in the set
                part.path.unlink()
                self._dive.parts = [e for e in self._dive.parts if e.get("part") != self._part_no]
                self._part_no -= 1
                self._save_dive()
                return
            self._closed_bytes += part.path.stat().st_size
        except OSError as exc:
            self._write_failed(exc)
        self._closed_frames_missed += part.frames_missed
        if self._dive is not None:
            for entry in self._dive.parts:
                if entry.get("part") == self._part_no:
                    entry.update(ended_ns=time.time_ns(), messages=part.messages, closed=True)
            self._save_dive()

    def _rotate(self, reason: str) -> None:
        self._close_part(reason)
        self._open_part()

    def _save_dive(self) -> None:
        if self._dive is not None and self._folder is not None:
            try:
                self._dive.save(self._folder)
            except OSError as exc:
                self._write_failed(exc)

    def _write_failed(self, exc: OSError) -> None:
        if not self._write_error:
            log.error("cannot write the dive log: %s", exc)
        self._write_error = f"{type(exc).__name__}: {exc}"
        self._retry_at = time.monotonic() + self.settings.retry_s
        part, self._part = self._part, None
        if part is not None:
            # the disk is failing: the file stays as it is (recoverable)
            with contextlib.suppress(Exception):
                part.close({"reason": f"write error: {exc}"})

    def _publish_status(self) -> None:
        part = self._part
        kinds = list(self._kinds.values())
        status = RecorderStatus(
            recording=self.trigger.recording,
            dive_id=self._dive.dive_id if self._dive else "",
            part=self._part_no if self._dive else 0,
            path=str(part.path) if part else "",
            messages=self._dive_messages,
            bytes=self._closed_bytes + (part.size() if part else 0),
            channels=part.channel_count if part else 0,
            dropped_write=self._dropped_write,
            unknown_schema=kinds.count("unknown_schema"),
            not_json=kinds.count("not_json"),
            frames_missed=self._closed_frames_missed + (part.frames_missed if part else 0),
            write_error=self._write_error,
        )
        with self._lock:
            self._status = status
