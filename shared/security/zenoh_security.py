"""Zenoh settings for a secured vehicle network: user/password, TLS, and the ACL.

The vehicle runs the router (``router_settings``); every other process is a client or peer of
it with its identity's password (``client_settings``). The ACL (evaluated by the router):
- every known identity may publish, subscribe, query and declare on ``seapick/**``;
- except that ``logger`` may not query or put ``seapick/*/*/cmd/**`` (commands), so a recorder's
  credentials can never drive the vehicle;
- unknown peers cannot even authenticate.
"""

from __future__ import annotations

from typing import Any

from shared.security.keys import IDENTITIES, KeySet, check_private

ALL_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]
COMMAND_KEYS = ["seapick/*/*/cmd/**", "seapick/*/*/*/cmd/**"]
COMMANDERS = ("surface", "vehicle")


def access_control(
    readers: tuple[str, ...] = ("logger",), commanders: tuple[str, ...] = COMMANDERS
) -> dict[str, Any]:
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {
                "id": "seapick",
                "messages": ALL_MESSAGES,
                "flows": ["ingress", "egress"],
                "permission": "allow",
                "key_exprs": ["seapick/**"],
            },
            {
                "id": "no-commands",
                "messages": ["query", "put", "delete"],
                "flows": ["ingress"],
                "permission": "deny",
                "key_exprs": COMMAND_KEYS,
            },
        ],
        "subjects": [
            {"id": "commanders", "usernames": list(commanders)},
            {"id": "readers", "usernames": list(readers)},
        ],
        "policies": [
            {"rules": ["seapick"], "subjects": ["commanders"]},
            {"rules": ["seapick", "no-commands"], "subjects": ["readers"]},
        ],
    }


def router_settings(keys: KeySet, tls: bool = True) -> dict[str, Any]:
    """Zenoh config keys for the vehicle's router (insert with ZenohSettings.extra)."""
    check_private(keys.passwords)
    out: dict[str, Any] = {
        "transport/auth/usrpwd/dictionary_file": str(keys.passwords),
        "access_control": access_control(tuple(i for i in IDENTITIES if i not in COMMANDERS)),
    }
    if tls:
        check_private(keys.router_key)
        out.update(
            {
                "transport/link/tls/root_ca_certificate": str(keys.ca_cert),
                "transport/link/tls/listen_private_key": str(keys.router_key),
                "transport/link/tls/listen_certificate": str(keys.router_cert),
            }
        )
    return out


def client_settings(keys: KeySet, identity: str, tls: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {
        "transport/auth/usrpwd": {"user": identity, "password": keys.password(identity)}
    }
    if tls:
        out["transport/link/tls/root_ca_certificate"] = str(keys.ca_cert)
    return out
