"""The `monopod` command. Everything a person types or reads here is in SI units.

One module per subcommand, each with ``add_parser(subparsers)`` registering its parser and
setting ``func`` (the command, returning an exit code). Adding a subcommand is one line in
`SUBCOMMANDS`. Shared argument helpers live in `_args`, file checks in `monopod.io`. Bad input
exits with code 2 and one message naming the option; a command imports the heavy modules
(numba kernels, matplotlib, CasADi) only when it runs, so `--help` and errors are instant.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys

from ..errors import MonopodError
from ._args import (  # noqa: F401 - the helpers' public home for subcommand modules
    Parser,
    UsageError,
    _int_type,
    _range_type,
    add_params_args,
    add_terrain_args,
    int_type,
    params_from_args,
    range_type,
    terrain_from_args,
)

# subcommand modules, in the order `monopod --help` lists them (relative to this package or
# absolute); each defines add_parser(subparsers)
SUBCOMMANDS: tuple[str, ...] = (
    ".simulate",
    ".animate",
    ".plot",
    ".gait",
    ".scenario",
    ".sweep",
    ".reproduce",
    ".report",
    ".falls",
    ".tune",
    ".train",
    ".soup",
    ".compile",
)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    ap = Parser(
        prog="monopod",
        description="Simulate, optimize and control a planar series-elastic monopod hopper. "
        "Everything you type and read is SI (cm, cm/s, deg, s, Hz, J, N, N m).",
    )
    ap.add_argument("--version", action="version", version=f"monopod {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(name, __name__).add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a, extra = ap.parse_known_args(argv)
    # the command as typed, for the files that record how they were made
    a.command_line = " ".join(["monopod"] + [shlex.quote(x) for x in
                                             (sys.argv[1:] if argv is None else argv)])
    prog = " ".join(["monopod", a.command] + ([a.gait_command] if a.command == "gait" else []))
    if extra:  # argparse would report these from the top level, away from the subcommand
        ap.exit(2, f"{prog}: error: unrecognized arguments: {' '.join(extra)}\n"
                   f"(see `{prog} --help`)\n")
    try:
        return a.func(a)
    except MonopodError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
