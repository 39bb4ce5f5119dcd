"""The static half of ``seapick mission check`` (pure): typos a Python mission makes, found in its
syntax tree before anything runs, each at its line.

Every expression reached from the mission's ``rov`` (and names bound from it:
``async for target in rov.search(...)`` makes ``target`` a ``Target``) is followed through the
API's real surface (surface.py). Reported:

- a name the API does not have: ``rov has no step 'pik' (did you mean 'pick'?)``,
  ``rov.telemetry has no attribute 'depht_m' (did you mean 'depth_m'?)``;
- a step not awaited (``rov.dive(...)`` alone), a step not called (``await rov.pick``), an
  async iterator awaited or iterated without ``async for``, ``await`` on what is not a step,
  a method used as a value (``if rov.sensors_ok:``), a value called (``rov.basket.full()``);
- arguments the step does not take: ``rov.dive() has no argument 'to_dept' (did you mean
  'to_depth'?)``, too many positional ones, missing required ones;
- a name defined nowhere: ``name 'rvo' is not defined (did you mean 'rov'?)``.
"""

from __future__ import annotations

import ast
import builtins
import difflib
from dataclasses import dataclass
from typing import Any

from services.sequencer.plan import Issue
from services.sequencer.surface import (
    FUNCTION,
    ITERATOR,
    STEP,
    Member,
    argument_problem,
    element,
    followed,
    rov_surface,
    surface,
)

NOT_CALLABLE = (bool, int, float, str, list, tuple, dict, set, frozenset)


@dataclass(frozen=True)
class Method:
    """A member of a followed object, not yet called (``rov.pick``)."""

    member: Member
    label: str  # rov.pick

    @property
    def kind(self) -> str:
        return self.member.kind


@dataclass(frozen=True)
class Pending:
    """What calling a step (a coroutine to await) or an iterator (to ``async for``) gave."""

    kind: str  # STEP or ITERATOR
    gives: Any
    label: str  # rov.dive


# how a parent uses an expression; a Method or a Pending in these is a mistake
BAD_FOR_METHOD = {"await", "aiter", "iter", "test", "stmt"}
BAD_FOR_STEP = {"stmt", "test", "unused"}


def _mission_param(tree: ast.Module) -> str | None:
    for node in tree.body:
        if isinstance(node, ast.AsyncFunctionDef | ast.FunctionDef) and node.name == "mission":
            args = node.args.posonlyargs + node.args.args
            return args[0].arg if args else None
    return None


def _defined(node: ast.AST) -> set[str]:
    """Every name bound anywhere under ``node`` (generous: any scope)."""
    out: set[str] = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store | ast.Del):
            out.add(n.id)
        elif isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            out.add(n.name)
        elif isinstance(n, ast.arg):
            out.add(n.arg)
        elif isinstance(n, ast.alias):
            out.add((n.asname or n.name).split(".")[0])
        elif isinstance(n, ast.ExceptHandler) and n.name:
            out.add(n.name)
        elif isinstance(n, ast.Global | ast.Nonlocal):
            out.update(n.names)
        elif isinstance(n, ast.MatchAs | ast.MatchStar) and n.name:
            out.add(n.name)
        elif isinstance(n, ast.MatchMapping) and n.rest:
            out.add(n.rest)
    return out


