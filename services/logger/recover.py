"""``seapick log recover``: a cut or damaged MCAP file -> a valid, indexed one.

Every complete record is kept: schemas, channels, messages (also those of a cut last chunk),
metadata and attachments, in their order. A ``seapick.recovered`` metadata record says what
was recovered and where the source stopped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from services.logger.scan import ScanEnd, scan


@dataclass(frozen=True)
class RecoverReport:
    source: str
    output: str
    messages: int
    channels: int
    schemas: int
    attachments: int
    metadata: int
    complete: bool  # the source already had a complete data section
    stopped_at: int  # bytes of the source that held readable records
    source_size: int
    reason: str
    partial_messages: int

    def summary(self) -> str:
        state = (
            "was complete"
            if self.complete
            else f"stopped at byte {self.stopped_at} of {self.source_size} ({self.reason})"
        )
        return (
            f"{self.output}: {self.messages} messages on {self.channels} channels, "
            f"{self.attachments} attachments, {self.metadata} metadata records "
            f"(source {state}; {self.partial_messages} messages from a cut chunk)"
        )


def default_output(source: Path) -> Path:
    return source.with_name(source.stem + ".recovered.mcap")


def recover(
    source: str | Path, output: str | Path | None = None, chunk_size: int = 1 << 20
) -> RecoverReport:
    src = Path(source)
    dst = Path(output) if output else default_output(src)
    if dst.resolve() == src.resolve():
        raise ValueError("the output must be a different file from the source")
    end = ScanEnd()
    counts = {"messages": 0, "attachments": 0, "metadata": 0}
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    tmp = dst.with_name(dst.name + ".part")
    with open(src, "rb") as f, open(tmp, "wb") as out:
        writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        started = False
        for record in scan(f, end):
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
                started = True
                continue
            if not started:
                writer.start()
                started = True
            if isinstance(record, Schema):
                if record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data
                    )
            elif isinstance(record, Channel):
                if record.id not in channel_ids:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schema_ids.get(record.schema_id, 0),
                        dict(record.metadata),
                    )
            elif isinstance(record, Message):
                new_id = channel_ids.get(record.channel_id)
                if new_id is None:  # its channel record was lost with the damage
                    continue
                writer.add_message(
                    new_id, record.log_time, record.data, record.publish_time, record.sequence
                )
                counts["messages"] += 1
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
                counts["metadata"] += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(
                    record.create_time, record.log_time, record.name, record.media_type, record.data
                )
                counts["attachments"] += 1
        if not started:
            writer.start()
        size = src.stat().st_size
        writer.add_metadata(
            "seapick.recovered",
            {
                "source": src.name,
                "source_bytes": str(size),
                "readable_bytes": str(end.offset),
                "complete": str(end.complete).lower(),
                "reason": end.reason,
                "messages": str(counts["messages"]),
                "from_cut_chunk": str(end.partial_messages),
            },
        )
        writer.finish()
    tmp.replace(dst)
    return RecoverReport(
        str(src),
        str(dst),
        counts["messages"],
        len(channel_ids),
        len(schema_ids),
        counts["attachments"],
        counts["metadata"],
        end.complete,
        end.offset,
        size,
        end.reason,
        end.partial_messages,
    )
