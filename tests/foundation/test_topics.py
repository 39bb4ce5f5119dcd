from pathlib import Path

from shared.topics import TOPICS
from shared.topics.render import render
from shared.topics.table import Topic

REPO = Path(__file__).resolve().parents[2]


def test_docs_topics_md_matches_the_table():
    doc = (REPO / "docs" / "topics.md").read_text()
    assert doc == render(), (
        "docs/topics.md is stale: run python -m shared.topics.render > docs/topics.md"
    )


def test_every_row_is_well_formed():
    keys = set()
    for t in TOPICS:
        assert isinstance(t, Topic)
        assert t.key not in keys, t.key
        keys.add(t.key)
        assert t.type.__schema__, t.key
        assert t.qos in ("command", "telemetry", "video", "log")
        if t.kind == "command":
            assert t.reply is not None and t.qos == "command", t.key
        assert t.publisher, f"{t.key} has no publisher"
        assert not t.key.startswith("/") and "//" not in t.key


def test_keys_build_from_vehicle_and_params():
    t = next(t for t in TOPICS if t.key == "{service}/health")
    assert t.relative(service="vehicle") == "vehicle/health"
    assert t.pattern() == "*/health"
