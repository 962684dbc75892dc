"""``crowdface view SCENE``: the interactive crowd viewer (glfw window)."""

from __future__ import annotations

import argparse

from sim.commands.common import print_json
from sim.commands.options import add_seed
from sim.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="watch a scene live: pan, zoom, select a face, send stimuli (H for help)",
    )
    p.add_argument("scene", help="scene YAML file")
    add_seed(p, "the simulation", default=None)
    p.add_argument("--size", default="1280x720", metavar="WxH", help="window size")
    p.add_argument("--speed", type=float, default=1.0, help="start speed (0.125 .. 8)")
    p.add_argument("--paused", action="store_true", help="start paused")
    p.add_argument("--json", action="store_true", help="print a session summary as JSON")
    p.add_argument(
        "--allow-include-outside",
        action="store_true",
        help="let include: read mind map files outside the scene's folder tree",
    )
    p.add_argument(
        "--stream",
        default=None,
        metavar="URL",
        help="publish AUs live: zmq://HOST:PORT, osc://HOST:PORT",
    )
    p.add_argument("--frames", type=int, default=None, help=argparse.SUPPRESS)  # automation
    p.set_defaults(func=cmd_view)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(
            f"expected WIDTHxHEIGHT such as 1280x720, got {text!r}", "--size"
        ) from None
    if not (64 <= w <= 16384 and 64 <= h <= 16384):
        raise InputError(f"expected a size between 64x64 and 16384x16384, got {text!r}", "--size")
    return w, h


def _streaming_factory(url: str):
    """A world factory whose worlds publish every tick on one stream (opened once)."""
    from sim.rig.live import StreamingWorld, world_neutral
    from sim.rig.stream import open_stream
    from sim.viewer.window import default_world

    holder: dict = {}

    def factory(scene, seed):
        world = default_world(scene, seed)
        if "stream" not in holder:
            try:
                holder["stream"] = open_stream(url, world_neutral(world))
            except BaseException:
                world.close()
                raise
        return StreamingWorld(world, holder["stream"])

    return factory, holder


def cmd_view(args: argparse.Namespace) -> int:
    from sim.viewer.window import SPEEDS, Viewer

    size = _size(args.size)
    if args.speed not in SPEEDS:
        choices = ", ".join(f"{s:g}" for s in SPEEDS)
        raise InputError(f"expected one of {choices}, got {args.speed:g}", "--speed")
    if args.seed is not None and args.seed < 0:
        raise InputError(f"expected a seed >= 0, got {args.seed}", "--seed")
    if args.frames is not None and args.frames < 0:
        raise InputError(f"expected a number of frames >= 0, got {args.frames}", "--frames")
    factory, stream = None, None
    if args.stream:
        from sim.rig.stream import parse_url

        parse_url(args.stream)  # a bad URL is said before the window opens
        factory, holder = _streaming_factory(args.stream)
    try:
        outside = args.allow_include_outside
        with Viewer(
            args.scene,
            seed=args.seed,
            size=size,
            world_factory=factory,
            allow_include_outside=outside,
        ) as viewer:
            viewer.speed_index = SPEEDS.index(args.speed)
            viewer.paused = args.paused
            viewer.run(frames=args.frames)
            summary = viewer.summary()
    finally:
        if factory is not None:
            stream = holder.get("stream")
            if stream is not None:
                stream.close()
    if stream is not None:
        summary["stream"] = {"url": args.stream, "sent": stream.sent, "dropped": stream.dropped}
    if args.json:
        print_json(summary)
    return 0
