"""The router's ACL, generated from the topic table's access marks (``Topic.access``).

``WHO`` is the one place that says which identity may do what with each access class; the
rules list every key of the table by its mark. Reading (subscribing, liveliness) is open to every
identity on ``seapick/**``; writing is allowed key by key and the default is deny, so:
- a key the table does not name cannot be written by anyone;
- a wildcard that reaches past what an identity may write (``seapick/rov1/**``) is refused:
  Zenoh allows a message only when one allowed key expression includes its key;
- a new topic is refused to readers until its mark says otherwise (streams default to
  ``state``, commands to ``control``).

``python -m shared.security.render --write`` puts the generated block into
deploy/zenoh/router.json5 and the table into docs/deploy.md; tests/security/test_acl.py fails
when either drifts from the table.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Literal

from shared.security.keys import IDENTITIES
from shared.topics import TOPICS, Topic
from shared.topics.table import ACCESS_CLASSES, Access

Op = Literal["publish", "ask", "serve"]
# the Zenoh messages each operation sends (ingress: from the identity into the router)
OP_MESSAGES: dict[Op, list[str]] = {
    "publish": ["put", "delete"],
    "ask": ["query"],
    "serve": ["declare_queryable", "reply"],
}
READ_MESSAGES = [
    "declare_subscriber",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]
EVERY_MESSAGE = [*OP_MESSAGES["publish"], *OP_MESSAGES["ask"], *OP_MESSAGES["serve"],
                 *READ_MESSAGES]  # fmt: skip
OPS: tuple[Op, ...] = ("publish", "ask", "serve")

COMMANDERS = ("surface", "vehicle")  # the boat's station and the vehicle's own services
PILOTS = ("surface",)  # teleop runs on the surface station only
EVERYONE = IDENTITIES

# access class -> operation -> the identities allowed it; an operation not listed: nobody
WHO: dict[Access, dict[Op, tuple[str, ...]]] = {
    "state": {"publish": COMMANDERS},
    "report": {"publish": EVERYONE},
    "query": {"ask": EVERYONE, "serve": COMMANDERS},
    "control": {"publish": COMMANDERS, "ask": COMMANDERS, "serve": COMMANDERS},
    "pilot": {"publish": PILOTS, "ask": PILOTS, "serve": PILOTS},
}
ROOT = "seapick/**"
# liveliness tokens (``shared.topics.alive_key``): ``**`` never matches a chunk starting with @
ALIVE = "seapick/*/@alive/*"
MEANING: dict[Access, str] = {
    "pilot": "drives the vehicle by hand or decides who does",
    "control": "changes what the vehicle, the arm or a service does",
    "state": "a service's stream others act on",
    "report": "a process's report about itself",
    "query": "a request that changes nothing",
}


def key_expr(t: Topic) -> str:
    """The ACL key expression of a topic: any vehicle, each ``{param}`` one chunk."""
    return f"seapick/*/{t.pattern()}"


def keys_of(topics: Iterable[Topic], access: Access, op: Op) -> list[str]:
    """The key expressions of the topics of one class an operation applies to (publish:
    streams; ask, serve: commands)."""
    return [key_expr(t) for t in topics if t.access == access and t.kind == _kind(op)]


def _kind(op: Op) -> str:
    return "publish" if op == "publish" else "command"


def allowed(identity: str, access: Access, op: Op, who: Mapping = WHO) -> bool:
    return identity in who[access].get(op, ())


def check_disjoint(
    topics: Sequence[Topic], identities: Sequence[str] = IDENTITIES, who: Mapping = WHO
) -> None:
    """Refuse a table where a key an identity may write intersects one it may not: a wildcard
    inside the first would reach the second."""
    import zenoh

    for identity in identities:
        for op in OPS:
            # a put reaches subscribers (streams), a query queryables (commands)
            same = [t for t in topics if t.kind == _kind(op)]
            mine = [t for t in same if allowed(identity, t.access, op, who)]
            others = [t for t in same if t not in mine]
            for a in mine:
                ka = zenoh.KeyExpr(key_expr(a))
                for b in others:
                    if ka.intersects(zenoh.KeyExpr(key_expr(b))):
                        raise ValueError(
                            f"topics {a.key} ({a.access}) and {b.key} ({b.access}) overlap: "
                            f"{identity} may {op} the first, not the second"
                        )


def access_control(
    topics: Sequence[Topic] = TOPICS,
    identities: Sequence[str] = IDENTITIES,
    who: Mapping = WHO,
) -> dict[str, Any]:
    """The ``access_control`` section of the router's Zenoh config."""
    check_disjoint(topics, identities, who)
    rules: list[dict[str, Any]] = [
        {"id": "read", "messages": READ_MESSAGES, "flows": ["ingress", "egress"],
         "permission": "allow", "key_exprs": [ROOT, ALIVE]},
        # what the router hands an identity: samples, queries and replies it may receive
        {"id": "deliver", "messages": EVERY_MESSAGE, "flows": ["egress"],
         "permission": "allow", "key_exprs": [ROOT, ALIVE]},
    ]  # fmt: skip
    granted: dict[str, list[str]] = {i: ["read", "deliver"] for i in identities}
    for access in ACCESS_CLASSES:
        # one rule per class and kind of key for the operations the same identities may do
        groups: dict[tuple[str, tuple[str, ...]], list[Op]] = {}
        for op in OPS:
            users = tuple(i for i in identities if allowed(i, access, op, who))
            if users and keys_of(topics, access, op):
                groups.setdefault((_kind(op), users), []).append(op)
        for (_, users), ops in groups.items():
            rid = f"{'-'.join(ops)}-{access}"
            messages = [m for op in ops for m in OP_MESSAGES[op]]
            rules.append({"id": rid, "messages": messages, "flows": ["ingress"],
                          "permission": "allow", "key_exprs": keys_of(topics, access, ops[0])})  # fmt: skip
            for i in users:
                granted[i].append(rid)
    _latch_rules(topics, identities, who, rules, granted)
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": i, "usernames": [i]} for i in identities],
        "policies": [{"rules": granted[i], "subjects": [i]} for i in identities],
    }


def _latch_rules(
    topics: Sequence[Topic],
    identities: Sequence[str],
    who: Mapping,
    rules: list[dict[str, Any]],
    granted: dict[str, list[str]],
) -> None:
    """A latched stream (``Topic.latched``, shared/bus/join.py): its publishers answer a
    joiner's query with the newest sample, so whoever may publish it may serve it and every
    reader may ask for it (an answer is a sample it could have received anyway)."""
    latched = [t for t in topics if t.kind == "publish" and t.latched]
    if not latched:
        return
    rules.append({"id": "ask-latched", "messages": OP_MESSAGES["ask"], "flows": ["ingress"],
                  "permission": "allow", "key_exprs": [key_expr(t) for t in latched]})  # fmt: skip
    for i in identities:
        granted[i].append("ask-latched")
    for access in ACCESS_CLASSES:
        keys = [key_expr(t) for t in latched if t.access == access]
        users = [i for i in identities if allowed(i, access, "publish", who)]
        if not keys or not users:
            continue
        rid = f"serve-latched-{access}"
        rules.append({"id": rid, "messages": OP_MESSAGES["serve"], "flows": ["ingress"],
                      "permission": "allow", "key_exprs": keys})  # fmt: skip
        for i in users:
            granted[i].append(rid)
