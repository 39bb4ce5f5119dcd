"""The `seapick` command line.

Each top-level command lives with the code it drives and is loaded only when it is used, so
`seapick --help` stays fast and `shared/` never imports a service or the simulator: the table
below names modules as strings. A command module provides ``add_arguments(parser)``, which
adds its options (and sub-commands) and sets ``func`` (``func(args) -> int``) with
``parser.set_defaults``, and may set ``cli_check`` (``cli_check(args)``, raising
``shared.cliargs.UsageError``) for what its options' ``type=`` validators cannot see alone.

Errors are one line on stderr: status 2 for a usage error (argparse or a check), 1 for a
refused operation; an unexpected exception is one line too (status 1) unless ``--debug``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from importlib import metadata

from shared import cliargs

# command -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "launch": ("shared.runtime.launch_cli", "start the services of a launch file (deploy/*.toml)"),
    "status": ("shared.runtime.status_cli", "list live services, their health and topic rates"),
    "run": ("shared.runtime.run_cli", "run one service or sim component in this process"),
    "arm": ("services.manipulator.cli", "soft-arm kinematics, calibration, workspace, demos"),
    "sim": ("sim.cli", "simulated vehicle, pneumatic driver, cameras and world"),
    "camera": ("services.camera.cli", "camera snapshots and the list of cameras"),
    "log": ("services.logger.cli", "dive-log tools: info, plot, export, frames, recover"),
    "replay": ("services.logger.replay_cli", "republish an MCAP dive log onto Zenoh"),
    "foxglove": ("services.logger.foxglove_cli", "bridge live topics to Foxglove"),
    "mission": ("services.sequencer.cli", "check or run a mission script"),
    "dive": ("services.sequencer.dive_cli", "run a whole dive (--sim: the simulated stack)"),
    "teleop": ("services.teleop.cli", "gamepad teleop and the surface page"),
    "keys": ("shared.security.cli", "make credentials and TLS certificates for a vehicle"),
}


def version() -> str:
    try:
        return metadata.version("seapick")
    except metadata.PackageNotFoundError:  # running from a source tree without install
        return "0+unknown"


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported (all when None is not needed)."""
    parser = cliargs.ArgumentParser(
        prog="seapick",
        description="seapick: mission stack for a seafood-collecting ROV with a soft arm.",
    )
    parser.add_argument("--version", action="version", version=f"seapick {version()}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an unexpected error"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        cmd = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            try:
                mod = importlib.import_module(module)
            except ModuleNotFoundError as exc:
                if exc.name and module.startswith(exc.name):
                    cmd.set_defaults(func=_unavailable(name, module))
                    continue
                raise
            mod.add_arguments(cmd)
    return parser


def _unavailable(name: str, module: str):
    def run(_args: argparse.Namespace) -> int:
        print(f"seapick {name}: not available in this build ({module} is missing)", file=sys.stderr)
        return 2

    return run


def _status(exc: SystemExit) -> int:
    if isinstance(exc.code, str):  # sys.exit("message")
        print(exc.code, file=sys.stderr)
    return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a usage error (printed) or --help: a status, also in-process
        return _status(exc)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0 if args.command is None else 2
    prog = getattr(args, "cli_prog", None) or f"seapick {args.command}"
    try:
        cliargs.run_checks(args)
        if cliargs.parse_only() and not getattr(args, "cli_parses_in_func", False):
            return 0
        return int(args.func(args) or 0)
    except cliargs.UsageError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return cliargs.USAGE
    except SystemExit as exc:  # a sub-parser's usage error (seapick sim PART ...)
        return _status(exc)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except (Exception, MemoryError) as exc:
        if args.debug:
            raise
        what = "out of memory" if isinstance(exc, MemoryError) else type(exc).__name__
        print(
            f"{prog}: unexpected error: {what}: {str(exc).splitlines()[0] if str(exc) else ''} "
            "(seapick --debug ... shows the traceback)",
            file=sys.stderr,
        )
        return cliargs.REFUSED


if __name__ == "__main__":
    sys.exit(main())
