"""The ``semiactive-ftc`` command line: the parser of the subcommands
(:mod:`master.app.commands`, one module each) and how a failure is reported."""

from __future__ import annotations

import argparse
import sys

from fmus import provenance
from fmus.errors import SemiactiveFtcError

from ..engine.slave import Terminated
from .commands import COMMANDS


def exit_code(e: SemiactiveFtcError) -> int:
    """130 after Ctrl-C, 143 after SIGTERM (128 + the signal), else 1."""
    return 128 + e.signal if getattr(e, "signal", None) else 1


class _VersionAction(argparse.Action):
    """``--version``, computed only when asked (it reads every installed package's
    metadata)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(provenance.version_line())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="semiactive-ftc",
        description="LPV fault-tolerant semi-active suspension as FMI 2.0 co-simulation FMUs")
    parser.add_argument("--version", action=_VersionAction,
                        help="print the version, the Python and whether the installed "
                        "packages are those of constraints.txt, then exit")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    _describe_subcommands(sub)
    return parser


def _describe_subcommands(sub: argparse._SubParsersAction) -> None:
    """``semiactive-ftc CMD --help`` opens with a description: the command's own, else
    the line ``semiactive-ftc --help`` lists it with."""
    for action in getattr(sub, "_choices_actions", ()):
        parser = sub.choices.get(action.dest)
        if parser is not None and parser.description is None and action.help:
            parser.description = action.help[:1].upper() + action.help[1:] + "."


def _terminate(signum, frame) -> None:
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """The command line; exit status 0, 1 (a one-line reason on stderr), 130 after Ctrl-C,
    143 after SIGTERM. SIGTERM is taken like Ctrl-C: FMUs freed, temporary files removed,
    results so far kept beside the complete ones."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:
            if "rest" not in args:  # only a command with its own parser takes the rest
                parser.error(f"unrecognized arguments: {' '.join(extra)}")
            args.rest = extra
        return args.func(args)
    except BrokenPipeError:  # the reader of the output went away (`... | head`): no message
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no 2nd error at exit
        return 141  # 128 + SIGPIPE, as a shell reports it
    except SemiactiveFtcError as e:
        print(f"semiactive-ftc: {e}", file=sys.stderr)
        return exit_code(e)
    except (ValueError, OSError) as e:
        print(f"semiactive-ftc: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    except Terminated:
        print("semiactive-ftc: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("semiactive-ftc: interrupted (Ctrl-C)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
