"""The ``footnav`` command line.

Each sub-command lives in its own module under :mod:`footnav.commands` with a
``register(subparsers)`` function that adds its parser and sets ``func``. Errors a
user can cause (:class:`~footnav.errors.FootnavError`, bad arguments) print one
line ``footnav: error: ...`` on stderr and exit with status 2. Anything else (an
input no check caught, or a defect) prints one ``footnav: error: unexpected ...``
line and exits with status 1; ``--debug`` shows the traceback instead. A closed
stdout pipe ends quietly with status 141, as a shell tool killed by SIGPIPE.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from footnav.errors import FootnavError

COMMANDS = ("info", "convert", "run", "compare", "tune", "characterize", "bench", "simulate", "align")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        sys.stderr.write(f"footnav: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="footnav", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"footnav.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    from footnav.outputs import exit_cleanly_on_signals

    exit_cleanly_on_signals()  # SIGTERM/SIGHUP unwind like Ctrl-C: temporary outputs are removed
    import numpy as np

    # numpy's overflow/invalid warnings would precede the one-line error that the
    # finiteness and range checks give for the same input (--debug keeps them)
    quiet = {} if debug else {"over": "ignore", "invalid": "ignore", "divide": "ignore"}
    try:
        args = build_parser().parse_args(argv)
        with np.errstate(**quiet):
            return int(args.func(args) or 0)
    except FootnavError as exc:
        if debug:
            raise
        sys.stderr.write(f"footnav: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("footnav: error: interrupted\n")
        return 130
    except MemoryError:
        if debug:
            raise
        sys.stderr.write("footnav: error: out of memory (is the input or a size option far larger than meant?)\n")
        return 1
    except BrokenPipeError:  # the reader went away (`footnav info FILE | head`): stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return 141
    except Exception as exc:  # an input no check caught, or a defect: one line, not a traceback
        if debug:
            raise
        first = (str(exc).strip().splitlines() or [""])[0]
        sys.stderr.write(f"footnav: error: unexpected {type(exc).__name__}: {first} "
                         "(rerun with --debug for the traceback; please report it)\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
