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
