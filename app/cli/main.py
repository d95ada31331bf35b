"""The ``evolab`` command line: check-body, simulate, run, runs, resume, export, backup, fork,
verify, export-replay, serve.

Every user error (a broken body file, a bad option, an unknown run) is one readable line on
stderr and exit status 1 (2 for usage errors, from argparse) — never a traceback. Each
command module declares its arguments next to its command: :mod:`.bodies` (check-body,
simulate), :mod:`.runs` (run, resume, runs, export, backup), :mod:`.tree` (fork, verify, export-replay),
:mod:`.serve` (serve). They are imported inside :func:`main` (DART, numpy, viser: a second
or more) with a first Ctrl-C deferred (:func:`.signals.deferred_interrupt`), so that a
Ctrl-C while they load is "evolab: interrupted" too, not a traceback.
"""

from __future__ import annotations

import argparse
import sys

from .signals import deferred_interrupt


def build_parser() -> argparse.ArgumentParser:
    from . import bodies, runs, serve, tree

    p = argparse.ArgumentParser(prog="evolab", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    bodies.add_commands(sub)
    runs.add_commands(sub)
    tree.add_commands(sub)
    serve.add_command(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    with deferred_interrupt() as interrupted:  # a Ctrl-C while the modules load: "interrupted", no traceback
        try:
            from sim.errors import BodyFileError

            from ..runs.errors import EvaluatorUnavailable, UserError

            args = build_parser().parse_args(argv)
        except KeyboardInterrupt:  # a second Ctrl-C
            interrupted.append(2)
    if interrupted:
        print("evolab: interrupted", file=sys.stderr)
        return 130
    try:
        return int(args.func(args) or 0)
    except BodyFileError as e:
        print(str(e), file=sys.stderr)
        return 1
    except (UserError, EvaluatorUnavailable) as e:
        print(f"evolab: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("evolab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
