"""``ssstack examples``: the bundled example stacks."""

from __future__ import annotations

from ..common import add_command


def add_parser(sub) -> None:
    """Add ``examples`` to the subcommands ``sub``."""
    add_command(sub, "examples", run, help="list the bundled example stacks")


def run(args) -> int:
    """Print each bundled example's name and description; return 0."""
    from ...io.examples import example, example_names

    for name in example_names():
        print(f"{name:22s} {example(name).description}")
    return 0
