"""The ``crowdface`` command: argument parsing and error reporting.

Each sub-command lives in ``sim/commands/<name>.py`` with ``register(subparsers)``;
handlers are set with ``parser.set_defaults(func=...)`` and return an exit code.
Bad input (any ``InputError``) prints one line on stderr and exits 2; nothing else
here knows about particular commands.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from sim import __version__
from sim.errors import CrowdfaceError

#: Sub-command modules, in the order ``crowdface --help`` lists them.
COMMANDS = ("run", "view", "db", "graph", "synth", "mindmap", "bake", "bench")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse's own convention)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="crowdface",
        description="Behavioural facial animation for crowds: motion graphs and mind maps.",
    )
    parser.add_argument("--version", action="version", version=f"crowdface {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"sim.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    _install_warnings()
    try:
        return int(args.func(args) or 0)
    except CrowdfaceError as exc:
        print(f"crowdface: error: {error_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("crowdface: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


def error_line(exc: BaseException, limit: int = 500) -> str:
    """An error as one line of at most about ``limit`` characters (messages quote names
    and values; a hostile one must not make a multi-line or megabyte-long line)."""
    from sim.names import shorten

    return shorten(" ".join(str(exc).split()), limit)


def _install_warnings() -> None:
    """Library ``DataWarning``s become one ``crowdface: warning:`` line each on stderr."""
    import warnings

    from sim.errors import DataWarning

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        if issubclass(category, DataWarning):
            print(f"crowdface: warning: {message}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    default = warnings.showwarning
    warnings.showwarning = show
    warnings.simplefilter("always", DataWarning)


if __name__ == "__main__":
    sys.exit(main())
