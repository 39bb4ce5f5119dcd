"""The ACL is generated from the topic table's access marks (issue 19, item 4): every command
and every stream that moves hardware or decides who drives is marked, the generated rules follow
the marks (a new marked topic is in them with no hand edit), and the router config and
docs/deploy.md in the repository are what the table gives."""

from __future__ import annotations

import pytest

from shared.messages import Accepted, Empty, Health
from shared.messages.vehicle import ManualInput
from shared.security import render
from shared.security.acl import access_control, key_expr
from shared.topics import TOPICS, Topic, topic

COMMANDS = [t for t in TOPICS if t.kind == "command"]
# reviewed by hand: these answer from state and change nothing
READ_ONLY_QUERIES = {"launcher/history", "camera/{camera}/info", "camera/{camera}/snapshot"}
# a process's report about itself: the only keys a reader may put
REPORTS = {"{service}/health", "{service}/log", "sim/clock/ack", "logger/status"}
# streams something acts on by moving, or by deciding who drives or when the tether is lost
ACTUATING = {"vehicle/manual": "pilot", "teleop/lease": "pilot",
             "teleop/{station}/heartbeat": "pilot", "sim/clock": "control"}  # fmt: skip
# the services that move hardware: whatever they subscribe to, a reader must not write
MOVERS = ("vehicle", "manipulator")


def writable_by(acl: dict, identity: str, message: str) -> set[str]:
    """The key expressions the generated ACL lets ``identity`` send ``message`` on (ingress)."""
    (policy,) = [p for p in acl["policies"] if p["subjects"] == [identity]]
    rules = {r["id"]: r for r in acl["rules"]}
    return {k for rid in policy["rules"] for k in rules[rid]["key_exprs"]
            if message in rules[rid]["messages"] and "ingress" in rules[rid]["flows"]}  # fmt: skip


def test_every_command_is_marked():
    assert COMMANDS
    for t in COMMANDS:
        if t.key in READ_ONLY_QUERIES:
            assert t.access == "query", t.key
        else:
            assert t.access in ("control", "pilot"), f"{t.key} changes state: mark it control"
    assert {t.key for t in TOPICS if t.access == "query"} == READ_ONLY_QUERIES
    for key in ("logger/dive", "teleop/{station}/lease", "sim/pneumatic/inject",
                "sim/vehicle/cmd/inject", "sim/world/cmd/inject", "manipulator/cmd/goto",
                "vehicle/cmd/move", "sequencer/cmd/abort"):  # fmt: skip
        assert topic(key).access in ("control", "pilot"), key


def test_every_actuating_stream_is_marked():
    for key, access in ACTUATING.items():
        assert topic(key).access == access, key
    assert topic("vehicle/manual").access == "pilot"  # only the pilot's station drives
    assert {t.key for t in TOPICS if t.access == "report"} == REPORTS
    for t in TOPICS:
        if any(m in t.subscribers for m in MOVERS):
            assert t.access not in ("report", "query"), f"{t.key} moves hardware: not a report"


def test_a_reader_writes_only_reports_and_asks_only_queries():
    acl = access_control()
    reports = {key_expr(topic(k)) for k in REPORTS}
    queries = {key_expr(topic(k)) for k in READ_ONLY_QUERIES}
    assert writable_by(acl, "logger", "put") == reports
    assert writable_by(acl, "logger", "delete") == reports
    latched = {key_expr(t) for t in TOPICS if t.kind == "publish" and t.latched}
    assert latched and key_expr(topic("vehicle/params")) in latched
    # and the latched streams' newest samples (a late joiner's query; shared/bus/join.py)
    assert writable_by(acl, "logger", "query") == queries | latched
    assert writable_by(acl, "logger", "declare_queryable") == set()
    assert writable_by(acl, "logger", "reply") == set()
    manual = key_expr(topic("vehicle/manual"))
    assert manual in writable_by(acl, "surface", "put")
    assert manual not in writable_by(acl, "vehicle", "put")  # the vehicle reads the pilot
    assert latched <= writable_by(acl, "vehicle", "declare_queryable")  # its publisher serves it
    commands = {key_expr(t) for t in COMMANDS if t.access == "control"}
    assert commands <= writable_by(acl, "vehicle", "query") & writable_by(acl, "surface", "query")
    assert acl["default_permission"] == "deny"
    # nothing is written by pattern: every written key expression is one row of the table
    rows = {key_expr(t) for t in TOPICS}
    for identity in ("surface", "vehicle", "logger"):
        for message in ("put", "delete", "query", "declare_queryable", "reply"):
            assert writable_by(acl, identity, message) <= rows


def test_a_new_topic_is_in_the_generated_acl_by_its_mark():
    jog = Topic("manipulator/cmd/jog", Empty, kind="command", reply=Accepted, access="control")
    thrust = Topic("vehicle/thrust", ManualInput, access="pilot")
    plain = Topic("vehicle/new_stream", Empty)  # unmarked: a state stream, commanders only
    acl = access_control([*TOPICS, jog, thrust, plain])
    jk, tk, pk = key_expr(jog), key_expr(thrust), key_expr(plain)
    assert jk in writable_by(acl, "surface", "query") & writable_by(acl, "vehicle", "query")
    assert jk in writable_by(acl, "vehicle", "declare_queryable")
    assert tk in writable_by(acl, "surface", "put") and tk not in writable_by(acl, "vehicle", "put")
    assert pk in writable_by(acl, "vehicle", "put")
    for message in ("put", "query", "declare_queryable", "reply"):
        assert not {jk, tk, pk} & writable_by(acl, "logger", message)
    assert jk not in writable_by(access_control(), "surface", "query")  # it came from the row


def test_an_unmarked_command_is_control():
    assert Topic("x/cmd/y", Empty, kind="command", reply=Accepted).access == "control"
    assert Topic("x/y", Empty).access == "state"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"access": "open"}, "none of"),
        ({"access": "query"}, "a stream cannot be access 'query'"),
        ({"kind": "command", "reply": Accepted, "access": "report"}, "is for streams"),
    ],
)
def test_a_bad_mark_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Topic("x/y", Empty, **kwargs)


def test_overlapping_marks_are_refused():
    """A reader's wildcard put inside its own pattern would reach a key it may not write."""
    overlap = Topic("{service}/manual", Health, access="report")
    with pytest.raises(ValueError, match=r"\{service\}/manual \(report\) and vehicle/manual"):
        access_control([*TOPICS, overlap])


def test_router_config_and_deploy_doc_match_the_table():
    for path, text in render.expected().items():
        assert path.read_text() == text, (
            f"{path.name} is stale: run python -m shared.security.render --write"
        )
    assert "| logger |" in render.doc_table().splitlines()[0] + " |"


def test_a_file_without_its_generated_block_is_named():
    with pytest.raises(ValueError, match=r"router.json5: no generated block \(// BEGIN"):
        render.replace_between("{}\n", render.JSON5_MARKERS, "x", "router.json5")
    text = render.replace_between("a\n" + "".join(render.DOC_MARKERS) + "b\n",
                                  render.DOC_MARKERS, "table\n", "deploy.md")  # fmt: skip
    assert text == "a\n" + render.DOC_MARKERS[0] + "table\n" + render.DOC_MARKERS[1] + "b\n"
