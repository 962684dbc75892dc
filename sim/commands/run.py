"""`crowdface run SCENE` and `crowdface demo`: headless crowd runs and their exports.

The whole output folder is staged (``sim.staged``): everything is written into a
sibling ``.DIR.stage-*`` folder, created before the simulation starts (so an
unwritable ``--out`` fails at once), and swapped in for DIR in one atomic exchange
when the run succeeded. A reader of DIR sees the whole previous run or the whole new
one; files the new run does not make are not left over from the old one.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from sim.commands.common import print_json, progress
from sim.commands.options import add_seed
from sim.errors import InputError, ViewerError
from sim.limits import MAX_TICKS
from sim.names import safe_join
from sim.staged import StagedFolder

DEMO_SCENE = "plaza.yaml"  # a shipped scene (sim.scene.shipped)
RENDER_MODES = ("none", "png", "mp4")
MAX_TRACK_BYTES = 4 * 2**30  # what a run may hold in memory for tracks.npz


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a scene headless and export its tracks")
    p.add_argument("scene", help="scene YAML file")
    _common(p, default_render="none")
    p.set_defaults(func=cmd_run)
    d = sub.add_parser("demo", help="run scenes/plaza.yaml into out/ (video included)")
    _common(d, default_render="mp4")
    d.set_defaults(func=cmd_demo)


def _common(p: argparse.ArgumentParser, default_render: str) -> None:
    p.add_argument("--seconds", type=float, default=None, help="length (default: the scene's)")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    add_seed(p, "the simulation", default=None)
    p.add_argument("--render", choices=RENDER_MODES, default=default_render, help="poster/video")
    p.add_argument("--stride", type=int, default=1, help="record every N-th tick (default 1)")
    p.add_argument("--csv", action="store_true", help="also write csv/NAME.csv per character")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--allow-include-outside",
        action="store_true",
        help="let include: read mind map files outside the scene's folder tree",
    )
    p.add_argument(
        "--export",
        action="append",
        default=None,
        metavar="KIND",
        help="rig exports: openface, livelink, gltf, aus (repeat for several)",
    )
    p.add_argument(
        "--stream",
        default=None,
        metavar="URL",
        help="publish AUs live: zmq://HOST:PORT, osc://HOST:PORT",
    )


def cmd_demo(args: argparse.Namespace) -> int:
    from sim.scene.shipped import shipped_scene

    args.scene = str(shipped_scene(DEMO_SCENE))
    return cmd_run(args)


def cmd_run(args: argparse.Namespace) -> int:
    from sim.assembly import build_world
    from sim.progress import BuildBar
    from sim.scene import load_scene

    if args.seconds is not None and not 0 < args.seconds < float("inf"):
        raise InputError(
            f"expected a finite number of seconds > 0, got {args.seconds:g}", "--seconds"
        )
    if args.seed is not None and args.seed < 0:
        raise InputError(f"expected a seed >= 0, got {args.seed}", "--seed")
    if args.stride < 1:
        raise InputError(f"expected a stride >= 1, got {args.stride}", "--stride")
    from sim.rig.exports import check_kinds
    from sim.rig.live import world_neutral

    kinds = check_kinds(getattr(args, "export", None) or [])
    scene = load_scene(args.scene, allow_include_outside=args.allow_include_outside)
    render = _renderer(args.render) if args.render != "mp4" else None
    out = Path(args.out)
    seconds = scene.duration if args.seconds is None else args.seconds
    if seconds * scene.tick_rate > MAX_TICKS:
        raise InputError(
            f"{seconds:g} s at {scene.tick_rate:g} ticks/s is more than {MAX_TICKS:,} ticks",
            "--seconds",
        )
    frames = int(round(seconds * scene.tick_rate)) // args.stride + 1
    size = frames * scene.n_characters * (68 * 2 + len(scene.emotions)) * 4
    if size > MAX_TRACK_BYTES:
        raise InputError(
            f"the tracks of {scene.n_characters} characters over {seconds:g} s would take "
            f"{size / 2**30:.1f} GiB (limit {MAX_TRACK_BYTES / 2**30:.0f} GiB); "
            "record fewer ticks with --stride N or a shorter --seconds",
            args.scene,
        )
    stage = _stage(out, scene.path)  # before the simulation: a bad --out fails now
    stream = video = None
    try:
        t0 = time.perf_counter()
        if args.render == "mp4":  # drawn in a child process while the run simulates
            video = _live_video(stage.path, scene.name)
        if getattr(args, "stream", None):  # a bad URL or a port in use is said before the run
            from sim.rig.stream import open_stream

            stream = open_stream(args.stream)
        world = build_world(
            scene, seed=args.seed, record=True, record_stride=args.stride, progress=BuildBar()
        )
        try:
            if stream is not None:
                stream.neutral = world_neutral(world)
            feed = _TickFeed(world, video)
            ticks = world.ticks_for(seconds)
            for _ in progress(range(ticks), total=ticks, desc=f"{scene.name}"):
                world.step()
                feed.send()
                if stream is not None:
                    stream.publish(world.time, world.tick, world.names, world.poses)
            sim_s = time.perf_counter() - t0
            with _write_errors(out):
                _write_outputs(
                    world,
                    stage.path,
                    scene.name,
                    args.csv,
                    render,
                    args.render,
                    kinds,
                    args.stride,
                    video,
                )
                written = [str(p) for p in stage.commit() if p.name != RUN_MARKER]
        finally:
            world.close()
    finally:
        if video is not None:
            video.close()
        if stream is not None:
            stream.close()
        stage.discard()
    summary = _summary(world, seconds, sim_s, time.perf_counter() - t0, written)
    if video is not None:  # drawn beside the simulation; wait_s: the part after it
        summary["video"] = {**video.stats, "wait_s": round(video.wait_s, 3)}
    if stream is not None:
        summary["stream"] = {"url": args.stream, "sent": stream.sent, "dropped": stream.dropped}
    if args.json:
        print_json(summary)
    else:
        _print_summary(summary)
    return 0


def _live_video(stage: Path, name: str):
    """The child process that draws ``NAME.mp4`` and ``NAME.png`` into ``stage``."""
    safe_join(stage, name)  # the name becomes two file names
    try:
        from sim.viewer.videoproc import LiveVideo
    except ImportError as exc:
        raise ViewerError(f"--render mp4: the offscreen renderer is unavailable ({exc})") from None
    return LiveVideo(stage, name)


class _TickFeed:
    """Hands each tick the world records to the live video, as it is recorded: the
    first ones with every tracks.npz key (``Tracks.arrays``), then tick by tick."""

    def __init__(self, world, video) -> None:
        self.world, self.tracks, self.video, self.sent = world, world.tracks, video, 0
        self.send()  # the build records tick 0: "no EGL" is said here, before the run

    def send(self) -> None:
        tracks = self.tracks
        if self.video is None or not len(tracks):
            return
        if not self.sent:
            self.video.start(tracks.arrays(self.world))
            self.sent = len(tracks)
        while self.sent < len(tracks):
            k = self.sent
            self.video.push(tracks.times[k], tracks.poses[k], tracks.moods[k])
            self.sent += 1


def _renderer(mode: str):
    """The offscreen renderer for ``--render png|mp4``, checked before the run starts."""
    if mode == "none":
        return None
    try:
        from sim.viewer.context import check_offscreen
        from sim.viewer.offscreen import render_outputs
    except ImportError as exc:
        raise ViewerError(
            f"--render {mode}: the offscreen renderer is unavailable ({exc})"
        ) from None
    check_offscreen()  # "no EGL" now, not after the whole simulation has run
    return render_outputs


#: What a run writes (and what an older crowdface left: ``.run-*`` temporaries); an
#: existing --out holding anything else is not a run's output and is not replaced.
RUN_MARKER = ".crowdface-run"
_RUN_FILES = (
    "tracks.npz",
    "events.jsonl",
    "csv",
    "openface",
    "livelink",
    "faces.glb",
    "aus.npz",
    RUN_MARKER,
)


def is_run_output(folder: Path) -> bool:
    """True for an empty folder, one with a run's marker, or (from an older crowdface)
    one holding ``tracks.npz`` or ``events.jsonl`` and nothing a run does not write.

    A folder of pictures alone is not a run's output: it is never replaced.
    """
    if (folder / RUN_MARKER).is_file():
        return True
    names = set()
    for entry in folder.iterdir():
        name = entry.name
        known = name in _RUN_FILES or name.startswith(".run-")
        if not known and not (entry.is_file() and name.endswith((".png", ".mp4"))):
            return False
        names.add(name)
    return not names or bool(names & {"tracks.npz", "events.jsonl"})


def _stage(out: Path, scene_path: Path) -> StagedFolder:
    """The staged output folder, or a one-line error naming ``--out``."""
    where = f"--out {out}"
    for parent in out.absolute().parents:
        if parent.exists() and not parent.is_dir():
            raise InputError(f"expected a folder, found the file {parent}", where)
    real = out.resolve()
    if Path.cwd().resolve().is_relative_to(real):
        raise InputError("refusing to replace the current folder or one above it", where)
    if scene_path.resolve().is_relative_to(real):
        raise InputError("refusing to replace the folder that holds the scene file", where)
    try:
        stage = StagedFolder(out, is_run_output)
        (stage.path / RUN_MARKER).write_text("crowdface run output\n", encoding="utf-8")
    except FileExistsError as exc:
        hint = "" if out.is_file() or not out.exists() else " (choose an empty or new folder)"
        raise InputError(f"{exc.strerror}{hint}", where) from None
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror or exc}", where) from None
    return stage


@contextmanager
def _write_errors(out: Path) -> Iterator[None]:
    """Disk full and the like, after the simulation: one line, the old output kept."""
    try:
        yield
    except OSError as exc:
        raise InputError(
            f"cannot write the output ({exc.strerror or exc}); the previous output is unchanged",
            f"--out {out}",
        ) from None


def _write_outputs(
    world,
    stage: Path,
    name: str,
    csv: bool,
    render,
    mode: str,
    kinds: list[str] = (),
    stride: int = 1,
    video=None,
) -> None:
    """Every output file of the run, into the stage folder."""
    from sim.recorder import write_npz

    arrays = world.tracks.arrays(world)
    # Stored, not deflated: float32 landmark tracks deflate by only about 11%, for
    # 3 s of CPU per 70 MB (a quarter of the demo); np.load reads both the same.
    # Written on a thread (file writes release the GIL) while the rest is made.
    with ThreadPoolExecutor(max_workers=1) as pool:
        npz = pool.submit(write_npz, stage / "tracks.npz", arrays, compress=False)
        with open(stage / "events.jsonl", "w", encoding="utf-8") as fh:
            for rec in world.events:
                fh.write(json.dumps(rec, separators=(",", ":")) + "\n")
        if csv:
            from sim.export import write_openface_csv

            (stage / "csv").mkdir()
            for i, nm in enumerate(progress(world.names, desc="csv")):
                path = safe_join(stage / "csv", nm, ".csv")
                write_openface_csv(path, arrays["poses"][:, i], world.tick_rate)
        if kinds:
            from sim.rig.exports import write_exports
            from sim.rig.live import world_neutral
            from sim.rig.take import takes_from_aligned

            # each character's AUs are measured from its own neutral (issue 11's
            # identities), on the tracks without the rigid head motion
            poses, neutral = arrays["poses"], world_neutral(world)
            if world.face is not None and "head" in arrays:
                from sim.face.compose import remove_head

                poses = remove_head(poses, arrays["head"], arrays["head_center"])
                neutral = world.face.neutral
            takes = takes_from_aligned(list(world.names), poses, neutral, arrays["times"])
            write_exports(stage, kinds, takes, world.tick_rate / stride)
        if video is not None:  # the live video: its last frames and the poster
            video.finish(arrays)
        elif render is not None:
            safe_join(stage, name)  # the renderer makes NAME.png / NAME.mp4
            render(arrays, stage, name, mode)
        npz.result()


def _summary(world, seconds: float, sim_s: float, total_s: float, written: list[str]) -> dict:
    events = world.events
    how = collections.Counter(e["how"] for e in events)
    actions = collections.Counter(e["action"] for e in events if e.get("action"))
    received = collections.Counter(e["target"] for e in events)
    acted = collections.Counter(e["target"] for e in events if e.get("action"))
    rows: list[dict[str, Any]] = []
    named = [c.name for c in world.scene.characters]
    for nm in named:
        i = world.row_of(nm)
        rows.append(_row(world, nm, [i], received[nm], acted[nm]))
    for cr in world.scene.crowds:
        members = world.crowd_rows(cr.name).tolist()
        got = sum(received[world.names[i]] for i in members)
        react = sum(1 for i in members if acted[world.names[i]])
        rows.append(_row(world, f"{cr.name} ({cr.count})", members, got, react))
    return {
        "scene": world.scene.name,
        "seed": world.seed,
        "characters": len(world.names),
        "seconds": seconds,
        "ticks": world.tick,
        "stimuli": len(events),
        "how": dict(sorted(how.items())),
        "top_actions": dict(actions.most_common(5)),
        "clips_synthesised": world.systems["synthesis"].clips_made,
        "sim_seconds": round(sim_s, 3),
        "total_seconds": round(total_s, 3),
        "ticks_per_second": round(world.tick / sim_s, 1) if sim_s > 0 else None,
        "rows": rows,
        "files": written,
    }


def _row(world, name: str, rows: list[int], received: int, acted: int) -> dict[str, Any]:
    mood = world.moods[rows].mean(axis=0)
    return {
        "name": name,
        "stimuli": received,
        "reacted": acted,
        "dominant": world.emotions[int(np.argmax(mood))],
        "mood": round(float(mood.max()), 3),
    }


def _print_summary(s: dict) -> None:
    w = sys.stdout.write
    w(
        f"{s['scene']}: {s['characters']} characters, {s['seconds']:g} s ({s['ticks']} ticks, "
        f"{s['ticks_per_second']} ticks/s), seed {s['seed']}\n"
    )
    how = ", ".join(f"{k} {v}" for k, v in s["how"].items()) or "none"
    w(f"stimuli received: {s['stimuli']} ({how}); clips synthesised: {s['clips_synthesised']}\n")
    if s["top_actions"]:
        w("top actions: " + ", ".join(f"{k} {v}" for k, v in s["top_actions"].items()) + "\n")
    width = max([len(r["name"]) for r in s["rows"]] + [9])
    w(f"\n{'character':<{width}}  stimuli  reacted  final mood\n")
    for r in s["rows"]:
        counts = f"{r['stimuli']:>7}  {r['reacted']:>7}"
        w(f"{r['name']:<{width}}  {counts}  {r['dominant']} {r['mood']}\n")
    w("\nwrote " + ", ".join(s["files"][:6]) + (" ..." if len(s["files"]) > 6 else "") + "\n")
