"""The ``hil`` command: one module per subcommand, each with ``add_subparser(subparsers)``.

A subcommand module registers its parser and sets ``func`` to a ``_do_<cmd>(args) -> int``.
Bad input raises ``CliError`` (or ``ValueError``); ``main`` prints it on one line and exits 2.
Every command builds every subcommand's parser, so a subcommand module imports at its top only
what its parser needs (numpy-free names such as ``controllers.options``); numpy, scipy, matplotlib,
numba kernels, python-can, cantools and asyncio are imported inside ``_do_<cmd>``
(tests/unit/test_cli_startup.py checks ``hil --help`` in a fresh interpreter).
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
    "hil.cli.faults",
]


EXAMPLE_HEADING = "example"


class _ExampleFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the example lines as written; other text keeps the layout it was given only when it
    has line breaks (module docstrings), else it is wrapped to the terminal."""

    def _fill_text(self, text, width, indent):
        if text.startswith(EXAMPLE_HEADING) or "\n" in text.strip():
            return super()._fill_text(text, width, indent)
        return argparse.HelpFormatter._fill_text(self, text, width, indent)


def example(*command_lines: str, note: str | None = None) -> dict:
    """``add_parser`` keywords for a help text that ends with real command lines to copy."""
    text = EXAMPLE_HEADING + ("s" if len(command_lines) > 1 else "") + (f" ({note})" if note else "") + ":\n"
    text += "".join(f"  {line}\n" for line in command_lines)
    return {"epilog": text, "formatter_class": _ExampleFormatter}


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


def add_eeprom_dir_argument(parser) -> None:
    parser.add_argument("--eeprom-dir", metavar="DIR",
                        help="keep each MCU's EEPROM in DIR/<node>.eeprom (created if missing), so a "
                             "configuration SAVE over CAN survives a restart (default: no EEPROM, "
                             "SAVE answers EEPROM_ERROR)")


def checked_eeprom_dir(text: str | None):
    """``--eeprom-dir`` as a Path (made if missing), or None; a one-line CliError otherwise."""
    if text is None:
        return None
    from pathlib import Path
    path = Path(text)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"--eeprom-dir {text}: cannot use it as a directory: {exc.strerror or exc}") from None
    return path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hil", description="Hardware-in-the-loop bench for CAN-based robots.",
        **example("hil run", "hil bench step --joint LeftLeg_AnklePitch --amplitude-deg 5",
                  note="hil COMMAND --help shows each command's own"))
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
