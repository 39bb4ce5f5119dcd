"""Launch files (``deploy/*.toml``): what runs, with which config, checked before anything starts.

    [launch]                 vehicle id, simulation on/off, speed
    [zenoh]                  the launcher's own Zenoh session (a router by default)
    [sim]                    plain keys here are defaults for every [sim.<name>] that takes them
    [sim.<name>]             a simulated twin (started only when simulation = true)
    [services.<name>]        a service; ``component = "camera"`` when the section name is an
                             instance name (two cameras), ``module = "pkg.mod"`` for a
                             component outside seapick
    [services.<name>.sim]    keys that replace the service's own when simulation = true (the
                             simulated twin's port, ``source = "sim"``): one launch graph, the
                             hardware or its twins by one setting

Sections start in file order, sim before services; they stop in reverse order. Errors name the
file, the key and the reason.
"""

from __future__ import annotations

import socket
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shared.bus import ZenohSettings
from shared.config import Config, ConfigError, Params, param
from shared.runtime.component import Component, find_component
from shared.runtime.lockstep import phase_of
from shared.runtime.service import Common

LAUNCH_PARAMS = Params(
    (
        param("vehicle", str, "rov1", help="vehicle id: the <vehicle> in seapick/<vehicle>/..."),
        param("simulation", bool, True, help="start the [sim.*] twins and run on the sim clock"),
        param(
            "speed",
            float,
            1.0,
            unit="x",
            min=0.01,
            max=1000.0,
            help="sim clock speed (real-time factor); a ceiling in lockstep",
        ),
        param(
            "duration_s",
            float,
            0.0,
            unit="s",
            min=0.0,
            help="stop after this long (0: until Ctrl-C)",
        ),
        param("restart", bool, True, help="restart a component that exits or crashes"),
        param(
            "history_s",
            float,
            30.0,
            unit="s",
            min=0.0,
            max=600.0,
            help="keep this long of the bus (no video) for a restarted logger to fetch (0: off)",
        ),
        param(
            "history_mib",
            float,
            64.0,
            unit="MiB",
            min=1.0,
            max=4096.0,
            help="at most this much kept for history_s",
        ),
    )
)
ZENOH_PARAMS = Params(
    (
        param(
            "mode",
            str,
            "router",
            choices=("router", "peer", "client"),
            help="the launcher's session",
        ),
        param(
            "listen",
            list,
            ["tcp/127.0.0.1:7447"],
            item_type=str,
            help="endpoints the launcher listens on; port 0 picks a free one",
        ),
        param("connect", list, [], item_type=str, help="endpoints to join (e.g. BlueOS's zenohd)"),
        param("config_file", str, "", help="a Zenoh JSON5 file for security/TLS settings"),
    )
)
COMMON_KEYS = {"component", "module"}


@dataclass(frozen=True)
class Entry:
    instance: str
    module: str
    component: Component
    config: Config
    kind: str  # "sim" or "services"


@dataclass
class LaunchSpec:
    source: str
    launch: Config
    zenoh: Config
    entries: list[Entry] = field(default_factory=list)

    @property
    def lockstep(self) -> bool:
        """A simulation whose clock runs in lockstep (``[sim.clock] lockstep = true``)."""
        return bool(self.launch.simulation) and any(
            e.component.name == "sim.clock" and getattr(e.config, "lockstep", False)
            for e in self.entries
        )

    def lockstep_participants(self) -> list[tuple[str, str]]:
        """(instance, phase) of every component that follows the lockstep clock."""
        if not self.lockstep:
            return []
        return [
            (e.instance, phase_of(e.component.name)) for e in self.entries if e.component.sim_time
        ]

    def common(self) -> Common:
        endpoints = tuple(self.zenoh.listen) + tuple(self.zenoh.connect)
        # lockstep: every component a client of the launcher's router, so that all traffic
        # crosses one router in order (a sample sent before a clock acknowledgement reaches
        # each receiver before the next tick does)
        return Common(
            vehicle=self.launch.vehicle,
            sim_time=self.launch.simulation,
            speed=self.launch.speed,
            launch_file=self.source,
            zenoh=ZenohSettings(
                mode="client" if self.lockstep else "peer",
                connect=endpoints,
                config_file=self.zenoh.config_file or None,
            ),
        )


