"""A ``seapick`` command that fails unexpectedly (for tests/foundation/test_cli_errors.py)."""

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.set_defaults(func=_boom)


def _boom(_args: argparse.Namespace) -> int:
    raise RuntimeError("boom: an internal bug\nsecond line")
