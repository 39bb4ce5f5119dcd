"""The embedded Zenoh configuration.

Default: a peer that listens on loopback only (a free port) with multicast scouting off, so
tests on one machine never leak traffic and suites can run in parallel. Where to connect comes
from the launch file / config, or the environment of a launched service:

- ``SEAPICK_ZENOH_CONNECT``: comma-separated endpoints, e.g. ``tcp/127.0.0.1:7447``
- ``SEAPICK_ZENOH_CONFIG``: a Zenoh JSON5 file applied on top (security, TLS, a router...)
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import zenoh

ENV_CONNECT = "SEAPICK_ZENOH_CONNECT"
ENV_CONFIG = "SEAPICK_ZENOH_CONFIG"
DEFAULT_LISTEN = ("tcp/127.0.0.1:0",)


@dataclass(frozen=True)
class ZenohSettings:
    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = DEFAULT_LISTEN
    config_file: str | None = None
    # Lease: how fast a hung peer's liveliness token goes away (~2.3 s at 3000 ms).
    lease_ms: int = 3000
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_env(cls, **overrides: Any) -> ZenohSettings:
        connect = tuple(e for e in os.environ.get(ENV_CONNECT, "").split(",") if e.strip())
        values: dict[str, Any] = {
            "connect": connect,
            "config_file": os.environ.get(ENV_CONFIG) or None,
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    def env(self) -> dict[str, str]:
        """Environment that makes a child process join the same network."""
        out = {ENV_CONNECT: ",".join(self.connect)}
        if self.config_file:
            out[ENV_CONFIG] = self.config_file
        return out

    def to_config(self) -> zenoh.Config:
        cfg = zenoh.Config.from_file(self.config_file) if self.config_file else zenoh.Config()
        _set(cfg, "mode", self.mode)
        _set(cfg, "scouting/multicast/enabled", False)
        if self.listen:
            _set(cfg, "listen/endpoints", list(self.listen))
        if self.connect:
            _set(cfg, "connect/endpoints", list(self.connect))
            # Keep trying: a service may start before the router it connects to.
            _set(cfg, "connect/timeout_ms", -1 if self.mode != "client" else 10000)
            _set(cfg, "connect/exit_on_failure", False)
        _set(cfg, "transport/link/tx/lease", self.lease_ms)
        for key, value in self.extra.items():
            _set(cfg, key, value)
        return cfg


def _set(cfg: zenoh.Config, key: str, value: Any) -> None:
    cfg.insert_json5(key, json.dumps(value))


def settings(connect: Sequence[str] | None = None, **kw: Any) -> ZenohSettings:
    return ZenohSettings.from_env(connect=tuple(connect) if connect else None, **kw)
