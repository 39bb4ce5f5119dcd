"""Zenoh settings for a secured vehicle network: user/password, TLS, and the ACL.

The vehicle runs the router (``router_settings``); every other process is a client or peer of
it with its identity's password (``client_settings``). The ACL, evaluated by the router, is
generated from the topic table's access marks (shared/security/acl.py): every known identity
reads ``seapick/**``; only ``surface`` and ``vehicle`` command, only ``surface`` drives, and
``logger`` writes nothing but its own reports; unknown peers cannot even authenticate.
"""

from __future__ import annotations

from typing import Any

from shared.security.acl import access_control
from shared.security.keys import KeySet, check_private

__all__ = ["access_control", "client_settings", "router_settings"]


def router_settings(keys: KeySet, tls: bool = True) -> dict[str, Any]:
    """Zenoh config keys for the vehicle's router (insert with ZenohSettings.extra)."""
    check_private(keys.passwords)
    out: dict[str, Any] = {
        "transport/auth/usrpwd/dictionary_file": str(keys.passwords),
        "access_control": access_control(),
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
