"""What a service or sim component declares, and how the launcher finds it.

A component is one package (``services/<name>`` or ``sim/<name>``) whose ``__init__`` sets
``COMPONENT = Component(name, params, entry)``: the parameters it takes (checked before
anything starts) and the module:function of its entry, ``async def run(config, bus, clock,
health)``. ``__init__`` stays light (no heavy imports) so a launch file is checked fast.
"""

from __future__ import annotations

import importlib
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

from shared.config import ConfigError, Params

Entry = Callable[..., Awaitable[None]]


@dataclass(frozen=True)
class Component:
    name: str
    params: Params
    entry: str  # "package.module:function"
    description: str = ""
    sim_time: bool = True  # follows the sim clock when the launch is a simulation
    # A recorder (the logger): the launcher keeps a short history of the bus for it to fetch
    # after a restart, leaving out the key expressions its config parameter of this name lists.
    # No recorder in a launch: no history kept.
    history_exclude_param: str = ""

    def load_entry(self) -> Entry:
        module, _, func = self.entry.partition(":")
        return getattr(importlib.import_module(module), func)


def find_component(module: str, source: str, key: str) -> Component:
    """Import ``module`` and return its COMPONENT, or raise ConfigError naming the section."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and module.startswith(exc.name):
            raise ConfigError(source, key, f"unknown component (no module {module})") from None
        raise
    comp: Any = getattr(mod, "COMPONENT", None)
    if not isinstance(comp, Component):
        raise ConfigError(source, key, f"{module} is not a seapick component (no COMPONENT)")
    return comp
