"""MAVLink 2 signing: the key file (``seapick keys mavlink``) and pymavlink's signing set-up.

MAVLink 2 signing appends a 13-byte signature to every frame: link id, a 48-bit timestamp
(10 µs units since 2015-01-01) and the first 6 bytes of SHA-256(key + frame). With a key, a
receiver drops unsigned frames, frames signed with another key and replays (a timestamp not
newer than the last one of that stream). ArduPilot's rules (GCS_Signing.cpp), followed here:

- a 32-byte secret; ``SETUP_SIGNING`` with an all-zero key and timestamp 0 turns signing off,
  so an all-zero key file is refused;
- unsigned frames are accepted only for RADIO_STATUS and RADIO (a telemetry radio's own
  messages, which it cannot sign); ArduPilot also trusts everything on its channel 0 (USB, and
  SITL's serial0, tcp 5760), which no component here plays.

The key file is one line of 64 hex digits (32 bytes), mode 0600. ``key_from_passphrase`` is
SHA-256 of the passphrase's UTF-8 bytes, as MAVProxy's ``signing setup PASSPHRASE`` and
Mission Planner derive theirs, so a ground station given the same passphrase holds the same key.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import time
from pathlib import Path
from typing import Any

from shared.security.keys import SECRET_MODE, KeyError_, check_private

KEY_BYTES = 32
SIGNING_EPOCH_S = 1_420_070_400  # 2015-01-01T00:00:00Z, MAVLink's signing epoch
TICKS_PER_S = 100_000  # the signing timestamp counts 10 µs
MAX_FILE_BYTES = 4096  # a key file is 65 bytes; anything far bigger is not one
# Unsigned frames a signing receiver still takes (ArduPilot's accept_list): RADIO_STATUS, RADIO
UNSIGNED_ALLOWED = frozenset({109, 166})


def new_key() -> bytes:
    return secrets.token_bytes(KEY_BYTES)


def key_from_passphrase(passphrase: str) -> bytes:
    """SHA-256 of the passphrase (MAVProxy's and Mission Planner's derivation)."""
    if not passphrase:
        raise KeyError_("empty passphrase")
    return hashlib.sha256(passphrase.encode()).digest()


def _check_key(key: bytes, where: str) -> bytes:
    if len(key) != KEY_BYTES:
        raise KeyError_(f"{where}: a MAVLink signing key is {KEY_BYTES} bytes, got {len(key)}")
    if not any(key):
        raise KeyError_(f"{where}: an all-zero key turns MAVLink signing off; make a new key")
    return key


def write_key(path: str | Path, key: bytes, force: bool = False) -> Path:
    """Write ``key`` as 64 hex digits, mode 0600; KeyError_ says why the path will not do."""
    path = Path(path).expanduser()
    _check_key(key, str(path))
    if path.is_dir():
        raise KeyError_(f"{path}: is a directory; name the key file")
    if not path.parent.is_dir():
        raise KeyError_(f"{path}: directory {path.parent} does not exist")
    if path.exists() and not force:
        raise KeyError_(f"{path}: exists already (use --force to replace it)")
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | (0 if force else os.O_EXCL)
    try:
        fd = os.open(path, flags, SECRET_MODE)
    except OSError as exc:
        raise KeyError_(f"{path}: cannot write: {exc.strerror or exc}") from None
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    os.chmod(path, SECRET_MODE)
    return path


def read_key(path: str | Path) -> bytes:
    """The 32-byte key in ``path``; KeyError_ (one line, naming the file) if it is not one."""
    path = Path(path).expanduser()
    if path.is_dir():
        raise KeyError_(f"{path}: is a directory, not a MAVLink signing key file")
    if not path.exists():
        raise KeyError_(f"{path}: missing (make one with `seapick keys mavlink --out {path}`)")
    check_private(path)
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise KeyError_(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise KeyError_(f"{path}: too big for a MAVLink signing key (64 hex digits)")
    text = raw.strip()
    if len(text) != 2 * KEY_BYTES:
        raise KeyError_(
            f"{path}: a MAVLink signing key file is one line of {2 * KEY_BYTES} hex digits, "
            f"found {len(text)} characters (make one with `seapick keys mavlink --out FILE`)"
        )
    try:
        key = bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        raise KeyError_(f"{path}: not hex digits (0-9, a-f)") from None
    return _check_key(key, str(path))


def signing_timestamp(unix_s: float | None = None) -> int:
    """The signing timestamp for a Unix time (default now): 10 µs units since 2015."""
    now = time.time() if unix_s is None else unix_s
    return max(int((now - SIGNING_EPOCH_S) * TICKS_PER_S), 0)


def accept_unsigned(mav: Any, msg_id: int) -> bool:
    """pymavlink's ``allow_unsigned_callback``: only what a radio sends unsigned."""
    return msg_id in UNSIGNED_ALLOWED


def enable_signing(
    signing: Any, key: bytes, link_id: int = 0, timestamp: int | None = None
) -> None:
    """Sign outgoing frames with ``key`` and accept only signed ones on a pymavlink
    ``MAVLinkSigning`` (``mav.signing``): frames from a new stream must not be over a minute
    older than ``timestamp`` (default: now)."""
    if not 0 <= link_id <= 255:
        raise ValueError(f"link id {link_id} is not 0..255")
    signing.secret_key = _check_key(bytes(key), "signing key")
    signing.sign_outgoing = True
    signing.allow_unsigned_callback = accept_unsigned
    signing.link_id = link_id
    signing.timestamp = max(
        signing.timestamp, signing_timestamp() if timestamp is None else timestamp
    )


def disable_signing(signing: Any) -> None:
    signing.secret_key = None
    signing.sign_outgoing = False
    signing.allow_unsigned_callback = None


def is_rejected(msg: Any) -> bool:
    """A pymavlink BAD_DATA that is a frame dropped by signing (unsigned or a bad signature)."""
    return msg.get_type() == "BAD_DATA" and getattr(msg, "reason", "") == "Invalid signature"


def setup_signing_message(
    key: bytes, target_system: int, target_component: int, timestamp: int | None = None
) -> Any:
    """The SETUP_SIGNING message that gives an autopilot ``key`` (ArduPilot stores it and
    signs from then on; ``timestamp`` is its starting signing time, default now)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    return mavlink.MAVLink_setup_signing_message(
        target_system,
        target_component,
        list(_check_key(bytes(key), "signing key")),
        signing_timestamp() if timestamp is None else timestamp,
    )


def key_file_problem(value: str) -> str | None:
    """A param ``validate``: why the key file ``value`` will not do ("" is signing off)."""
    if not value:
        return None
    try:
        read_key(value)
    except KeyError_ as exc:
        return str(exc)
    return None
