"""A dive on disk: numbered MCAP parts in one folder, plus the marker of the open dive.

    <directory>/<dive id>/<dive id>_001.mcap, _002.mcap, ...   one file set per dive
    <directory>/<dive id>/dive.json                            parts, start, end, vehicle
    <directory>/ACTIVE-<vehicle>.json                          the open dive; touched on every
                                                               flush (its mtime is a heartbeat)

A logger that was killed leaves ``ACTIVE`` behind: the restarted logger continues that dive in a
new part when the heartbeat is recent (``resume_window_s``), else it starts a new dive. Every part
starts with the dive's metadata records and attachments, so each file stands on its own.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mcap.writer
import zstandard
from mcap.writer import CompressionType, Writer

from services.logger.channels import ChannelCatalog, ChannelSpec, probe_stamp
from services.logger.samplequeue import Sample, digest
from shared.runtime.history import is_video

NS = 1_000_000_000
# The launcher and the logger stamp a sample's arrival each by its own clock, microseconds to
# (on a loaded machine, seen: more than a quarter of a second) apart: a restarted logger fetches
# from FETCH_MARGIN_NS before the flushed mark, and skips what the digests of its predecessor's
# last TAIL_NS of flushed samples say it already has (the skew cuts both ways). In lockstep
# both stamp the sender's tick: no skew.
FETCH_MARGIN_NS = 1_500_000_000
TAIL_NS = 2 * FETCH_MARGIN_NS
PROFILE = ""  # no MCAP profile: plain json + jsonschema channels
LIBRARY = "seapick-logger"
COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
_PART = re.compile(r"_(\d{3,})\.mcap$")


@dataclass(frozen=True)
class Attachment:
    name: str
    media_type: str
    data: bytes
    create_time_ns: int = 0


class _ZstdAtLevel:
    """Stands in for the ``zstandard`` module inside ``mcap.writer``, which compresses every
    chunk with ``zstandard.compress(data)`` (level 3, no way to ask for another). Level 1 is
    three times faster on camera frames (base64 JPEG) for the same size. Should mcap change how
    it compresses, this is simply not used and chunks stay level 3."""

    def __init__(self) -> None:
        self.level = 3
        self._compressors: dict[int, zstandard.ZstdCompressor] = {}

    def compress(self, data: bytes, level: int | None = None) -> bytes:
        lvl = self.level if level is None else level
        c = self._compressors.get(lvl)
        if c is None:
            c = self._compressors[lvl] = zstandard.ZstdCompressor(level=lvl)
        return c.compress(data)

    def __getattr__(self, name: str) -> Any:
        return getattr(zstandard, name)


ZSTD = _ZstdAtLevel()
if getattr(mcap.writer, "zstandard", None) is zstandard:
    mcap.writer.zstandard = ZSTD


@dataclass(frozen=True)
class PartSettings:
    chunk_size: int = 1 << 20
    compression: str = "zstd"
    zstd_level: int = 1
    split_size_bytes: int = 1 << 30
    split_time_ns: int = 1800 * NS


def utc(stamp_ns: int) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(stamp_ns / NS))


@dataclass
class _Channel:
    id: int
    spec: ChannelSpec
    sequence: int = 0
    last_frame: int | None = None


class HeldWrites:
    """A file that takes what the MCAP writer writes and hands it to the OS only at ``flush``:
    a kill -9 leaves the file exactly as of the last flush, so "flushed up to" is exact (a
    plain buffered file writes a full chunk through whenever its buffer overflows)."""

    def __init__(self, path: Path) -> None:
        self._raw = open(path, "xb", buffering=0)  # noqa: SIM115 - owned, closed by close()
        self._held = bytearray()

    def write(self, data: bytes) -> int:
        self._held += data
        return len(data)

    def tell(self) -> int:
        return self._raw.tell() + len(self._held)

    def flush(self) -> None:
        with memoryview(self._held) as held:
            done = 0
            while done < len(held):
                done += self._raw.write(held[done:])
        self._held.clear()

    def fileno(self) -> int:
        return self._raw.fileno()

    @property
    def closed(self) -> bool:
        return self._raw.closed

    def close(self) -> None:
        self._raw.close()


class PartWriter:
    """One MCAP file: schemas and channels registered as keys appear, messages in chunks."""

    def __init__(
        self,
        path: Path,
        settings: PartSettings,
        catalog: ChannelCatalog,
        metadata: dict[str, dict[str, str]],
        attachments: Iterable[Attachment],
        now_ns: int,
        sequences: dict[tuple[str, str], int],
    ) -> None:
        self.path = path
        self._sequences = sequences  # per channel, continued across the parts of a dive
        self.started_ns = now_ns
        self._file = HeldWrites(path)
        ZSTD.level = settings.zstd_level  # one logger per process: one level
        self._writer = Writer(
            self._file,
            chunk_size=settings.chunk_size,
            compression=COMPRESSION[settings.compression],
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._catalog = catalog
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], _Channel] = {}
        self.messages = 0
        self.frames_missed = 0  # publisher frame counters that skipped (lost before us)
        self.newest_ns = 0  # the latest log time written
        self.flushed_ns = 0  # ... and handed to the OS (what a kill -9 cannot take)
        self.flushed_tail: list[int] = []  # digests of the samples flushed in its last TAIL_NS
        self._since_flush: list[Sample] = []  # digested at the flush, only those in the tail
        self._tail: list[tuple[int, int]] = []  # (log time, digest) of flushed_tail
        for name, data in metadata.items():
            self._writer.add_metadata(name, data)
        for a in attachments:
            self._writer.add_attachment(a.create_time_ns, now_ns, a.name, a.media_type, a.data)
        self._writer.flush()
        self._file.flush()

    @property
    def channel_count(self) -> int:
        return len(self._channels)

    def specs(self) -> list[ChannelSpec]:
        return [c.spec for c in self._channels.values()]

    def write(self, sample: Sample) -> ChannelSpec:
        ident = (sample.key, sample.encoding)
        ch = self._channels.get(ident)
        if ch is None:
            ch = self._register(sample.key, sample.encoding)
        stamp = (
            probe_stamp(sample.payload, sample.log_time_ns)
            if ch.spec.message_encoding == "json"
            else None
        )
        publish_ns = stamp.publish_time_ns if stamp else sample.log_time_ns
        if stamp is not None and stamp.sequence is not None:
            if ch.last_frame is not None and stamp.sequence > ch.last_frame + 1:
                self.frames_missed += stamp.sequence - ch.last_frame - 1
            ch.last_frame = stamp.sequence
        ch.sequence += 1
        self._sequences[ident] = ch.sequence
        self._writer.add_message(
            ch.id, sample.log_time_ns, sample.payload, publish_ns, ch.sequence & 0xFFFFFFFF
        )
        self.messages += 1
        self.newest_ns = max(self.newest_ns, sample.log_time_ns)
        self._since_flush.append(sample)
        return ch.spec

    def _register(self, key: str, encoding: str) -> _Channel:
        spec = self._catalog.spec(key, encoding)
        schema_id = 0
        if spec.schema_encoding:
            schema_id = self._schemas.get(spec.schema_name, 0)
            if not schema_id:
                schema_id = self._writer.register_schema(
                    spec.schema_name, spec.schema_encoding, spec.schema_data
                )
                self._schemas[spec.schema_name] = schema_id
        meta = dict(spec.metadata)
        if spec.schema_name and not spec.schema_encoding:
            meta["schema_name"] = spec.schema_name
        channel_id = self._writer.register_channel(
            spec.topic, spec.message_encoding, schema_id, meta
        )
        ch = _Channel(channel_id, spec, self._sequences.get((key, encoding), 0))
        self._channels[(key, encoding)] = ch
        return ch

    def flush(self) -> int:
        """Write the open chunk and hand it to the OS (a kill -9 then loses nothing of it)."""
        self._writer.flush()
        self._file.flush()
        self.flushed_ns = self.newest_ns
        horizon = self.flushed_ns - TAIL_NS
        self._tail = [(t, d) for t, d in self._tail if t > horizon] + [
            (x.log_time_ns, digest(x.key, x.payload))
            for x in self._since_flush
            if x.log_time_ns > horizon and not is_video(x.key)  # video is not in the history
        ]
        self._since_flush = []
        self.flushed_tail = [d for _t, d in self._tail]
        return self._file.tell()

    def fsync(self) -> None:
        os.fsync(self._file.fileno())

    def size(self) -> int:
        return self._file.tell()

    def close(self, end_metadata: dict[str, str] | None = None) -> None:
        if self._file.closed:
            return
        try:
            if end_metadata:
                self._writer.add_metadata("seapick.part_end", end_metadata)
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()


def _alive(pid: object) -> bool:
    if not isinstance(pid, int) or pid <= 0 or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def part_path(folder: Path, dive_id: str, part: int) -> Path:
    return folder / f"{dive_id}_{part:03d}.mcap"


def part_numbers(folder: Path) -> list[int]:
    return sorted(int(m.group(1)) for p in folder.glob("*.mcap") if (m := _PART.search(p.name)))


@dataclass
class DiveRecord:
    """dive.json: what a dive folder holds."""

    dive_id: str
    vehicle: str
    started_ns: int
    trigger: str = ""
    parts: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    ended_ns: int = 0
    open: bool = True
    interrupted: bool = False  # a logger died with it open and did not come back in time

    def save(self, folder: Path) -> None:
        tmp = folder / "dive.json.tmp"
        tmp.write_text(json.dumps(self.__dict__, indent=1) + "\n")
        os.replace(tmp, folder / "dive.json")

    @classmethod
    def load(cls, folder: Path) -> DiveRecord:
        data = json.loads((folder / "dive.json").read_text())
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})


class DiveStore:
    """Where dives go; opens a new dive or resumes the one a killed logger left open."""

    def __init__(self, directory: Path, vehicle: str, resume_window_s: float) -> None:
        self.directory = directory
        self.vehicle = vehicle
        self.resume_window_s = resume_window_s
        self.active_path = directory / f"ACTIVE-{vehicle}.json"
        self._active: dict[str, Any] = {}
        # a resumed dive: the newest log time its killed logger had handed to the OS (what
        # came after it is fetched from the launcher's history), 0 when not known, and the
        # digests of what it flushed in the TAIL_NS before that
        self.resumed_flushed_ns = 0
        self.resumed_tail: list[int] = []

    def _mark_active(self, dive_id: str, flushed_ns: int = 0, tail: list[int] | None = None):
        self._active = {
            "dive_id": dive_id,
            "pid": os.getpid(),
            "flushed_ns": flushed_ns,
            "flushed_tail": tail or [],
        }
        tmp = self.active_path.with_name(self.active_path.name + ".tmp")
        tmp.write_text(json.dumps(self._active) + "\n")
        os.replace(tmp, self.active_path)

    def open_dive(self, now_ns: int, trigger: str) -> tuple[DiveRecord, Path, bool]:
        """The dive to write: (record, folder, resumed)."""
        self.directory.mkdir(parents=True, exist_ok=True)
        resumed = self._resumable(now_ns)
        if resumed is not None:
            return resumed[0], resumed[1], True
        base = f"{self.vehicle}-{time.strftime('%Y%m%d-%H%M%S', time.gmtime(now_ns / NS))}"
        dive_id, n = base, 1
        while (self.directory / dive_id).exists():
            n += 1
            dive_id = f"{base}-{n}"
        folder = self.directory / dive_id
        folder.mkdir()
        record = DiveRecord(dive_id, self.vehicle, now_ns, trigger)
        record.save(folder)
        self._mark_active(dive_id)
        return record, folder, False

    def _resumable(self, now_ns: int) -> tuple[DiveRecord, Path] | None:
        try:
            active = json.loads(self.active_path.read_text())
            age_s = now_ns / NS - self.active_path.stat().st_mtime
            folder = self.directory / str(active["dive_id"])
            record = DiveRecord.load(folder)
        except (OSError, ValueError, KeyError, TypeError):
            return None
        if _alive(active.get("pid")):
            # another logger is writing this dive right now (two launches, one folder): leave it
            raise FileExistsError(
                f"dive {record.dive_id} is being written by pid {active['pid']}; "
                f"give this logger its own directory"
            )
        if age_s > self.resume_window_s or record.vehicle != self.vehicle or not record.open:
            self._close_stale(folder, record)
            return None
        flushed, tail = active.get("flushed_ns", 0), active.get("flushed_tail", [])
        if isinstance(flushed, int) and flushed > 0 and isinstance(tail, list):
            self.resumed_flushed_ns = flushed
            self.resumed_tail = [d for d in tail if isinstance(d, int)]
        self._mark_active(record.dive_id, self.resumed_flushed_ns, self.resumed_tail)
        return record, folder

    def _close_stale(self, folder: Path, record: DiveRecord) -> None:
        if record.open:
            record.open, record.interrupted = False, True
            record.save(folder)
        self.active_path.unlink(missing_ok=True)

    def heartbeat(self, flushed_ns: int = 0, tail: list[int] | None = None) -> None:
        """The dive is being written (and, with ``flushed_ns``, on disk up to that time)."""
        with contextlib.suppress(OSError):
            if flushed_ns > self._active.get("flushed_ns", 0) and self._active:
                self._mark_active(self._active["dive_id"], flushed_ns, tail)
            else:
                os.utime(self.active_path)

    def close_dive(self, record: DiveRecord, folder: Path, now_ns: int) -> None:
        record.open = False
        record.ended_ns = now_ns
        record.save(folder)
        self.active_path.unlink(missing_ok=True)
