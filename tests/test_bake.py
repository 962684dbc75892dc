"""Bakes in this process: the face pass replays the world bit for bit, the store holds
``run``'s landmarks and rig curves for any chunking, resumes, a full disk keeps finished
chunks, bad options fail in one line (``crowdface bake``)."""

from __future__ import annotations

import errno

import numpy as np
import pytest
from bake_helpers import SECONDS, assert_store_equals, run_poses, store_files, write_scene
from fakes import graph_cache

zarr = pytest.importorskip("zarr", reason="the [bake] extra is not installed")
pytest.importorskip("distributed", reason="the [bake] extra is not installed")

from sim.bake import store as bstore  # noqa: E402
from sim.bake.runner import BakeOptions, bake  # noqa: E402
from sim.errors import BakeError, InputError  # noqa: E402


@pytest.fixture
def scene(bake_scene, tmp_path_factory, monkeypatch):
    monkeypatch.setenv("CROWDFACE_CACHE", str(graph_cache(tmp_path_factory)))
    return bake_scene


@pytest.fixture
def reference(bake_reference):
    return bake_reference


def _local(scene, out, **kw) -> dict:
    return bake(BakeOptions(str(scene), str(out), seconds=SECONDS, workers=0, **kw))


def test_face_pass_replays_the_world_bit_for_bit_for_any_chunking(scene, reference):
    from sim.assembly import build_world
    from sim.bake.behaviour import MemorySink, behaviour_pass
    from sim.bake.face import EVENTS, ChunkInput, face_chunk, rows_of, select_events
    from sim.scene import load_scene

    ref = reference["poses"]
    for every, (cn, ct) in ((20, (16, 20)), (7, (5, 13))):
        with build_world(load_scene(scene)) as world:
            sink = MemorySink()
            s = behaviour_pass(world, len(ref), every, sink)
        assert len(s.start_tick) > 20 and len(s.idle_tick) > 100 and len(s.hop_tick) > 20
        # the replay covers issue 11's faces: latency (clips start at a negative cursor),
        # per-face time warp, identities and blinks
        assert (s.start_cursor < 0).any() and s.looks.rate is not None
        assert np.ptp(s.looks.neutral, axis=0).max() > 1 and sink.life_arrays()["blink"].max() > 0.5
        cols = s.tables_dict()
        lives = sink.life_arrays()
        out = np.full_like(ref, np.nan)
        n, t = ref.shape[1], ref.shape[0]
        for c0 in range(0, n, cn):
            for t0 in range(0, t, ct):
                c1, t1 = min(n, c0 + cn), min(t, t0 + ct)
                k = t0 // every
                ev = {}
                for kind, names in EVENTS.items():
                    cut = (cols[names[0]] >= k * every) & (cols[names[0]] < t1)
                    ev[kind] = select_events({nm: cols[nm][cut] for nm in names}, kind, c0, c1)
                kf = {f: v[c0:c1] for f, v in sink.keyframes[k].items()}
                inp = ChunkInput(
                    c0, c1, k * every, t0, t1, kf, ev, s.clip_frames, s.clip_offsets,
                    s.clip_lengths, s.tables, s.step, rows_of(s.looks, c0, c1),
                    {name: v[t0:t1, c0:c1] for name, v in lives.items()},
                )  # fmt: skip
                out[t0:t1, c0:c1] = face_chunk(inp)
        assert np.array_equal(out, ref)
        assert np.array_equal(np.stack(sink.moods), reference["moods"])


