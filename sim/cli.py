"""``seapick sim PART ...``: the simulator's command-line tools, one part per sim package.

Each part lives with its code in ``sim/<package>/cli.py`` (``add_arguments(parser)`` setting
``func``, like every seapick command) and is imported only when its command is used, so each
engineer edits only their own part. Add a part here: name -> (module, one-line help).
"""

from __future__ import annotations

import argparse
import importlib

from shared.cliargs import ArgumentParser, parse_only, run_checks

PARTS: dict[str, tuple[str, str]] = {
    "vehicle": (
        "sim.vehicle.cli",
        "run the simulated ROV and its ArduSub alone on a MAVLink endpoint",
    ),
    "render": ("sim.camera.cli", "render one frame of a seeded scene (top or side camera)"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    lines = "\n".join(f"  {name:10s} {help_text}" for name, (_, help_text) in PARTS.items())
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = f"parts:\n{lines}\n\nseapick sim PART --help: the part's options"
    parser.add_argument("part", choices=sorted(PARTS), metavar="PART", help="which simulator part")
    parser.add_argument("args", nargs=argparse.REMAINDER, help="the part's options")
    parser.set_defaults(func=run, cli_parses_in_func=True)  # the part's options: in run()


def run(args: argparse.Namespace) -> int:
    module, help_text = PARTS[args.part]
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and module.startswith(exc.name):
            print(f"seapick sim {args.part}: not available in this build ({module} is missing)")
            return 2
        raise
    sub = ArgumentParser(prog=f"seapick sim {args.part}", description=help_text)
    mod.add_arguments(sub)
    part_args = sub.parse_args(args.args)
    run_checks(part_args)
    if parse_only():
        return 0
    return int(part_args.func(part_args) or 0)
