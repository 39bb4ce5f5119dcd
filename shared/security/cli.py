"""``seapick keys init``: credentials and TLS certificates for a new vehicle;
``seapick keys mavlink``: a MAVLink 2 signing key (shared/security/mavlink_signing.py)."""

from __future__ import annotations

import argparse
import sys

from shared.cliargs import writable_dir
from shared.security.keys import IDENTITIES, KeyError_, init_keys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="keys_command", metavar="ACTION", required=True)
    init = sub.add_parser("init", help="make passwords, a CA and the router's TLS certificate")
    init.add_argument(
        "--out",
        type=writable_dir,  # checked before anything is made: one line, exit 2
        default="~/.config/seapick/keys",
        help="directory (outside the repo)",
    )
    init.add_argument("--vehicle", default="rov1", help="vehicle id (names the CA)")
    init.add_argument(
        "--host",
        action="append",
        help="router host name or IP for its certificate (repeat; default 127.0.0.1 and localhost)",
    )
    init.add_argument("--force", action="store_true", help="replace existing keys")
    init.set_defaults(func=run_init)
    mav = sub.add_parser(
        "mavlink",
        help="make a MAVLink 2 signing key (32 bytes as 64 hex digits, mode 0600)",
        description="Write a MAVLink 2 signing key for the vehicle service "
        "(mavlink_signing_key_file) and the autopilot (SETUP_SIGNING; docs/vehicle.md).",
    )
    mav.add_argument("--out", required=True, metavar="FILE", help="the key file to write")
    mav.add_argument(
        "--passphrase-stdin",
        action="store_true",
        help="derive the key from a passphrase read from stdin (SHA-256, as MAVProxy's "
        "`signing setup` and Mission Planner do) instead of a random one",
    )
    mav.add_argument("--force", action="store_true", help="replace an existing key file")
    mav.set_defaults(func=run_mavlink)


def run_init(args: argparse.Namespace) -> int:
    import os

    out = os.path.expanduser(args.out)
    try:
        keys = init_keys(
            out, args.vehicle, tuple(args.host or ("127.0.0.1", "localhost")), force=args.force
        )
    except (KeyError_, OSError) as exc:  # keys there already, or the disk refused: refused
        print(f"seapick keys init: {exc}", file=sys.stderr)
        return 1
    print(f"keys for {args.vehicle} in {keys.directory} (secrets mode 0600):")
    print(f"  router dictionary {keys.passwords}")
    for i in IDENTITIES:
        print(f"  {i:8s} password {keys.secret(i)}")
    print(f"  CA {keys.ca_cert}, router certificate {keys.router_cert}")
    return 0


def run_mavlink(args: argparse.Namespace) -> int:
    from shared.security.mavlink_signing import key_from_passphrase, new_key, write_key

    try:
        if args.passphrase_stdin:
            key = key_from_passphrase(sys.stdin.readline().rstrip("\r\n"))
        else:
            key = new_key()
        path = write_key(args.out, key, force=args.force)
    except KeyError_ as exc:
        print(f"seapick keys mavlink: {exc}", file=sys.stderr)
        return 2
    print(f"MAVLink signing key in {path} (mode 0600)")
    return 0