def test_store_equals_run_and_a_rerun_redoes_only_missing_or_damaged_chunks(
    scene, reference, tmp_path
):
    out = tmp_path / "a.zarr"
    first = _local(scene, out, chunk=(16, 20))
    assert first["chunks"] == first["chunks_written"] == 12 and not first["resumed"]
    assert first["curves"] == ["au_r", "au_c", "arkit"]  # on by default
    g = zarr.open_group(str(out), mode="r")
    assert_store_equals(g, reference)  # landmarks, AUs and ARKit weights of run --export
    assert reference["au_c"].any() and (reference["arkit"] > 0.3).any()  # the faces move
    assert list(g["arkit_names"][:])[:2] == ["eyeBlinkLeft", "eyeLookDownLeft"]
    assert g["au_r"].metadata.dimension_names == ("tick", "character", "au_r")
    assert np.array_equal(g["moods"][:], reference["moods"])
    assert np.array_equal(g["head"][:], reference["head"])  # the pose columns of tracks.npz
    assert np.array_equal(g["head_center"][:], reference["head_center"])
    assert list(g["names"][:]) == list(reference["names"])
    assert g.attrs["complete"] and g.attrs["seed"] == 5 and g.attrs["crowdface_version"]
    assert g["landmarks"].metadata.dimension_names == ("tick", "character", "landmark", "xy")
    before = store_files(out)
    # lose one chunk's checksum, damage another chunk's landmarks and a third's AUs
    g = zarr.open_group(str(out), mode="r+")
    g["chunk_checksum"][0, 1] = 0
    g["landmarks"][20:40, 16:32] = 0.0
    g["au_r"][40:60, 32:48] = 0.5
    assert bstore.verified(g).sum() == 9
    again = _local(scene, out, chunk=(16, 20))
    assert again["resumed"] and again["chunks_written"] == 3 and again["chunks_kept"] == 9
    assert store_files(out) == before  # identical bytes, file for file


def test_chunks_cut_anywhere_give_runs_curves(scene, reference, tmp_path):
    # chunks of 10 characters x 26 ticks cut the crowd and the clock at odd places; each
    # solves only its own frames and gets the bytes of run's export, which solves the
    # whole crowd at once (the solver's bits do not depend on the batch)
    out = tmp_path / "small.zarr"
    _local(scene, out, chunk=(10, 26))
    g = zarr.open_group(str(out), mode="r")
    t, n = reference["poses"].shape[:2]
    assert g["au_r"].chunks[:2] == (26, 10) and n % 10 and t % 26 and n > 10 and t > 26
    assert_store_equals(g, reference)


def test_another_seed_other_faces_and_float16_halves_the_landmarks(scene, reference, tmp_path):
    # same seed, same bytes: tests/test_bake_dask.py (stores of 2 and 3 workers, file for file)
    bare = _local(scene, tmp_path / "c.zarr", chunk=(16, 20), seed=6, aus=False)
    g = zarr.open_group(str(tmp_path / "c.zarr"), mode="r")
    other = g["landmarks"][:]
    assert other.shape == reference["poses"].shape
    assert not np.array_equal(other, reference["poses"])
    assert bare["curves"] == [] and "au_r" not in g and "arkit" not in g  # --no-aus: neither
    # float16 landmarks; the curves are solved from the float32 poses all the same
    half = _local(
        scene, tmp_path / "h.zarr", chunk=(16, 20), dtype="float16", aus=False, arkit=True
    )
    g = zarr.open_group(str(tmp_path / "h.zarr"), mode="r")
    assert g["landmarks"].dtype == np.float16 and half["curves"] == ["arkit"]
    assert np.array_equal(g["landmarks"][:], reference["poses"].astype(np.float16))
    assert np.array_equal(g["arkit"][:], reference["arkit"])
    assert half["landmark_bytes"] < 0.7 * other.nbytes


def test_disk_full_keeps_finished_chunks_and_the_rerun_completes(
    scene, reference, tmp_path, monkeypatch
):
    real, calls = bstore.bake_chunk, []

    def filling_up(path, digest, ti, ci):
        calls.append((ti, ci))
        if len(calls) > 5:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, digest, ti, ci)

    monkeypatch.setattr(bstore, "bake_chunk", filling_up)
    out = tmp_path / "full.zarr"
    with pytest.raises(BakeError, match=r"disk full writing the store; 5 of 12 chunks are written"):
        _local(scene, out, chunk=(16, 20), arkit=False)
    monkeypatch.setattr(bstore, "bake_chunk", real)
    done = _local(scene, out, chunk=(16, 20), arkit=False)
    assert done["chunks_kept"] == 5 and done["chunks_written"] == 7
    assert_store_equals(zarr.open_group(str(out), mode="r"), reference, ("au_r", "au_c"))


