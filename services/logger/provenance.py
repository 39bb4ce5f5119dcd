"""What a dive log says about where it came from: software, host, launch file, calibration.

Each part's ``seapick.dive`` metadata record gets ``software_metadata()``; the calibration goes
into a ``seapick.calibration`` record; the launch file, the calibration file and any configured
files are attached. A file that cannot be read is reported (and named), never fatal: the dive
is still recorded.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import socket
import sys
import tomllib
from pathlib import Path

from services.logger.divefiles import Attachment

REPO = Path(__file__).resolve().parents[2]
ENV_LAUNCH_FILE = "SEAPICK_LAUNCH_FILE"
_MEDIA = {
    ".toml": "application/toml",
    ".json": "application/json",
    ".json5": "application/json5",
    ".csv": "text/csv",
    ".yaml": "application/yaml",
    ".yml": "application/yaml",
    ".txt": "text/plain",
    ".py": "text/x-python",
}


def software_version() -> str:
    from shared.cli import version

    return version()


def git_commit(repo: Path = REPO) -> str:
    """The checked-out commit of a source tree, read from .git (no git needed); "" if none."""
    git = repo / ".git"
    try:
        head = (git / "HEAD").read_text().strip()
        if not head.startswith("ref: "):
            return head
        ref = head[5:]
        if (git / ref).exists():
            return (git / ref).read_text().strip()
        for line in (git / "packed-refs").read_text().splitlines():
            if line.endswith(" " + ref):
                return line.split(" ", 1)[0]
    except OSError:
        pass
    return ""


def software_metadata() -> dict[str, str]:
    return {
        "software": "seapick",
        "software_version": software_version(),
        "git_commit": git_commit(),
        "host": socket.gethostname(),
        "python": platform.python_version(),
        "pid": str(os.getpid()),
    }


def launch_file(configured: str) -> str:
    """The launch file this logger was started from: the ``launch_file`` param, else
    $SEAPICK_LAUNCH_FILE, else the launcher's spec on this process's command line."""
    if configured:
        return configured
    if os.environ.get(ENV_LAUNCH_FILE):
        return os.environ[ENV_LAUNCH_FILE]
    # Launched by shared.runtime.launcher: argv[1] is the child's JSON spec (see child.py).
    if len(sys.argv) > 1 and sys.argv[1].startswith("{"):
        try:
            return str(json.loads(sys.argv[1]).get("common", {}).get("launch_file", ""))
        except (ValueError, AttributeError):
            return ""
    return ""


def default_calibration_file() -> str:
    from shared.kinematics.calibration import DEFAULT_CALIBRATION_FILE, data_path

    return str(data_path(DEFAULT_CALIBRATION_FILE))


def calibration_metadata(path: str, data: bytes) -> dict[str, str]:
    """The calibration's scalar settings (tables are in the attachment) as strings."""
    out = {"file": path, "sha256": hashlib.sha256(data).hexdigest()}
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        out["error"] = f"not TOML: {exc}"
        return out

    def walk(prefix: str, node: dict) -> None:
        for key, value in node.items():
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(name + ".", value)
            elif not isinstance(value, list):
                out[name] = str(value)

    walk("", doc)
    return out


def attachment(path: str, name: str | None = None) -> Attachment:
    p = Path(path)
    data = p.read_bytes()
    return Attachment(
        name or p.name,
        _MEDIA.get(p.suffix.lower(), "application/octet-stream"),
        data,
        int(p.stat().st_mtime * 1e9),
    )


CONFIG_SUFFIXES = {".toml", ".json", ".json5", ".yaml", ".yml", ".py", ".csv"}
MAX_CONFIG_BYTES = 8 << 20


def launch_references(launch: str) -> list[tuple[str, str]]:
    """(``section.key``, path) of every config file a launch file names (a mission script, a
    calibration, ...): string values that are existing files with a config suffix."""
    if not launch:
        return []
    base = Path(launch).resolve().parent
    try:
        doc = tomllib.loads(Path(launch).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return []
    out: list[tuple[str, str]] = []

    def walk(prefix: str, node: object) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                walk(f"{prefix}.{key}" if prefix else str(key), value)
        elif isinstance(node, str) and Path(node).suffix.lower() in CONFIG_SUFFIXES:
            for candidate in (Path(node), base / node, base.parent / node):
                if candidate.is_file() and candidate.stat().st_size <= MAX_CONFIG_BYTES:
                    out.append((prefix, str(candidate)))
                    break

    walk("", doc)
    return out


def collect(
    launch: str, calibration: str, extra: list[str]
) -> tuple[tuple[Attachment, ...], dict[str, dict[str, str]], list[str]]:
    """Attachments, extra metadata records and the problems met (each naming its file)."""
    attachments: list[Attachment] = []
    records: dict[str, dict[str, str]] = {}
    problems: list[str] = []
    wanted = [
        ("launch file", f"launch/{Path(launch).name}", launch),
        ("calibration", f"calibration/{Path(calibration).name}", calibration),
    ]
    wanted += [
        (where, f"config/{where}/{Path(p).name}", p) for where, p in launch_references(launch)
    ]
    wanted += [("attach", Path(p).name, p) for p in extra]
    seen: set[str] = set()
    for role, name, path in wanted:
        if not path or name in seen:
            continue
        try:
            a = attachment(path, name)
        except OSError as exc:
            problems.append(f"{role} {path}: {exc.strerror or exc}")
            continue
        seen.add(name)
        attachments.append(a)
        if role == "calibration":
            records["seapick.calibration"] = calibration_metadata(path, a.data)
    return tuple(attachments), records, problems