class Linter:
    def __init__(self, file: str, tree: ast.Module, root: str) -> None:
        self.file, self.tree, self.root = file, tree, root
        self.rov = rov_surface()
        self.issues: list[Issue] = []
        self.report = False
        self.bound: dict[str, set[Any]] = {}  # name -> every type it was bound to (pass 1)
        star = any(isinstance(n, ast.ImportFrom) and any(a.name == "*" for a in n.names)
                   for n in ast.walk(tree))  # fmt: skip
        self.known = None if star else _defined(tree) | set(dir(builtins)) | {"__file__"}

    def run(self) -> list[Issue]:
        for self.report in (False, True):  # pass 1 learns what each name is bound to
            self.issues = []
            self.block(self.tree.body, {})
        seen, out = set(), []
        for issue in sorted(self.issues, key=lambda i: i.line):
            if (issue.line, issue.reason) not in seen:
                seen.add((issue.line, issue.reason))
                out.append(issue)
        return out

    def add(self, node: ast.AST, reason: str) -> None:
        if self.report:
            self.issues.append(Issue(self.file, getattr(node, "lineno", 0), reason))

    # -- names -------------------------------------------------------------------------------
    def bind(self, target: ast.expr, tp: Any, env: dict[str, Any]) -> None:
        if isinstance(target, ast.Name):
            if not self.report:
                self.bound.setdefault(target.id, set()).add(tp)
            kinds = self.bound.get(target.id, set())
            env[target.id] = tp if len(kinds) == 1 else None
        else:
            for n in ast.walk(target):
                if isinstance(n, ast.Name):
                    self.bind(n, None, env)
                elif isinstance(n, ast.Attribute | ast.Subscript) and n is target:
                    self.expr(n.value, env, "value")

    def function(self, node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda,
                 env: dict[str, Any]) -> None:  # fmt: skip
        inner = dict(env)
        a = node.args
        for arg in (*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg):
            if arg is not None:
                inner[arg.arg] = self.rov.cls if arg.arg == self.root else None
        for d in (*a.defaults, *[d for d in a.kw_defaults if d is not None]):
            self.expr(d, env, "value")
        for n in ast.walk(node):  # names it binds are its own (pass 1 settles their types)
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store) and n.id not in inner:
                inner[n.id] = None
        if isinstance(node, ast.Lambda):
            self.expr(node.body, inner, "value")
        else:
            for dec in node.decorator_list:
                self.expr(dec, env, "value")
            self.block(node.body, inner)

    # -- statements --------------------------------------------------------------------------
    def block(self, body: list[ast.stmt], env: dict[str, Any]) -> None:
        for stmt in body:
            self.stmt(stmt, env)

    def stmt(self, s: ast.stmt, env: dict[str, Any]) -> None:
        if isinstance(s, ast.FunctionDef | ast.AsyncFunctionDef):
            self.function(s, env)
        elif isinstance(s, ast.Expr):
            self.expr(s.value, env, "stmt")
        elif isinstance(s, ast.Assign | ast.AnnAssign):
            if s.value is not None:
                awaited = self._awaited_later(s)
                tp = self.expr(s.value, env, "value" if awaited else "unused")
                for target in s.targets if isinstance(s, ast.Assign) else [s.target]:
                    self.bind(target, tp, env)
        elif isinstance(s, ast.AugAssign):
            self.expr(s.value, env, "value")
            self.bind(s.target, None, env)
        elif isinstance(s, ast.For | ast.AsyncFor):
            is_async = isinstance(s, ast.AsyncFor)
            tp = self.expr(s.iter, env, "aiter" if is_async else "iter")
            if isinstance(tp, Pending):
                tp = element(tp.gives) if tp.kind == ITERATOR else None
            else:
                tp = element(tp)
            self.bind(s.target, tp, env)
            self.block(s.body, env)
            self.block(s.orelse, env)
        elif isinstance(s, ast.While | ast.If):
            self.expr(s.test, env, "test")
            self.block(s.body, env)
            self.block(s.orelse, env)
        elif isinstance(s, ast.With | ast.AsyncWith):
            for item in s.items:
                self.expr(item.context_expr, env, "value")
                if item.optional_vars is not None:
                    self.bind(item.optional_vars, None, env)
            self.block(s.body, env)
        elif isinstance(s, ast.Try | ast.TryStar):
            self.block(s.body, env)
            for h in s.handlers:
                if h.type is not None:
                    self.expr(h.type, env, "value")
                if h.name:
                    env[h.name] = None
                self.block(h.body, env)
            self.block(s.orelse, env)
            self.block(s.finalbody, env)
        elif isinstance(s, ast.Assert):
            self.expr(s.test, env, "test")
        elif isinstance(s, ast.ClassDef):
            self.block(s.body, dict(env))
        else:  # return, raise, delete, match, import, ...: their expressions, no binding types
            for child in ast.iter_child_nodes(s):
                if isinstance(child, ast.expr):
                    self.expr(child, env, "value")
                elif isinstance(child, ast.stmt):
                    self.stmt(child, env)
            for n in ast.walk(s):
                if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                    env[n.id] = None
                elif isinstance(n, ast.match_case):
                    self.block(n.body, env)

    def _awaited_later(self, s: ast.Assign | ast.AnnAssign) -> bool:
        """``task = rov.dive(...)`` then ``await task`` (or passing it on) is fine."""
        targets = s.targets if isinstance(s, ast.Assign) else [s.target]
        names = {t.id for t in targets if isinstance(t, ast.Name)}
        if len(names) != len(targets):
            return True  # not a plain name: do not judge
        for n in ast.walk(self.tree):
            if isinstance(n, ast.Await) and isinstance(n.value, ast.Name) and n.value.id in names:
                return True
            if isinstance(n, ast.Call) and any(
                isinstance(a, ast.Name) and a.id in names
                for a in (*n.args, *[k.value for k in n.keywords])
            ):
                return True
        return False

    # -- expressions -------------------------------------------------------------------------
    def expr(self, e: ast.expr, env: dict[str, Any], use: str) -> Any:
        tp = self._type(e, env, use)
        self.check_use(e, tp, use)
        return tp

    def check_use(self, e: ast.expr, tp: Any, use: str) -> None:
        if isinstance(tp, Method) and use in BAD_FOR_METHOD:
            m = tp.member
            if use == "aiter" or (use == "iter" and m.kind == ITERATOR):
                self.add(e, f"{tp.label} is not called: write `async for ... in {tp.label}(...)`")
            elif m.kind == STEP:
                self.add(e, f"{tp.label} is not called: write `await {tp.label}(...)`")
            elif use == "await":
                self.add(e, f"{tp.label} is not a step (nothing to await): write `{tp.label}(...)`")
            else:
                args = "()" if m.signature is not None and not m.signature.parameters else "(...)"
                self.add(e, f"{tp.label} is not called: write `{tp.label}{args}`")
        elif isinstance(tp, Pending):
            call = f"{tp.label}(...)"
            if tp.kind == STEP and use in BAD_FOR_STEP:
                self.add(e, f"{call} is not awaited: write `await {call}`")
            elif tp.kind == STEP and use in ("aiter", "iter"):
                self.add(e, f"{call} is a step, not an async iterator: write `await {call}`")
            elif tp.kind == ITERATOR and use == "await":
                self.add(e, f"{call} is not awaited but iterated: write "
                            f"`async for ... in {call}`")  # fmt: skip
            elif tp.kind == ITERATOR and use == "iter":
                self.add(e, f"{call} is an async iterator: write `async for ... in {call}`")

    def _type(self, e: ast.expr, env: dict[str, Any], use: str) -> Any:
        if isinstance(e, ast.Name):
            if isinstance(e.ctx, ast.Load) and self.known is not None and e.id not in self.known:
                close = difflib.get_close_matches(e.id, sorted(self.known), n=1, cutoff=0.6)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                self.add(e, f"name '{e.id}' is not defined{hint}")
            return env.get(e.id)
        if isinstance(e, ast.Attribute):
            return self.attribute(e, env, use)
        if isinstance(e, ast.Call):
            return self.call(e, env)
        if isinstance(e, ast.Await):
            tp = self.expr(e.value, env, "await")
            if isinstance(tp, Pending) and tp.kind == STEP:
                return tp.gives
            if not isinstance(tp, Method | Pending) and isinstance(e.value, ast.Call):
                f = self._type(e.value.func, env, "probe")
                if isinstance(f, Method) and f.kind == FUNCTION:
                    self.add(e, f"{f.label}(...) is not a step (nothing to await): "
                                f"drop the `await`")  # fmt: skip
            return None
        if isinstance(e, ast.Lambda):
            self.function(e, env)
            return None
        if isinstance(e, ast.BoolOp):
            for v in e.values:
                self.expr(v, env, "test" if use == "test" else "value")
            return None
        if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.Not):
            self.expr(e.operand, env, "test")
            return None
        if isinstance(e, ast.IfExp):
            self.expr(e.test, env, "test")
            self.expr(e.body, env, "value")
            self.expr(e.orelse, env, "value")
            return None
        if isinstance(e, ast.Compare):
            for v in (e.left, *e.comparators):
                self.expr(v, env, "test")
            return None
        if isinstance(e, ast.ListComp | ast.SetComp | ast.GeneratorExp | ast.DictComp):
            inner = dict(env)
            for gen in e.generators:
                tp = self.expr(gen.iter, inner, "aiter" if gen.is_async else "iter")
                tp = element(tp.gives) if isinstance(tp, Pending) else element(tp)
                for n in ast.walk(gen.target):
                    if isinstance(n, ast.Name):
                        inner[n.id] = tp if isinstance(gen.target, ast.Name) else None
                for cond in gen.ifs:
                    self.expr(cond, inner, "test")
            for part in (e.key, e.value) if isinstance(e, ast.DictComp) else (e.elt,):
                self.expr(part, inner, "value")
            return None
        if isinstance(e, ast.NamedExpr):
            self.expr(e.value, env, "value")
            env[e.target.id] = None
            return None
        for child in ast.iter_child_nodes(e):
            if isinstance(child, ast.expr):
                self.expr(child, env, "value")
        return None

    def attribute(self, e: ast.Attribute, env: dict[str, Any], use: str) -> Any:
        base = self.expr(e.value, env, "value")
        cls = followed(base)
        if cls is None or e.attr.startswith("_") or hasattr(cls, "__getattr__"):
            return None
        s = surface(cls)
        label = ast.unparse(e.value)
        member = s.members.get(e.attr)
        if member is None:
            if use == "call":
                self.add(e, f"{label} has no {s.noun} '{e.attr}'{s.suggest(e.attr, True)}")
            elif use != "probe":
                self.add(e, f"{label} has no attribute '{e.attr}'{s.suggest(e.attr, False)}")
            return None
        if member.callable:
            return Method(member, f"{label}.{e.attr}")
        if use == "call" and (member.gives in NOT_CALLABLE or followed(member.gives)):
            self.add(e, f"{label}.{e.attr} is a value, not a {s.noun}: drop the `()`")
        return member.gives

    def call(self, e: ast.Call, env: dict[str, Any]) -> Any:
        f = self.expr(e.func, env, "call")
        for a in e.args:
            self.expr(a.value if isinstance(a, ast.Starred) else a, env, "arg")
        for k in e.keywords:
            self.expr(k.value, env, "arg")
        if not isinstance(f, Method):
            return None
        m = f.member
        if m.signature is not None:
            open_ended = any(isinstance(a, ast.Starred) for a in e.args) or any(
                k.arg is None for k in e.keywords
            )
            problem = argument_problem(
                f.label,
                m.signature,
                sum(not isinstance(a, ast.Starred) for a in e.args),
                [k.arg for k in e.keywords if k.arg is not None],
                open_ended,
            )
            if problem:
                self.add(e, problem)
        if m.kind in (STEP, ITERATOR):
            return Pending(m.kind, m.gives, f.label)
        return m.gives


def lint(file: str, text: str) -> list[Issue]:
    """The typos of a mission script (its syntax must be valid; loader.py says so first)."""
    try:
        tree = ast.parse(text, file)
    except SyntaxError:
        return []
    root = _mission_param(tree)
    if root is None:
        return []
    return Linter(file, tree, root).run()
