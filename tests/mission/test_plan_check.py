"""`seapick mission check`: TOML plans and Python scripts, file + line + reason."""

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from services.sequencer.loader import MissionFileError, check_mission, load_mission
from services.sequencer.plan import Limits, parse_plan

REPO = Path(__file__).resolve().parents[2]


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_shipped_missions_check_clean():
    for p in sorted((REPO / "missions").glob("*")):
        if p.suffix in (".py", ".toml") and p.name != "__init__.py":
            assert check_mission(p) == [], p


def test_plan_problems_name_line_and_reason(tmp_path):
    p = write(
        tmp_path,
        "bad.toml",
        """\
        name = "bad"
        colour = "red"

        [[step]]
        do = "dive"
        to_depth = 60

        [[step]]
        do = "fly"

        [[step]]
        do = "arm_goto"
        point_m = [0.3, 0.0, -0.1]

        [[step]]
        do = "collect"
        species = ["lobster"]
        pattern = "zigzag"

        [[step]]
        do = "goto"
        north_m = 1.0
        """,
    )
    issues = check_mission(p)
    got = [(i.line, i.reason) for i in issues]
    assert all(i.file == str(p) for i in issues)
    assert (2, "unknown key 'colour' (expected name, max_depth_m, [[step]])") in got
    assert any(line == 6 and "60 m is beyond the limit 40 m" in r for line, r in got)
    assert any(line == 9 and "unknown step 'fly'" in r for line, r in got)
    assert any(line == 13 and "unreachable" in r and "nearest reachable" in r for line, r in got)
    assert any(line == 17 and "unknown species 'lobster'" in r for line, r in got)
    assert any(line == 18 and "unknown search pattern 'zigzag'" in r for line, r in got)
    assert any(line == 20 and "east_m is required" in r for line, r in got)


def test_plan_limit_and_toml_errors(tmp_path):
    deep = "max_depth_m = 20\n[[step]]\ndo = 'dive'\nto_depth = 25\n"
    issues = parse_plan(deep, "deep.toml", Limits(max_depth_m=40)).issues
    assert [(i.line, "beyond the limit 20 m" in i.reason) for i in issues] == [(4, True)]
    broken = parse_plan("[[step]]\ndo = 'dive\n", "broken.toml").issues
    assert broken[0].line == 2 and "not valid TOML" in broken[0].reason
    assert "no [[step]]" in parse_plan("name = 'x'\n", "empty.toml").issues[0].reason
    both = parse_plan("[[step]]\ndo = 'dive'\nto_depth = 2\nto_altitude = 1\n", "b.toml").issues
    assert "exactly one" in both[0].reason


def test_python_mission_dry_run_finds_the_bad_call(tmp_path):
    p = write(
        tmp_path,
        "reach.py",
        """\
        async def mission(rov):
            await rov.dive(to_altitude=0.6)
            async for target in rov.search(species={"urchin"}):
                if await rov.pick(target):
                    await rov.place("basket")
            await rov.arm.goto((0.0, 0.0, -0.30))
            await rov.arm.goto((0.3, 0.0, -0.1))
        """,
    )
    issues = check_mission(p)
    assert len(issues) == 1 and issues[0].line == 7 and "unreachable" in issues[0].reason


@pytest.mark.parametrize(
    "body,line,reason",
    [
        ("async def mission(rov)\n    pass\n", 1, "syntax error"),
        ("def mission(rov):\n    pass\n", 1, "must be `async def mission(rov)`"),
        ("async def mission():\n    pass\n", 1, "exactly one argument"),
        ("import nonexistent_module_xyz\n", 1, "fails on import: ModuleNotFoundError"),
        ("x = 1\n", 1, "no `async def mission(rov)`"),
        ("async def mission(rov):\n    await rov.dive(to_depth=55)\n", 2, "beyond the limit 40 m"),
        (
            "async def mission(rov):\n    async for t in rov.search(species=set()):\n        pass\n",
            2,
            "species is empty",
        ),
        ("async def mission(rov):\n    await rov.place('bucket')\n", 2, "only 'basket'"),
        ("async def mission(rov):\n    await rov.place('basket')\n", 2, "holds nothing"),
        (
            "async def mission(rov):\n    await rov.vehicle.move(x=3000, duration_s=1)\n",
            2,
            "beyond the limit 1000",
        ),
        ("async def mission(rov):\n    rov.fly()\n", 2, "rov has no step 'fly'"),
        ("async def mission(rov):\n    await rov.pik(1)\n", 2, "did you mean 'pick'?"),
        ("async def mission(rov):\n    await rov.pick\n", 2, "rov.pick is not called"),
        ("async def mission(rov):\n    rov.surface()\n", 2, "rov.surface(...) is not awaited"),
    ],
)
def test_python_mission_problems(tmp_path, body, line, reason):
    issues = check_mission(write(tmp_path, "m.py", body))
    assert len(issues) == 1, issues
    assert issues[0].line == line and reason in issues[0].reason


