"""The ``stickslip`` command: one entry point for every model, analysis and campaign.

One module per command group, each thin (parse, call the library, print):
:mod:`~stickslip.cli.continuum` (constants, continuum, sliding), :mod:`~stickslip.cli.md`
(deck, md, at-rest), :mod:`~stickslip.cli.analysis` (analyze, compare, report),
:mod:`~stickslip.cli.campaigns` (sweep, figures, tradeoff, scene), :mod:`~stickslip.cli.calibrate`
(calibrate). Every parameter is
checked before any work starts; a bad one ends the command with exit status 2 and a
one-line message per problem naming the parameter, its value and its valid range.
"""

from __future__ import annotations

import argparse
import sys

from stickslip.core.runformat import RunFileError, RunWriteError
from stickslip.core.validation import ParameterError


def build_parser() -> argparse.ArgumentParser:
    from stickslip.cli import analysis, calibrate, campaigns, continuum, md

    parser = argparse.ArgumentParser(
        prog="stickslip",
        description="Stick-slip friction of a sheared granular layer under a spring-pulled "
        "plate: continuum theory, reduced model, MD, and their comparison.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for group in (continuum, analysis, campaigns, calibrate, md):
        group.add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, RunFileError) as err:
        for line in str(err).splitlines():
            print(f"stickslip {args.command}: error: {line}", file=sys.stderr)
        return 2
    except RunWriteError as err:
        print(f"stickslip {args.command}: error: {err.strerror or err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"stickslip {args.command}: interrupted; no file written", file=sys.stderr)
        return 130
