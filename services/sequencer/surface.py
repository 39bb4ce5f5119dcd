"""What a mission script may touch, read from the mission API's own classes (pure, no I/O).

``rov`` is services.sequencer.api's ``Rov``; from it, its methods, properties, the attributes
its ``__init__`` sets (``rov.vehicle`` is a ``VehicleLink``, ``rov.arm`` an ``ArmLink``,
``rov.basket`` a ``Basket``) and their return annotations (``rov.search(...)`` yields
``Target`` s, ``rov.patch(...)`` is an ``Area``, ``rov.telemetry`` a ``VehicleTelemetry``), a
:class:`Surface` per class lists each public name with its kind and signature. The mission
check (lint.py, dryrun.py) finds unknown names, missing awaits and wrong arguments with it and
suggests the nearest real name (difflib) — so the check follows the API as it changes.
"""

from __future__ import annotations

import ast
import collections.abc
import dataclasses
import difflib
import functools
import inspect
import sys
import textwrap
import types
import typing
from dataclasses import dataclass, field
from typing import Any

# What a public name is: a step to await, an async iterator to ``async for``, a plain function,
# or a value (property, attribute, field).
STEP, ITERATOR, FUNCTION, VALUE = "step", "iterator", "function", "value"
OURS = ("services.", "shared.")  # classes whose surface is followed (not int, str, numpy, ...)


@dataclass(frozen=True)
class Member:
    name: str
    kind: str
    signature: inspect.Signature | None = None
    gives: Any = None  # a value's type; what a function returns or a step's await gives

    @property
    def callable(self) -> bool:
        return self.kind != VALUE


@dataclass
class Surface:
    cls: type
    members: dict[str, Member] = field(default_factory=dict)

    @property
    def noun(self) -> str:
        """What a called member is called in messages: a step of rov and its links."""
        return "step" if self.cls.__name__ in ("Rov", "VehicleLink", "ArmLink") else "method"

    def suggest(self, name: str, callable_only: bool | None = None) -> str:
        """`` (did you mean 'pick'?)`` for the nearest public name, or ""."""
        names = [m.name for m in self.members.values()
                 if callable_only is None or m.callable == callable_only]  # fmt: skip
        close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
        if not close and callable_only is not None:
            close = difflib.get_close_matches(name, list(self.members), n=1, cutoff=0.6)
        return f" (did you mean '{close[0]}'?)" if close else ""


def _unwrap(tp: Any) -> Any:
    """``X | None`` -> ``X``; anything else as it is."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0] if len(args) == 1 else None
    return tp


def element(tp: Any) -> Any:
    """What iterating over ``tp`` gives (``list[Target]``, ``AsyncIterator[Target]``)."""
    tp = _unwrap(tp)
    origin = typing.get_origin(tp)
    iterables = (list, tuple, set, frozenset, collections.abc.Iterable, collections.abc.Iterator,
                 collections.abc.AsyncIterator, collections.abc.AsyncIterable,
                 collections.abc.AsyncGenerator, collections.abc.Sequence)  # fmt: skip
    if origin in iterables and typing.get_args(tp):
        return typing.get_args(tp)[0]
    return None


def followed(tp: Any) -> type | None:
    """The class whose surface is checked, or None (a builtin, numpy, unknown)."""
    tp = _unwrap(tp)
    if isinstance(tp, type) and tp.__module__.startswith(OURS):
        return tp
    return None


def _hints(obj: Any) -> dict[str, Any]:
    try:
        return typing.get_type_hints(obj)
    except Exception:  # an annotation that does not resolve: the member is still known
        return {}


def _is_async_iterator(fn: Any, returns: Any) -> bool:
    origin = typing.get_origin(_unwrap(returns))
    async_iters = (collections.abc.AsyncIterator, collections.abc.AsyncIterable,
                   collections.abc.AsyncGenerator)  # fmt: skip
    return inspect.isasyncgenfunction(fn) or origin in async_iters


def _function(name: str, fn: Any, bound: bool) -> Member:
    returns = _hints(fn).get("return")
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        sig = None
    if sig is not None and bound:
        sig = sig.replace(parameters=list(sig.parameters.values())[1:])
    if inspect.iscoroutinefunction(fn):
        return Member(name, STEP, sig, returns)
    if _is_async_iterator(fn, returns):
        return Member(name, ITERATOR, sig, returns)
    return Member(name, FUNCTION, sig, returns)


def _init_attributes(cls: type) -> dict[str, Any]:
    """``self.x = ...`` in the ``__init__`` s of ``cls`` and its bases: name -> type (or None),
    the type when it is a constructor call (``VehicleLink(...)``) or a typed argument."""
    out: dict[str, Any] = {}
    for klass in reversed(cls.__mro__):
        init = klass.__dict__.get("__init__")
        if not inspect.isfunction(init):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(init)))
        except (OSError, TypeError, SyntaxError):
            continue
        module = sys.modules.get(klass.__module__)
        names = vars(module) if module else {}
        params = _hints(init)
        for node in ast.walk(tree):
            targets: list[ast.expr] = []
            value: ast.expr | None = None
            if isinstance(node, ast.Assign):
                targets, value = node.targets, node.value
            elif isinstance(node, ast.AnnAssign):
                targets, value = [node.target], node.value
                if value is None or _static_type(value, names, params) is None:
                    value = node.annotation  # self.holding: Target | None = None
            for target in targets:
                pairs = [(target, value)]
                if isinstance(target, ast.Tuple):
                    values = (
                        value.elts if isinstance(value, ast.Tuple) else [None] * len(target.elts)
                    )
                    pairs = list(zip(target.elts, values, strict=False))
                for t, v in pairs:
                    value_of = getattr(t, "value", None)
                    if isinstance(t, ast.Attribute) and getattr(value_of, "id", "") == "self":
                        out[t.attr] = _static_type(v, names, params)
    return out


def _static_type(value: ast.expr | None, names: dict[str, Any], params: dict[str, Any]) -> Any:
    """The type of an ``__init__`` assignment's value, where it is plain to see."""
    if isinstance(value, ast.Call):
        func = value.func
        if isinstance(func, ast.Attribute):  # Settings.defaults()
            func = func.value
        if isinstance(func, ast.Name) and isinstance(names.get(func.id), type):
            return names[func.id]
    if isinstance(value, ast.BoolOp):  # settings or Settings.defaults()
        for v in value.values:
            tp = _static_type(v, names, params)
            if tp is not None:
                return tp
    if isinstance(value, ast.Name) and value.id in params:
        return _unwrap(params[value.id])
    if isinstance(value, ast.BinOp | ast.Name | ast.Subscript):  # an annotation
        try:
            tp = eval(compile(ast.Expression(value), "<annotation>", "eval"), dict(names))
        except Exception:
            return None
        return _unwrap(tp) if isinstance(tp, type) or typing.get_origin(tp) else None
    return None


