"""docs/mission.md's examples run: the missions check as the text says, the plan parses, the
state-machine snippet runs, the connect example compiles."""

import re
import textwrap
from pathlib import Path

from services.sequencer.loader import check_mission

DOC = Path(__file__).resolve().parents[2] / "docs" / "mission.md"


def blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", DOC.read_text(), re.S)


def test_python_missions_in_the_doc_check_as_described(tmp_path):
    missions = [b for b in blocks("python") if "async def mission(rov)" in b]
    assert len(missions) == 2
    shipped = DOC.parent.parent / "missions" / "collect.py"
    assert missions[0] in shipped.read_text()  # the doc shows the default mission as it is
    assert check_mission(shipped) == []
    bad = tmp_path / "m.py"
    bad.write_text(missions[1])
    (issue,) = check_mission(bad)
    text = DOC.read_text().replace("\n", " ")
    assert f"m.py:{issue.line}: {issue.reason}" in text


def test_the_plan_in_the_doc_checks(tmp_path):
    (plan,) = blocks("toml")
    p = tmp_path / "plan.toml"
    p.write_text(plan)
    assert check_mission(p) == []


def test_the_state_machine_snippet_runs(capsys):
    (snippet,) = [b for b in blocks("python") if "transition(" in b]
    exec(compile(snippet, "docs/mission.md", "exec"), {})
    assert "not allowed from search" in capsys.readouterr().out


def test_the_connect_example_compiles():
    (snippet,) = [b for b in blocks("python") if "connect(" in b]
    body = "async def example():\n" + textwrap.indent(snippet, "    ")
    compile(body, "docs/mission.md", "exec")


def test_every_summary_key_is_documented():
    import json

    from services.sequencer.watch import DiveWatch

    text = DOC.read_text()
    watch = DiveWatch.__new__(DiveWatch)  # the result's keys without a bus
    watch.summary, watch.world, watch.frames, watch.health = None, None, {}, {}
    watch._start = watch._end = None
    watch.log_path = None
    keys = json.loads(json.dumps(watch.result(0.0, 10.0, "", {}, "x"))).keys()
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, missing
