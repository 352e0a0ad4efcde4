"""Every ``hil`` subcommand's ``--help`` ends with an example: real command lines that parse."""
import argparse
import shlex

import pytest

from hil.cli import build_parser

EXAMPLE_HEADING = "example"


def _subcommand_parsers(parser, prefix=("hil",)):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield prefix + (name,), sub
                yield from _subcommand_parsers(sub, prefix + (name,))


SUBCOMMANDS = [(("hil",), build_parser())] + list(_subcommand_parsers(build_parser()))


def _example_lines(help_text: str) -> list[str]:
    lines = help_text.splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith(EXAMPLE_HEADING)]
    assert starts, "no example section"
    out = []
    for line in lines[starts[-1] + 1:]:
        if not line.startswith("  hil "):
            break
        out.append(line.strip())
    return out


def test_the_cli_has_the_subcommands_this_test_walks():
    names = {" ".join(path) for path, _parser in SUBCOMMANDS}
    assert {"hil run", "hil evolve", "hil foot calibrate", "hil bench sweep", "hil serve"} <= names


@pytest.mark.parametrize("path, parser", SUBCOMMANDS, ids=[" ".join(p) for p, _ in SUBCOMMANDS])
def test_each_subcommand_help_shows_an_example_that_parses(path, parser):
    lines = _example_lines(parser.format_help())
    assert lines, "the example section holds no command line"
    assert any(line.startswith(" ".join(path)) for line in lines), f"no example of {' '.join(path)}"
    for line in lines:
        for command in line.split("&&"):
            argv = shlex.split(command.strip().rstrip("&"))
            assert argv[0] == "hil"
            build_parser().parse_args(argv[1:])     # argparse exits (a test error) on a bad line
