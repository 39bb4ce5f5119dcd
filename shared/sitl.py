"""ArduSub SITL's ports and launcher (../shared/ardusub/README.md), for whoever starts or reaches it.

Instance N: MAVLink serial0 (the GCS link) on tcp 127.0.0.1:5760+10N, serial1/2 on 5762+10N and
5763+10N, the JSON physics backend on udp 127.0.0.1:9002+10N. The launcher is named by the
``ARDUSUB_SITL`` environment variable (.ci/run sets it to ../shared/ardusub/run when it exists)
or a config key. Pure, apart from looking at files and binding test sockets.
"""

from __future__ import annotations

import os
import random
import socket
from pathlib import Path

ENV = "ARDUSUB_SITL"
MAVLINK_BASE_PORT = 5760
JSON_BASE_PORT = 9002
PORTS_PER_INSTANCE = 10
MAX_INSTANCE = 255  # SITL keeps its instance in a byte (1101 runs as 77)
DIVE_INSTANCES = range(100, 200)  # `seapick dive` picks among these (tests: 1..99, 200..)


def _check(instance: int) -> None:
    if not 0 <= instance <= MAX_INSTANCE:
        raise ValueError(
            f"instance {instance}: expected 0..{MAX_INSTANCE} (ports 5760/9002 + 10 N)"
        )


def mavlink_port(instance: int) -> int:
    """SITL's serial0 (the GCS link, tcp; SITL listens) for ``INSTANCE=N``: 5760 + 10 N."""
    _check(instance)
    return MAVLINK_BASE_PORT + PORTS_PER_INSTANCE * instance


def json_port(instance: int) -> int:
    """SITL's JSON physics port (udp; SITL sends its servo packets there): 9002 + 10 N."""
    _check(instance)
    return JSON_BASE_PORT + PORTS_PER_INSTANCE * instance


def mavlink_endpoint(instance: int) -> str:
    """What a GCS connects to (the vehicle service's ``mavlink``): ``tcp:127.0.0.1:5760+10N``."""
    return f"tcp:127.0.0.1:{mavlink_port(instance)}"


def instance_free(instance: int) -> bool:
    """No one holds instance N's ports now (tcp 5760..5763 + 10 N, udp 9002 + 10 N)."""
    base = mavlink_port(instance)
    try:
        for port in (base, base + 2, base + 3):
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                s.bind(("127.0.0.1", port))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", json_port(instance)))
    except OSError:
        return False
    return True


def free_instance(candidates: range = DIVE_INSTANCES) -> int:
    """A free instance among ``candidates``, tried in random order (others may start theirs)."""
    order = list(candidates)
    random.shuffle(order)
    for n in order:
        if instance_free(n):
            return n
    raise RuntimeError(
        f"no free ArduSub SITL instance in {candidates.start}..{candidates.stop - 1}"
    )


def resolve_launcher(configured: str = "", key: str = "sitl_launcher") -> Path:
    """The SITL launcher: ``configured`` or else $ARDUSUB_SITL, absolute; ValueError in one line
    naming what to set when there is none or it is not an executable file."""
    value = (configured or os.environ.get(ENV, "")).strip()
    if not value:
        raise ValueError(
            f"the ardusub-sitl autopilot needs the ArduSub SITL launcher: set {ENV} "
            f"(e.g. {ENV}=../shared/ardusub/run) or [sim.vehicle] {key}"
        )
    path = Path(value).expanduser().resolve()
    if not (path.is_file() and os.access(path, os.X_OK)):
        where = f"[sim.vehicle] {key}" if configured else ENV
        raise ValueError(f"{where} = {value}: not an executable ArduSub SITL launcher")
    return path