SPEED_MAX = 1000.0  # `--speed max`: in lockstep, as fast as the slowest participant allows


def parse_speed(text: str) -> float:
    """A ``--speed`` argument: a real-time factor, or ``max`` (a ceiling so high that only the
    lockstep's slowest participant limits the pace)."""
    import argparse

    if text.strip().lower() == "max":
        return SPEED_MAX
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number or 'max'") from None
    if not 0.01 <= value <= SPEED_MAX:  # also refuses nan
        raise argparse.ArgumentTypeError(
            f"must be within 0.01..{SPEED_MAX:g} x or 'max', got {text}"
        )
    return value


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _resolve_listen(endpoints: list[str]) -> list[str]:
    out = []
    for e in endpoints:
        if e.endswith(":0"):
            e = f"{e[:-2]}:{free_port()}"
        out.append(e)
    return out


def load(path: str | Path, overrides: dict[str, Any] | None = None) -> LaunchSpec:
    """Parse and check a launch file; ``overrides`` replace [launch] keys (e.g. speed)."""
    source = str(path)
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(source, "-", "no such launch file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "-", f"not valid TOML: {exc}") from None
    return parse(data, source, overrides)


def parse(data: dict[str, Any], source: str, overrides: dict[str, Any] | None = None) -> LaunchSpec:
    unknown = set(data) - {"launch", "zenoh", "sim", "services"}
    if unknown:
        raise ConfigError(
            source, sorted(unknown)[0], "unknown table (expected launch, zenoh, sim, services)"
        )
    launch_data = dict(data.get("launch", {}))
    launch_data.update({k: v for k, v in (overrides or {}).items() if v is not None})
    spec = LaunchSpec(
        source,
        LAUNCH_PARAMS.load(launch_data, f"{source} [launch]"),
        ZENOH_PARAMS.load(data.get("zenoh", {}), f"{source} [zenoh]"),
    )
    spec.zenoh["listen"] = _resolve_listen(spec.zenoh.listen)
    for kind in ("sim", "services"):
        tables = data.get(kind, {})
        if not isinstance(tables, dict):
            raise ConfigError(source, kind, f"expected tables like [{kind}.<name>]")
        # Plain keys of [sim] / [services] are shared defaults for every section of that kind
        # whose component takes them (e.g. one seabed world for all the simulated parts).
        shared = {k: v for k, v in tables.items() if not isinstance(v, dict)}
        used: set[str] = set()
        for instance, section in tables.items():
            if instance in shared:
                continue
            where = f"{kind}.{instance}"
            section = dict(section)
            name = section.pop("component", instance)
            module = section.pop("module", f"{kind}.{name}")
            if not isinstance(name, str) or not isinstance(module, str):
                raise ConfigError(source, f"{where}.component", "expected a string")
            comp = find_component(module, source, where)
            for key, value in shared.items():
                if key in comp.params.by_name:
                    used.add(key)
                    section.setdefault(key, value)
            twin = section.pop("sim", None) if kind == "services" else None
            if twin is not None and not isinstance(twin, dict):
                raise ConfigError(source, f"{where}.sim", "expected a table of keys for the sim")
            config = comp.params.load(section, f"{source} [{where}]")
            if twin:  # checked either way, used with the simulator
                sim_config = comp.params.load({**section, **twin}, f"{source} [{where}.sim]")
                config = sim_config if spec.launch.simulation else config
            spec.entries.append(
                Entry(
                    instance if kind == "services" else f"sim.{instance}",
                    module,
                    comp,
                    config,
                    kind,
                )
            )
        for key in sorted(set(shared) - used):
            raise ConfigError(source, f"{kind}.{key}", f"no [{kind}.*] component takes this key")
    if not spec.launch.simulation:
        spec.entries = [e for e in spec.entries if e.kind != "sim"]
    names = [e.instance for e in spec.entries]
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise ConfigError(source, sorted(dupes)[0], "two sections with the same instance name")
    return spec
