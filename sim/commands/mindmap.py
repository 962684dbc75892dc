"""``crowdface mindmap show FILE [--format text|dot] [--out PATH] [--json]``.

Loads one mind map file (with its includes), checks it against the database's
expression labels and prints it as an indented tree or Graphviz DOT, so an author
sees the map they wrote. Any mistake in the file is one line naming file:line:column
(exit 2).
"""

from __future__ import annotations

import argparse

from sim.commands.common import atomic_open, print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("mindmap", help="inspect mind map files")
    msub = p.add_subparsers(dest="mindmap_command", metavar="ACTION")
    show = msub.add_parser(
        "show",
        help="check a mind map file and print it as a tree or Graphviz DOT",
        description="Check a mind map YAML file and print its hierarchy "
        "(character -> emotions -> actions and stimuli, with weights).",
    )
    show.add_argument("file", metavar="FILE", help="mind map YAML file")
    show.add_argument(
        "--format", choices=("text", "dot"), default="text", help="output format (text)"
    )
    show.add_argument("--out", metavar="PATH", help="write to PATH instead of stdout")
    show.add_argument("--json", action="store_true", help="print the parsed map as JSON")
    show.set_defaults(func=run_show)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_show(args: argparse.Namespace) -> int:
    from sim.behaviour.mindmap_yaml import load_mindmap_file
    from sim.behaviour.render import to_dict, to_dot, to_text

    mm = load_mindmap_file(args.file, emotions=None)
    if args.json:
        print_json(to_dict(mm))
        return 0
    text = to_dot(mm) if args.format == "dot" else to_text(mm)
    if args.out:
        with atomic_open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    else:
        print(text, end="")
    return 0
