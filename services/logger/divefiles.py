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
from typing import IO, Any

import mcap.writer
import zstandard
from mcap.writer import CompressionType, Writer

from services.logger.channels import ChannelCatalog, ChannelSpec, probe_stamp
from services.logger.samplequeue import Sample

NS = 1_000_000_000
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
        self._file: IO[bytes] = open(path, "xb", buffering=1 << 20)  # noqa: SIM115 - owned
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
        self.active_path.write_text(json.dumps({"dive_id": dive_id, "pid": os.getpid()}) + "\n")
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
        self.active_path.write_text(
            json.dumps({"dive_id": record.dive_id, "pid": os.getpid()}) + "\n"
        )
        return record, folder

    def _close_stale(self, folder: Path, record: DiveRecord) -> None:
        if record.open:
            record.open, record.interrupted = False, True
            record.save(folder)
        self.active_path.unlink(missing_ok=True)

    def heartbeat(self) -> None:
        with contextlib.suppress(OSError):
            os.utime(self.active_path)

    def close_dive(self, record: DiveRecord, folder: Path, now_ns: int) -> None:
        record.open = False
        record.ended_ns = now_ns
        record.save(folder)
        self.active_path.unlink(missing_ok=True)
