"""``crowdface mindmap show FILE [--format text|dot|png|svg] [--name NAME] [--out PATH] [--json]``.

Loads one mind map file (with its includes), checks it against the database's
expression labels and prints it as an indented tree or Graphviz DOT, so an author
sees the map they wrote; ``--format png --out map.png`` draws it (rings: character,
emotions, actions, stimuli) offscreen through EGL, no Graphviz needed. FILE may also
be a scene (a mapping with ``mindmaps:``): its mind maps, inline or included, are
shown (``--name`` picks one; as DOT or PNG, in one picture). Any mistake in the file
is one line naming file:line:column (exit 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sim.commands.common import atomic_open, print_json
from sim.errors import InputError, MindMapError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("mindmap", help="inspect mind map files")
    msub = p.add_subparsers(dest="mindmap_command", metavar="ACTION")
    show = msub.add_parser(
        "show",
        help="check a mind map file and print it as a tree or Graphviz DOT",
        description="Check a mind map YAML file (or a scene's mind maps) and print the "
        "hierarchy: character -> emotions -> actions and stimuli, with weights.",
    )
    show.add_argument("file", metavar="FILE", help="mind map YAML file, or a scene file")
    show.add_argument(
        "--format",
        choices=("text", "dot", "png", "svg"),
        default="text",
        help="output format (text); png needs --out and EGL; svg needs neither",
    )
    show.add_argument("--name", help="with a scene: the mind map to show (default: all)")
    show.add_argument("--out", metavar="PATH", help="write to PATH instead of stdout")
    show.add_argument("--json", action="store_true", help="print the parsed map(s) as JSON")
    show.add_argument(
        "--allow-include-outside",
        action="store_true",
        help="let include: read files outside the file's folder tree",
    )
    show.set_defaults(func=run_show)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _load(path: str, name: str | None, outside: bool = False) -> tuple[dict, bool]:
    """Mind maps by name from FILE, and whether FILE was a scene."""
    from sim.behaviour.mindmap_yaml import IncludePolicy, load_mindmap_file
    from sim.yamlio import load_yaml

    root = load_yaml(path, MindMapError)
    if isinstance(root, dict) and "mindmaps" in root:
        from sim.scene import load_scene

        maps = dict(load_scene(path, allow_include_outside=outside).mindmaps)
        if name is not None:
            if name not in maps:
                raise InputError(
                    f"no mind map {name!r} in {path} (known: {', '.join(maps)})", "--name"
                )
            maps = {name: maps[name]}
        return maps, True
    if name is not None:
        raise InputError(f"{path} is one mind map file, not a scene; drop --name", "--name")
    policy = IncludePolicy(Path(path).parent, allow_outside=outside)
    mm = load_mindmap_file(Path(path), emotions=None, includes=policy)
    return {mm.name: mm}, False


def run_show(args: argparse.Namespace) -> int:
    from sim.behaviour.render import to_dict, to_dot, to_dot_all, to_text

    if args.format == "png" and not args.out and not args.json:
        raise InputError("png writes a file: add --out map.png", "--format")
    maps, scene = _load(args.file, args.name, args.allow_include_outside)
    if args.format == "png" and not args.json:
        return _show_png(args.file, maps, scene, args.out, args.allow_include_outside)
    if args.json:
        data = {n: to_dict(m) for n, m in maps.items()}
        print_json({"mindmaps": data} if scene else next(iter(data.values())))
        return 0
    if args.format == "svg":
        from sim.viewer.mindmap_svg import to_svg

        text = to_svg(list(maps.values()))
    elif args.format == "dot" and scene:  # one graph: dot renders only one per output
        text = to_dot_all(maps.values(), title=Path(args.file).stem)
    else:
        render = to_dot if args.format == "dot" else to_text
        text = "\n".join(render(m) for m in maps.values())
    if args.out:
        try:
            with atomic_open(args.out, "w", encoding="utf-8") as fh:
                fh.write(text)
        except OSError as exc:  # unwritable place: nothing was replaced
            raise InputError(f"cannot write: {exc}", f"--out {args.out}") from None
    else:
        print(text, end="")
    return 0


def _show_png(path: str, maps: dict, scene: bool, out: str, outside: bool = False) -> int:
    from sim.viewer.mindmap_png import render_mindmaps

    personality = _scene_personality(path, outside) if scene else None
    try:
        render_mindmaps(list(maps.values()), out, personality=personality)
    except OSError as exc:  # unwritable place: nothing was replaced
        raise InputError(f"cannot write: {exc}", f"--out {out}") from None
    print(f"wrote {out}")
    return 0


def _scene_personality(path: str, outside: bool = False) -> dict:
    """Mean personality (E,) of the characters using each mind map of a scene."""
    import numpy as np

    from sim.scene import load_scene

    sc = load_scene(path, allow_include_outside=outside)
    sums: dict[str, list] = {}
    for c in sc.characters:
        sums.setdefault(c.mindmap, []).append(np.asarray(c.personality, np.float64))
    for cr in sc.crowds:
        mid = (np.asarray(cr.personality_lo) + np.asarray(cr.personality_hi)) / 2
        sums.setdefault(cr.mindmap, []).extend([mid] * cr.count)
    return {name: np.mean(v, axis=0) for name, v in sums.items()}