DATA = Path(__file__).parent / "data"

# tests/mission/data/typos.py: every line with a typo and what the check says about it
TYPOS = [
    (6, "rov.dive() has no argument 'to_dept' (did you mean 'to_depth'?)"),
    (7, "dive depth 55 m is beyond the limit 40 m"),
    (8, "rov.wait(...) is not awaited: write `await rov.wait(...)`"),
    (9, "rov.vehicle has no step 'hold_dept' (did you mean 'hold_depth'?)"),
    (10, "rov.search() has no argument 'patern' (did you mean 'pattern'?)"),
    (13, "rov has no step 'pik' (did you mean 'pick'?)"),
    (15, "rov.pick() has no argument 'retry' (did you mean 'retries'?)"),
    (17, "arm point (0.300, 0.000, -0.100) m is unreachable (bending angle); "
         "nearest reachable (0.185, 0.000, -0.174) m"),
    (18, "grip takes 'open' or 'close', got 'shut'"),
    (19, "rov.basket has no attribute 'ful' (did you mean 'full'?)"),
    (21, "rov.search(...) is an async iterator: write `async for ... in rov.search(...)`"),
    (23, "rov.arm.goto is not called: write `await rov.arm.goto(...)`"),
    (24, "rov.sensors_ok is not called: write `rov.sensors_ok()`"),
    (25, "rov.patch(...) is not a step (nothing to await): drop the `await`"),
    (26, "rov.telemetry has no attribute 'depht_m' (did you mean 'depth_m'?)"),
    (27, "place: the gripper holds nothing"),
    (28, "name 'rvo' is not defined (did you mean 'rov'?)"),
]  # fmt: skip


def test_a_mission_full_of_typos_gets_every_problem_at_its_line():
    issues = check_mission(DATA / "typos.py")
    assert [(i.line, i.reason) for i in issues] == TYPOS
    assert all(i.file == str(DATA / "typos.py") for i in issues)
    text = " ".join(i.reason for i in issues)
    assert "CheckRov" not in text and "object method" not in text  # no internal class


def test_the_typo_check_follows_the_real_api_without_false_alarms():
    # helpers taking rov, lambdas, gather, ensure_future, a step kept to await later,
    # targets, areas, the basket and the telemetry used as the API has them
    assert check_mission(DATA / "clean.py") == []


def test_a_target_from_the_search_is_checked_too(tmp_path):
    p = write(
        tmp_path,
        "t.py",
        """\
        async def mission(rov):
            async for fish in rov.search(species={"urchin"}):
                rov.note(fish.speceis)
                await rov.pick(fish, retries=11)
        """,
    )
    got = [(i.line, i.reason) for i in check_mission(p)]
    assert got == [
        (3, "fish has no attribute 'speceis' (did you mean 'species'?)"),
        (4, "retries 11 is beyond the limit 10"),
    ]


def test_endless_loops_do_not_hang_the_check(tmp_path):
    p = write(
        tmp_path,
        "loop.py",
        """\
        async def mission(rov):
            while True:
                await rov.wait(1.0)
        """,
    )
    assert check_mission(p) == []


def test_missing_file_and_unknown_type(tmp_path):
    assert "no such mission file" in check_mission(tmp_path / "nope.py")[0].reason
    other = write(tmp_path, "m.yaml", "steps: []\n")
    assert "unknown mission file type" in check_mission(other)[0].reason
    with pytest.raises(MissionFileError):
        load_mission(other)


def test_cli_exit_codes(tmp_path):
    bad = write(tmp_path, "bad.toml", "[[step]]\ndo = 'swim'\n")

    def run(f):
        return subprocess.run(
            [sys.executable, "-m", "shared.cli", "mission", "check", str(f)],
            capture_output=True,
            text=True,
            cwd=REPO,
        )

    r = run(bad)
    assert r.returncode == 1 and f"{bad}:2: unknown step 'swim'" in r.stderr
    typos = run(DATA / "typos.py")
    assert typos.returncode == 1 and "Traceback" not in typos.stderr
    lines = typos.stderr.splitlines()
    assert lines[:-1] == [f"{DATA / 'typos.py'}:{line}: {reason}" for line, reason in TYPOS]
    assert lines[-1] == f"seapick mission check: {len(TYPOS)} problem(s) in {DATA / 'typos.py'}"
    ok = run(REPO / "missions" / "collect.py")
    assert ok.returncode == 0 and "ok" in ok.stdout
