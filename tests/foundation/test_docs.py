"""Docs that name an API stay true: runnable blocks run, named methods exist."""

import re
from pathlib import Path

from shared.bus import Bus
from shared.clock import SimClock, WallClock
from shared.runtime import Health

REPO = Path(__file__).resolve().parents[2]
DOC = (REPO / "docs" / "architecture.md").read_text()


def test_python_blocks_of_the_architecture_guide_run():
    blocks = re.findall(r"```python\n(.*?)```", DOC, re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, "docs/architecture.md", "exec"), {})


def test_methods_named_in_the_guide_exist():
    owners = {"bus": [Bus], "clock": [WallClock, SimClock], "health": [Health]}
    named = re.findall(r"\b(bus|clock|health)\.(\w+)\(", DOC)
    assert len(named) > 10
    for owner, attr in named:
        for cls in owners[owner]:
            assert hasattr(cls, attr), (
                f"docs/architecture.md names {owner}.{attr}, {cls.__name__} has none"
            )


def _resolves(dotted: str) -> bool:
    """``pkg.module.attr...`` names an importable module and attributes under it."""
    import importlib

    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def test_dotted_names_in_the_docs_resolve():
    """`services.x.y`, `shared.x.y` and `sim.x.y` written in a doc are real modules/attributes."""
    named = [
        (doc.name, m.group(1))
        for doc in [*sorted((REPO / "docs").glob("*.md")), REPO / "README.md"]
        for m in re.finditer(r"`((?:services|shared|sim)(?:\.\w+)+)", doc.read_text())
    ]
    assert len(named) > 20
    missing = [f"{doc}: {name}" for doc, name in named if not _resolves(name)]
    assert not missing, f"docs name what does not exist: {missing}"
