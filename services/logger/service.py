"""The logger service: a raw Zenoh subscriber on ``seapick/<vehicle>/**`` feeding the recorder.

Raw samples, not the typed bus: the payload bytes are written as they came (no decode and
re-encode) and the encoding names the schema. The logger runs on wall time (log_time is the
receive time); the messages' own stamps (sim time in a simulation) become publish_time.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import sys
from pathlib import Path

import zenoh

from services.logger import provenance
from services.logger.divefiles import NS, PartSettings
from services.logger.recorder import Recorder, RecorderSettings, RecorderStatus
from services.logger.samplequeue import Sample
from services.logger.trigger import make_rule
from shared.bus import Bus, Reject
from shared.config import Config, ConfigError
from shared.messages import DiveReply, DiveRequest, LoggerStatus
from shared.runtime import Health, history
from shared.topics import topic

log = logging.getLogger("seapick.logger")
STATUS = topic("logger/status")
DIVE = topic("logger/dive")
MIB = 1 << 20


def recorder_settings(config: Config, vehicle: str) -> tuple[RecorderSettings, list[str]]:
    """Settings from the checked config; also the problems met reading attached files."""
    try:
        rule = make_rule(
            config.trigger, config.trigger_key, config.trigger_field, config.trigger_idle
        )
    except ValueError as exc:
        raise ConfigError("logger", "trigger", str(exc)) from None
    calibration = config.calibration_file or provenance.default_calibration_file()
    launch = provenance.launch_file(config.launch_file)
    attachments, records, problems = provenance.collect(launch, calibration, list(config.attach))
    meta = {**provenance.software_metadata(), "launch_file": launch}
    part = PartSettings(
        chunk_size=config.chunk_kib * 1024,
        compression=config.compression,
        zstd_level=config.zstd_level,
        split_size_bytes=int(config.split_size_mib * MIB),
        split_time_ns=int(config.split_time_s * NS),
    )
    settings = RecorderSettings(
        directory=Path(config.directory).expanduser(),
        vehicle=vehicle,
        trigger=config.trigger,
        rule=rule,
        stop_delay_s=config.stop_delay_s,
        pre_roll_s=config.pre_roll_s,
        part=part,
        flush_interval_s=config.flush_interval_s,
        fsync_interval_s=config.fsync_interval_s,
        resume_window_s=config.resume_window_s,
        stop_at_summary=config.stop_at_summary,
        queue_bytes=int(config.queue_mib * MIB),
        queue_samples=config.queue_samples,
        metadata=meta,
        extra_metadata=records,
        attachments=attachments,
    )
    return settings, problems


def record_keys(config: Config, vehicle: str) -> list[str]:
    return [f"seapick/{vehicle}/**", *config.extra_keys]


def status_message(s: RecorderStatus, trigger: str, stamp_ns: int) -> LoggerStatus:
    return LoggerStatus(
        stamp_ns=stamp_ns,
        recording=s.recording,
        dive_id=s.dive_id,
        part=s.part,
        path=s.path,
        trigger=trigger,
        messages=s.messages,
        bytes=s.bytes,
        dropped=s.dropped_queue + s.dropped_write,
        channels=s.channels,
        queue_fill=s.queue_fill,
    )


def update_health(
    health: Health, s: RecorderStatus, recent_drops: int, problems: list[str]
) -> None:
    c = health.counters
    c["received"], c["written"] = s.received, s.messages
    c["dropped"], c["dropped.queue_full"], c["dropped.write_error"] = (
        s.dropped_queue + s.dropped_write,
        s.dropped_queue,
        s.dropped_write,
    )
    c["channels.unknown_schema"], c["channels.not_json"] = s.unknown_schema, s.not_json
    c["frames_missed"], c["bytes"], c["part"] = s.frames_missed, s.bytes, s.part
    c["after_end"], c["clock_repeats"] = s.after_end, s.clock_repeats
    health.figures["queue_fill"] = s.queue_fill
    if s.write_error:
        health.error(f"cannot write the dive log: {s.write_error}")
    elif recent_drops:
        health.degraded(
            f"disk cannot keep up: dropped {recent_drops} samples in the last 5 s "
            f"(queue {s.queue_fill:.0%} full)"
        )
    elif problems:
        health.degraded("; ".join(problems))
    else:
        health.ok()


async def run(config: Config, bus: Bus, clock, health: Health) -> None:
    settings, problems = await asyncio.to_thread(recorder_settings, config, bus.vehicle)
    for p in problems:
        log.warning("not attached: %s", p)
    # Zenoh's threads call on_sample with the GIL; let them take it within 0.5 ms from the
    # writer thread (Python's default is 5 ms), so a busy writer never holds up Zenoh's reader.
    sys.setswitchinterval(5e-4)
    recorder = Recorder(settings)
    recorder.start()
    excluded = [zenoh.KeyExpr(k) for k in config.exclude_keys]

    def on_sample(sample: zenoh.Sample) -> None:  # Zenoh's thread: enqueue only
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = sample.key_expr
        if excluded and any(ex.includes(key) for ex in excluded):
            return
        attachment = sample.attachment  # in lockstep: the sender's step, the sample's log time
        recorder.on_sample(
            str(key),
            str(sample.encoding),
            sample.payload.to_bytes(),
            attachment.to_bytes() if attachment is not None else None,
        )

    subs = [bus.session.declare_subscriber(k, on_sample) for k in record_keys(config, bus.vehicle)]

    async def on_dive(req: DiveRequest) -> DiveReply:
        try:
            s = await asyncio.to_thread(recorder.request, req.action, req.note)
        except (ValueError, TimeoutError) as exc:
            raise Reject(str(exc)) from None
        return DiveReply(
            stamp_ns=clock.now_ns(),
            recording=s.recording,
            dive_id=s.dive_id,
            part=s.part,
            path=s.path,
        )

    bus.serve(DIVE, on_dive)

    async def backfill(since_ns: int) -> None:
        """A resumed dive: what this logger's killed predecessor lost, from the launcher."""
        try:
            kept = await asyncio.to_thread(history.fetch, bus.session, bus.vehicle, since_ns)
        except Exception as exc:  # no launcher history (another launcher, old version): a gap
            log.warning("cannot fetch what the killed logger missed: %s", exc)
            kept = []
        samples = [
            Sample(k.key, k.encoding, k.payload.encode(), k.log_time_ns)
            for k in kept
            if not (excluded and any(ex.includes(zenoh.KeyExpr(k.key)) for ex in excluded))
        ]
        recorder.backfill(samples)
        health.counters["backfilled"] = health.counters.get("backfilled", 0) + len(samples)

    end_dive = True
    tasks: set[asyncio.Task] = set()
    drops: list[int] = []
    try:
        async for _ in clock.every(1.0 / config.status_hz):
            if not recorder.alive():
                end_dive = False
                raise RuntimeError(f"the writer thread stopped: {recorder.failure!r}")
            since = recorder.take_resume()
            if since:
                tasks.add(task := asyncio.create_task(backfill(since)))
                task.add_done_callback(tasks.discard)
            s = recorder.status()
            drops.append(s.dropped_queue + s.dropped_write)
            window = max(1, int(5 * config.status_hz))
            del drops[: -window - 1]
            update_health(health, s, drops[-1] - drops[0], problems)
            bus.publish(STATUS, status_message(s, config.trigger, clock.now_ns()))
    except Exception:
        end_dive = False  # a failure: the restarted logger continues this dive
        raise
    finally:
        for sub in subs:
            with contextlib.suppress(Exception):
                sub.undeclare()
        await asyncio.to_thread(recorder.stop, end_dive)
