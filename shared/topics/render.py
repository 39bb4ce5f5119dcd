"""Render the topic table as docs/topics.md: ``python -m shared.topics.render > docs/topics.md``."""

from __future__ import annotations

import sys

from shared.topics import TOPICS


def render() -> str:
    lines = [
        "# Topics",
        "",
        "Generated from the topic table (`shared/topics/`) by `python -m shared.topics.render`;",
        "`tests/foundation/test_topics.py` fails when this file and the table drift apart.",
        "Every key is under `seapick/<vehicle>/`; `{name}` parts are filled in at run time.",
        "Liveliness tokens: `seapick/<vehicle>/@alive/<service>`. `access`: who may write the key",
        '(docs/deploy.md, "Who may do what"; the router\'s ACL is generated from it).',
        "A latched stream's newest sample is kept by its publisher and handed once to a",
        "subscriber that joins later (shared/bus/join.py).",
        "",
        "| key | kind | access | type | reply | QoS | rate (Hz) | publisher / server | subscribers "
        "| description |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in TOPICS:
        reply = t.reply.__schema__ if t.reply is not None else ""
        rate = "" if t.rate_hz is None else f"{t.rate_hz:g}"
        lines.append(
            f"| `{t.key}` | {t.kind}{' (latched)' if t.latched else ''} | {t.access} | `{t.type.__schema__}` | {f'`{reply}`' if reply else ''} | {t.qos} "
            f"| {rate} | {t.publisher} | {', '.join(t.subscribers)} | {t.description} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(render())