def test_a_store_of_other_settings_or_not_a_bake_is_refused(scene, tmp_path):
    out = tmp_path / "a.zarr"
    _local(scene, out, chunk=(16, 20), aus=False)
    with pytest.raises(BakeError, match=r"--out .*a.zarr: holds a bake made with other settings"):
        _local(scene, out, chunk=(16, 20), seed=9, aus=False)
    with pytest.raises(BakeError, match=r"other settings \(layout differ\)"):
        _local(scene, out, chunk=(16, 20))  # with the curves
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "cat.jpg").write_bytes(b"x")
    with pytest.raises(BakeError, match="is not a crowdface bake store"):
        _local(scene, foreign)
    assert (foreign / "cat.jpg").read_bytes() == b"x"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--chunk", "16"], "--chunk: expected CHARS,TICKS (two integers), got '16'"),
        (["--chunk", "0,5"], "--chunk: expected two positive integers, got 0,5"),
        (["--chunk", "100000,100000"], "--chunk: a 100000 x 100000 chunk holds"),
        (["--dtype", "int8"], "--dtype: expected one of float32, float16, got int8"),
        (["--scheduler", "nowhere"], "--scheduler: expected a scheduler address like tcp://"),
        (["--workers", "2", "--scheduler", "tcp://h:1"], "--workers: give --workers N or"),
        (["--seconds", "0"], "--seconds: expected a number of seconds > 0, got 0"),
        (["--seed", "-1"], "argument --seed: expected a non-negative integer, got '-1'"),
    ],
)
def test_bad_options_give_one_line_and_exit_2(scene, tmp_path, capsys, argv, message):
    from sim.cli import main

    try:
        code = main(["bake", str(scene), "--out", str(tmp_path / "x.zarr"), *argv])
    except SystemExit as exc:  # argparse's own checks (the shared --seed option)
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.zarr").exists()


def test_chunk_checksums_change_with_every_byte():
    a = np.zeros((3, 4), np.float32)
    b = a.copy()
    b[2, 3] = 1e-30
    assert bstore.checksum(a) != bstore.checksum(b) and bstore.checksum(a) != 0
    c = np.zeros(5, np.uint8)
    assert bstore.checksum(a, c) != bstore.checksum(a, c + 1) != bstore.checksum(a)
    assert isinstance(InputError("x"), ValueError)


def test_curves_of_faces_without_identities_are_refused_when_asked(scene):
    from types import SimpleNamespace

    from sim.bake.runner import _curves

    bare = SimpleNamespace(face=None, life=None)
    opt = BakeOptions(str(scene), "x.zarr")
    assert _curves(opt, bare) == (False, False)  # the default: nothing to measure, none
    with pytest.raises(InputError, match=r"^--aus: this scene's faces have no identities"):
        _curves(BakeOptions(str(scene), "x.zarr", aus=True), bare)
    assert _curves(BakeOptions(str(scene), "x.zarr", aus=False), SimpleNamespace(face=1, life=1))
    assert _curves(opt, SimpleNamespace(face=1, life=1)) == (True, True)


def test_the_recorders_only_read_what_they_declare(scene):
    from test_access import violations, watch

    from sim.assembly import build_world
    from sim.bake.behaviour import MemorySink
    from sim.bake.schedule import ScheduleBuilder
    from sim.scene import load_scene
    from systems.bake import KeyframeRecorder, ScheduleRecorder

    with build_world(load_scene(scene)) as world:
        t = world.tables
        builder = ScheduleBuilder(len(world.names), 68, 5, 1.0, 8)
        world.systems["bake_schedule"] = ScheduleRecorder(
            t.face, world.store, t.idle, world.clock, builder
        )
        world.systems["bake_keyframes"] = KeyframeRecorder(
            t.face, t.mood, t.idle, world.clock, 8, MemorySink(),
            poses=world.systems["playback"].poses,
        )  # fmt: skip
        seen = watch(world, 0.6)
        assert violations(world, seen) == []
        assert seen["bake_schedule"][1] == set()  # no writes
        # a keyframe only writes the idle poses the tick left unwritten
        assert seen["bake_keyframes"][1] <= {"face.pose", "idle.stale", "life.head"}
        assert builder.starts and builder.idle and builder.hops


def test_a_scene_without_idle_motion_bakes_too(tmp_path, scene):
    from bake_helpers import SMALL_SCENE

    text = SMALL_SCENE.replace("idle: {hop_interval: 400ms, hold: 100ms}", "idle: {enabled: false}")
    path = write_scene(tmp_path / "still", text)
    ref = run_poses(path)
    _local(path, tmp_path / "still.zarr", chunk=(16, 20), aus=False)
    got = zarr.open_group(str(tmp_path / "still.zarr"), mode="r")["landmarks"][:]
    assert np.array_equal(got, ref["poses"])
