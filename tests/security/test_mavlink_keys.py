"""``seapick keys mavlink`` and the MAVLink signing key file: 32 bytes as 64 hex digits, mode
0600; every bad file or path is refused in one line naming it."""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from shared.security.keys import KeyError_
from shared.security.mavlink_signing import (
    KEY_BYTES,
    key_file_problem,
    new_key,
    read_key,
    write_key,
)

REPO = Path(__file__).resolve().parents[2]


def keys(*args: str, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "shared.cli", "keys", "mavlink", *args],
        cwd=REPO,
        input=stdin,
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
        timeout=60,
    )


def test_the_cli_writes_a_private_key_that_reads_back(tmp_path):
    path = tmp_path / "mavlink.key"
    r = keys("--out", str(path))
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert len(read_key(path)) == KEY_BYTES
    assert path.read_text().strip() == read_key(path).hex()
    # never replaced by accident; --force does
    before = path.read_bytes()
    r = keys("--out", str(path))
    assert r.returncode == 2 and "exists already" in r.stderr and r.stderr.count("\n") == 1
    assert path.read_bytes() == before
    assert keys("--out", str(path), "--force").returncode == 0
    assert path.read_bytes() != before


def test_a_passphrase_gives_mavproxys_key(tmp_path):
    path = tmp_path / "p.key"
    r = keys("--out", str(path), "--passphrase-stdin", stdin="sea pick\n")
    assert r.returncode == 0, r.stderr
    assert read_key(path) == hashlib.sha256(b"sea pick").digest()
    r = keys("--out", str(tmp_path / "q.key"), "--passphrase-stdin", stdin="\n")
    assert r.returncode == 2 and "empty passphrase" in r.stderr


@pytest.mark.parametrize(
    "where, reason",
    [("nodir/k.key", "does not exist"), (".", "is a directory")],
)
def test_a_bad_path_is_refused_in_one_line(tmp_path, where, reason):
    r = keys("--out", str(tmp_path / where))
    assert r.returncode == 2
    assert reason in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "content, reason",
    [
        (b"", "found 0 characters"),
        (b"ab" * 31 + b"\n", "found 62 characters"),
        (b"ab" * 33 + b"\n", "found 66 characters"),
        (b"g" * 64 + b"\n", "not hex"),
        ("é".encode() * 32 + b"\n", "not hex"),
        (b"00" * 32 + b"\n", "all-zero"),
        (bytes(range(32)), "found"),  # raw bytes are not the format
        (b"a" * 10_000, "too big"),
    ],
)
def test_a_bad_key_file_is_refused_naming_it(tmp_path, content, reason):
    path = tmp_path / "bad.key"
    path.write_bytes(content)
    path.chmod(0o600)
    with pytest.raises(KeyError_) as e:
        read_key(path)
    assert reason in str(e.value) and str(path) in str(e.value) and "\n" not in str(e.value)
    assert key_file_problem(str(path)) == str(e.value)


def test_a_readable_missing_or_directory_key_is_refused(tmp_path):
    path = write_key(tmp_path / "k.key", new_key())
    path.chmod(0o644)
    assert "chmod 600" in key_file_problem(str(path))
    assert "missing" in key_file_problem(str(tmp_path / "none.key"))
    assert "is a directory" in key_file_problem(str(tmp_path))
    assert key_file_problem("") is None  # signing off


def test_the_key_file_accepts_surrounding_whitespace_only(tmp_path):
    key = new_key()
    path = tmp_path / "k.key"
    path.write_text(f"  {key.hex().upper()}\r\n")
    path.chmod(0o600)
    assert read_key(path) == key
