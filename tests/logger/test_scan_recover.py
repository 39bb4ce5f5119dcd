"""Cut and damaged MCAP files: the scan keeps every complete message, recover makes them valid."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from services.logger.channels import ChannelCatalog
from services.logger.divefiles import PartSettings, PartWriter
from services.logger.logfile import DiveLog, LogError
from services.logger.recover import recover
from services.logger.samplequeue import Sample
from services.logger.scan import NotMcap, ScanEnd, scan
from shared.messages import CompressedImage, Health, Time, encode, encoding_of
from tests.logger.conftest import seapick


def write_part(
    path: Path, n: int, size: int, chunk_size: int, flush_every: int = 0, compression: str = "zstd"
) -> list[bytes]:
    """A real part as the logger writes it; returns the payloads in order."""
    settings = PartSettings(chunk_size=chunk_size, compression=compression)
    w = PartWriter(
        path, settings, ChannelCatalog(), {"seapick.dive": {"dive_id": "t"}}, (), time.time_ns(), {}
    )
    payloads = []
    for i in range(n):
        if i % 3 == 0:
            p = encode(Health(stamp_ns=i + 1, service="s", state="ok", counters={"i": i}))
            w.write(Sample("seapick/rov1/s/health", encoding_of(Health), p, 1_000 + i))
        else:
            p = encode(
                CompressedImage(
                    timestamp=Time.from_ns(i + 1),
                    frame_id="c",
                    data=os.urandom(size),
                    format="jpeg",
                    sequence=i,
                )
            )
            w.write(
                Sample("seapick/rov1/camera/top/image", encoding_of(CompressedImage), p, 1_000 + i)
            )
        payloads.append(p)
        if flush_every and (i + 1) % flush_every == 0:
            w.flush()
    w.close()
    return payloads


def scanned(path: Path) -> tuple[list[bytes], ScanEnd]:
    from mcap.records import Message

    end = ScanEnd()
    with open(path, "rb") as f:
        return [r.data for r in scan(f, end) if isinstance(r, Message)], end


def test_every_cut_keeps_a_prefix_and_recovers_to_a_valid_indexed_file(tmp_path):
    full = tmp_path / "full.mcap"
    payloads = write_part(full, 120, 3_000, chunk_size=1 << 20, flush_every=10)
    data = full.read_bytes()
    got_full, end = scanned(full)
    assert got_full == payloads and end.complete
    previous = -1
    for cut in sorted({*range(8, len(data), max(1, len(data) // 60)), len(data) - 1}):
        part = tmp_path / "cut.mcap"
        part.write_bytes(data[:cut])
        got, end = scanned(part)
        assert got == payloads[: len(got)], cut  # a prefix, in order, byte for byte
        assert len(got) >= previous  # more file, never fewer messages
        previous = len(got)
        report = recover(part, tmp_path / "out.mcap")
        with open(tmp_path / "out.mcap", "rb") as f:
            reader = make_reader(f)
            assert reader.get_summary() is not None
            out = [m.data for _s, _c, m in reader.iter_messages(log_time_order=False)]
        assert out == got and report.messages == len(got)
    assert previous == len(payloads)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_a_cut_chunk_gives_up_its_complete_messages(tmp_path, compression):
    full = tmp_path / "one-chunk.mcap"
    payloads = write_part(full, 60, 40_000, chunk_size=64 << 20, compression=compression)
    data = full.read_bytes()
    part = tmp_path / "cut.mcap"
    part.write_bytes(data[: len(data) * 2 // 3])  # inside the only chunk
    got, end = scanned(part)
    assert not end.complete and end.reason == "cut inside a chunk"
    assert 10 < len(got) < 60 and got == payloads[: len(got)] and end.partial_messages == len(got)
    report = recover(part)
    assert report.partial_messages == len(got)
    assert sum(1 for _ in DiveLog([report.output]).messages()) == len(got)


def test_a_damaged_chunk_stops_the_scan_after_the_good_ones(tmp_path):
    full = tmp_path / "full.mcap"
    payloads = write_part(full, 60, 2_000, chunk_size=1 << 20, flush_every=20)
    data = bytearray(full.read_bytes())
    with open(full, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    second = sorted(chunks, key=lambda c: c.chunk_start_offset)[1]
    middle = second.chunk_start_offset + second.chunk_length // 2
    data[middle : middle + 64] = bytes(64)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    got, end = scanned(bad)
    assert got == payloads[:20] and ("CRC" in end.reason or "decompress" in end.reason), end


def test_not_mcap_files_and_bad_outputs_are_refused_with_a_reason(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"hello, not an mcap file at all")
    with pytest.raises(NotMcap):
        recover(junk)
    with pytest.raises(LogError, match="bad magic"):
        DiveLog([junk])
    out = seapick("log", "recover", str(junk))
    assert out.returncode == 2 and "junk.mcap" in out.stderr and "bad magic" in out.stderr
    out = seapick("log", "recover", str(tmp_path / "missing.mcap"))
    assert out.returncode == 2 and "no such file" in out.stderr
    good = tmp_path / "good.mcap"
    write_part(good, 3, 10, chunk_size=1024)
    with pytest.raises(ValueError, match="different file"):
        recover(good, good)
    out = seapick("log", "info", str(tmp_path / "nowhere"))
    assert (
        out.returncode == 2
        and "no such file or folder" in out.stderr
        and "Traceback" not in out.stderr
    )


def test_the_zstd_level_is_the_configured_one(tmp_path):
    import json as _json

    from services.logger.divefiles import ZSTD

    sizes = {}
    for level in (1, 19):
        path = tmp_path / f"l{level}.mcap"
        w = PartWriter(path, PartSettings(zstd_level=level), ChannelCatalog(), {}, (), 1, {})
        for i in range(2000):  # compressible telemetry: the levels differ in size
            p = _json.dumps(
                {
                    "stamp_ns": i + 1,
                    "service": "s",
                    "state": "ok",
                    "counters": {"i": i, "j": i * 7 % 13},
                }
            ).encode()
            w.write(Sample("seapick/rov1/s/health", encoding_of(Health), p, 1_000 + i))
        w.close()
        sizes[level] = path.stat().st_size
        assert ZSTD.level == level
        assert sum(1 for _ in DiveLog([path]).messages()) == 2000
    assert sizes[19] < sizes[1]
