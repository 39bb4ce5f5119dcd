"""``seapick run SECTION --launch FILE``: run one component of a launch file in this process
(for systemd units and debugging)."""

from __future__ import annotations

import argparse
import sys

from shared.config import ConfigError
from shared.runtime import launchfile
from shared.runtime.service import run_component


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("instance", help="section name, e.g. vehicle or sim.vehicle")
    parser.add_argument("--launch", required=True, help="launch file with its config")
    parser.add_argument("--connect", action="append", help="Zenoh endpoint to join")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        spec = launchfile.load(args.launch)
    except ConfigError as exc:
        print(f"seapick run: {exc}", file=sys.stderr)
        return 2
    entries = {e.instance: e for e in spec.entries}
    entry = entries.get(args.instance)
    if entry is None:
        print(
            f"seapick run: {args.launch}: no section {args.instance!r} (have: {', '.join(entries)})",
            file=sys.stderr,
        )
        return 2
    common = spec.common()
    if args.connect:
        from dataclasses import replace

        common = replace(common, zenoh=replace(common.zenoh, connect=tuple(args.connect)))
    return run_component(entry.component, entry.instance, entry.config, common)
