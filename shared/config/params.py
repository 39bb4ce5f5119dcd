"""Parameters declared once, with unit, default and bounds (after DUNE's ``param(...)``).

A component declares its ``Params``; a launch file's section is checked against it before
anything starts. Errors name the file, the key and the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any


class ConfigError(ValueError):
    """A config value that is unknown, of the wrong type or out of bounds."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source, self.key, self.reason = source, key, reason
        super().__init__(f"{source}: {key}: {reason}")


_TYPE_NAMES = {
    bool: "a boolean",
    int: "an integer",
    float: "a number",
    str: "a string",
    list: "a list",
    dict: "a table",
}


@dataclass(frozen=True)
class Param:
    name: str
    type: type
    default: Any
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[Any, ...] = ()
    help: str = ""
    item_type: type | None = None  # for lists
    # A further check: returns the reason a value is wrong, or None (e.g. names in a table).
    validate: Callable[[Any], str | None] | None = None

    def check(self, value: Any, source: str, key: str) -> Any:
        want = self.type
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        ok = isinstance(value, want) and not (want is not bool and isinstance(value, bool))
        if not ok:
            got = type(value).__name__
            raise ConfigError(
                source, key, f"expected {_TYPE_NAMES.get(want, want.__name__)}, got {got} {value!r}"
            )
        if want is float and not math.isfinite(value):
            raise ConfigError(source, key, f"must be finite, got {value!r}")
        if want in (int, float):
            if self.minimum is not None and value < self.minimum:
                raise ConfigError(
                    source, key, f"{value} is below the minimum {self.minimum}{self._unit()}"
                )
            if self.maximum is not None and value > self.maximum:
                raise ConfigError(
                    source, key, f"{value} is above the maximum {self.maximum}{self._unit()}"
                )
        if self.choices and value not in self.choices:
            raise ConfigError(
                source, key, f"{value!r} is not one of {', '.join(map(repr, self.choices))}"
            )
        if want is list and self.item_type is not None:
            for i, item in enumerate(value):
                if not isinstance(item, self.item_type):
                    raise ConfigError(
                        source,
                        f"{key}[{i}]",
                        f"expected {_TYPE_NAMES.get(self.item_type, self.item_type.__name__)}, got {item!r}",
                    )
        if self.validate is not None:
            reason = self.validate(value)
            if reason:
                raise ConfigError(source, key, reason)
        return value

    def _unit(self) -> str:
        return f" {self.unit}" if self.unit else ""

    def describe(self) -> str:
        bounds = ""
        if self.minimum is not None or self.maximum is not None:
            bounds = f" [{'' if self.minimum is None else self.minimum}..{'' if self.maximum is None else self.maximum}]"
        return f"{self.name} = {self.default!r}{self._unit()}{bounds}  {self.help}".rstrip()


def param(
    name: str,
    type: type,
    default: Any,
    *,
    unit: str = "",
    min: float | None = None,
    max: float | None = None,
    choices: Iterable[Any] = (),
    help: str = "",
    item_type: type | None = None,
    validate: Callable[[Any], str | None] | None = None,
) -> Param:
    """Declare one parameter: ``param("depth_m", float, 5.0, unit="m", min=0, max=50)``."""
    p = Param(name, type, default, unit, min, max, tuple(choices), help, item_type, validate)
    if default is not None:
        p.check(default, "<default>", name)
    return p


class Config(dict):
    """A checked config section: a dict whose keys also read as attributes."""

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


@dataclass(frozen=True)
class Params:
    """A component's parameters; ``open=True`` also allows keys it does not declare."""

    items: tuple[Param, ...] = ()
    open: bool = False
    by_name: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "by_name", {p.name: p for p in self.items})

    def load(self, section: Mapping[str, Any] | None, source: str) -> Config:
        section = dict(section or {})
        out = Config()
        for key, value in section.items():
            p = self.by_name.get(key)
            if p is None:
                if self.open:
                    out[key] = value
                    continue
                known = ", ".join(sorted(self.by_name)) or "none"
                raise ConfigError(source, key, f"unknown key (known keys: {known})")
            out[key] = p.check(value, source, key)
        for p in self.items:
            if p.name not in out:
                if p.default is None:
                    raise ConfigError(source, p.name, "required, has no default")
                out[p.name] = p.default
        return out

    def defaults(self) -> Config:
        return self.load({}, "<defaults>")
