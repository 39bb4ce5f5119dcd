"""``seapick sim vehicle --json-backend --instance N``: the twin's physics for ArduSub SITL.

Start it, then SITL with the same instance: ``MODEL=JSON INSTANCE=N ../shared/ardusub/run``
(SITL sends its servo packets to udp 127.0.0.1:9002+10N; MAVLink is SITL's, on tcp
127.0.0.1:5760+10N). The world options (``--seabed``, ``--current``, ``--set``) are the twin's.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from sim.vehicle.json_link import JsonBackend, json_port, physics_from_config


async def run_backend(config: dict[str, Any], args: argparse.Namespace) -> int:
    from sim.vehicle.cli import serve

    try:
        port = json_port(args.instance)
        backend = JsonBackend(physics_from_config(config), port=port)
        await backend.start()
    except (OSError, ValueError) as exc:
        print(f"seapick sim vehicle: {exc}", file=sys.stderr)
        return 2
    print(
        f"JSON physics backend for ArduSub SITL instance {args.instance} on udp "
        f"127.0.0.1:{port}; seabed {config['depth_m']:g} m, current {config['current_mps']:g} m/s. "
        "Ctrl-C stops.",
        flush=True,
    )
    try:
        await serve(args, lambda: backend_status(backend))
    finally:
        backend.close()
    return 0


def backend_status(backend: JsonBackend) -> str:
    ph = backend.physics
    s = ph.physics.state
    peer = "SITL connected" if backend.connected() else "waiting for SITL"
    return (
        f"t={ph.t:8.1f} s  {peer:16s} {backend.frame_rate:4d} Hz  depth {s.down_m:6.2f} m  "
        f"altitude {ph.altitude_m():6.2f} m  heading {math.degrees(s.yaw_rad) % 360:5.1f} deg  "
        f"packets {backend.counters['packets']}  bad {backend.counters['bad']}"
    )
