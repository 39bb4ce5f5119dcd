"""``seapick arm``: the kinematics commands (shared.kinematics.cli) plus ``demo``, which runs the
paper's experiments against the real manipulator service and the simulated driver and arm."""

from __future__ import annotations

import argparse

from services.manipulator import demo
from shared.kinematics.cli import add_subcommands


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.set_defaults(func=lambda _args: (parser.print_help(), 2)[1])
    sub = add_subcommands(parser)
    demo_parser = sub.add_parser(
        "demo",
        help="re-run the paper's Fig. 8 line/arc or Fig. 6 sweep on the simulated arm",
        description="Runs sim.pneumatic, sim.arm and the manipulator service over the pty and "
        "the bus, reproduces one of the paper's experiments and prints its figures.",
    )
    demo.add_arguments(demo_parser)
