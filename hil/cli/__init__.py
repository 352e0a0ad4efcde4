"""The ``hil`` command: one module per subcommand, each with ``add_subparser(subparsers)``.

A subcommand module registers its parser and sets ``func`` to a ``_do_<cmd>(args) -> int``.
Bad input raises ``CliError`` (or ``ValueError``); ``main`` prints it on one line and exits 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# Subcommand modules, in the order ``hil --help`` lists them.
COMMANDS: list[str] = [
    "hil.cli.run",
    "hil.cli.brain",
    "hil.cli.foot",
    "hil.cli.bus_load",
    "hil.cli.evolve",
    "hil.cli.serve",
    "hil.cli.bench",
    "hil.cli.fuzz",
]


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description="Hardware-in-the-loop bench for CAN-based robots.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in COMMANDS:
        importlib.import_module(name).add_subparser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, ValueError, OSError) as exc:
        print(f"hil {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
