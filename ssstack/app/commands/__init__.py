"""The commands of the ``ssstack`` command line, one module each.

Every module has ``add_parser(sub)``, which adds its subcommand (or, for :mod:`.sweep`, its two)
and their arguments to the ``ssstack`` parser, and ``run(args) -> int``, the command itself,
returning the exit status. ``ssstack.app.cli`` assembles the parser from them.
"""