@functools.cache
def surface(cls: type) -> Surface:
    """Every public name of ``cls`` (see the module doc)."""
    s = Surface(cls)
    hints = _hints(cls)
    for name, tp in _init_attributes(cls).items():
        s.members[name] = Member(name, VALUE, None, tp if tp is not None else hints.get(name))
    for name in getattr(cls, "__struct_fields__", ()):  # msgspec messages
        s.members[name] = Member(name, VALUE, None, hints.get(name))
    if dataclasses.is_dataclass(cls):
        for f in dataclasses.fields(cls):
            s.members[f.name] = Member(f.name, VALUE, None, hints.get(f.name))
    for name in dir(cls):
        if name.startswith("_"):
            continue
        attr = inspect.getattr_static(cls, name)
        if isinstance(attr, property):
            gives = _hints(attr.fget).get("return") if attr.fget else None
            s.members[name] = Member(name, VALUE, None, gives)
        elif isinstance(attr, staticmethod | classmethod):
            s.members[name] = _function(name, attr.__func__, isinstance(attr, classmethod))
        elif inspect.isfunction(attr):
            s.members[name] = _function(name, attr, True)
        elif name not in s.members:
            s.members[name] = Member(name, VALUE, None, hints.get(name))
    for name in [n for n in s.members if n.startswith("_")]:
        del s.members[name]
    return s


def rov_surface() -> Surface:
    """The surface of the mission API's ``rov``."""
    from services.sequencer.api import Rov

    return surface(Rov)


def argument_problem(label: str, sig: inspect.Signature, positional: int, keywords: list[str],
                     open_ended: bool) -> str:  # fmt: skip
    """Why a call with ``positional`` arguments and these keyword names does not fit ``sig``
    ("" if it does). ``open_ended``: the call passes ``*args`` or ``**kwargs`` (counts unknown)."""
    params = list(sig.parameters.values())
    var_kw = any(p.kind is p.VAR_KEYWORD for p in params)
    var_pos = any(p.kind is p.VAR_POSITIONAL for p in params)
    by_name = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    if not var_kw:
        for kw in keywords:
            if kw not in by_name:
                close = difflib.get_close_matches(kw, by_name, n=1, cutoff=0.6)
                hint = f" (did you mean '{close[0]}'?)" if close else (
                    f" (it takes {', '.join(by_name)})" if by_name else " (it takes none)")  # fmt: skip
                return f"{label}() has no argument '{kw}'{hint}"
    in_order = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if not var_pos and positional > len(in_order):
        return (f"{label}() takes {_count(len(in_order))} positional, "
                f"got {positional}")  # fmt: skip
    if open_ended:
        return ""
    given = {p.name for p in in_order[:positional]}
    for kw in keywords:
        if kw in given:
            return f"{label}() got '{kw}' twice (by position and by name)"
    required = [p.name for p in params if p.default is p.empty
                and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]  # fmt: skip
    missing = [n for n in required if n not in given and n not in keywords]
    if missing:
        return f"{label}() needs {', '.join(map(repr, missing))}"
    return ""


def _count(n: int) -> str:
    return "no argument" if n == 0 else f"{n} argument{'s' if n > 1 else ''}"
