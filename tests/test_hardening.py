"""The pieces behind the hostile-input corpus: safe names, the staged output folder,
the graph cache's unreadable files, whole-output replacement and write errors of `run`."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest
from fakes import fake_parts, graph_cache
from test_hostile_inputs import scene

from sim.cli import main
from sim.names import crowd_member_name, member_of, name_problem, safe_join
from sim.staged import StagedFolder, recover, staged_folder


@pytest.mark.parametrize("name", ["bob", "Zoë", "old man", "mob-001", "a.b", "x" * 64])
def test_safe_names(name):
    assert name_problem(name) is None


@pytest.mark.parametrize(
    "name", ["", " ", "a/b", "..", ".x", "a\\b", "c:x", "CON", "lpt1.txt", "a\x00", "x" * 65]
)
def test_unsafe_names(name):
    assert name_problem(name) is not None
    with pytest.raises(ValueError, match="unsafe file name"):
        safe_join(Path("out"), name, ".csv")


def test_member_names_are_the_worlds(tmp_path):
    from sim.assembly import build_world
    from sim.scene import load_scene

    path = tmp_path / "s.yaml"
    crowds = (
        "crowds: [{name: mob, count: 1200, mindmap: m, personality: {}},"
        " {name: few, count: 2, mindmap: m, personality: {}}]\n"
    )
    path.write_text(scene(crowds=crowds))
    with build_world(load_scene(path), **fake_parts()) as w:
        expected = ["bob", "alice"]
        expected += [crowd_member_name("mob", i, 1200) for i in range(1200)]
        expected += [crowd_member_name("few", i, 2) for i in range(2)]
        assert w.names == expected
    assert member_of("mob-0042", {"mob": 1200}) == "mob"
    assert member_of("mob-042", {"mob": 1200}) is None  # not the world's padding
    assert member_of("mob-1201", {"mob": 1200}) is None


# -- the staged output folder ------------------------------------------------------------


def test_staged_folder_replaces_the_whole_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old-only.txt").write_text("old")
    (out / "both.txt").write_text("old")
    with staged_folder(out) as stage:
        assert stage.parent == tmp_path and stage.name.startswith(".out.stage-")
        (stage / "both.txt").write_text("new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert sorted(p.name for p in out.iterdir()) == ["both.txt"]
    assert (out / "both.txt").read_text() == "new"


def test_a_failing_writer_leaves_the_old_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a").write_text("old")
    with pytest.raises(RuntimeError), staged_folder(out) as stage:
        (stage / "a").write_text("half")
        raise RuntimeError("disk on fire")
    assert [p.name for p in tmp_path.iterdir()] == ["out"] and (out / "a").read_text() == "old"


def test_a_folder_that_is_not_this_output_is_refused(tmp_path):
    (tmp_path / "docs").mkdir()
    with pytest.raises(FileExistsError, match="refusing to replace"):
        StagedFolder(tmp_path / "docs", replaceable=lambda p: False)
    (tmp_path / "f").write_text("x")
    with pytest.raises(FileExistsError, match="found a file"):
        StagedFolder(tmp_path / "f")


def test_stale_stages_of_dead_processes_are_cleaned_live_ones_kept(tmp_path):
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    stale = tmp_path / f".out.stage-{dead}-abc"
    stale.mkdir()
    (stale / "tracks.npz").write_bytes(b"x" * 1000)
    live = tmp_path / f".out.stage-{os.getppid()}-abc"  # our parent process is running
    live.mkdir()
    recover(tmp_path / "out")
    assert not stale.exists() and live.exists()


# -- the graph cache -----------------------------------------------------------------------


def test_cache_dir_honours_xdg_below_crowdface_cache(monkeypatch, tmp_path):
    from sim.motion.cache import cache_dir

    monkeypatch.delenv("CROWDFACE_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "crowdface"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")
    assert cache_dir() == Path.home() / ".cache" / "crowdface"
    monkeypatch.setenv("CROWDFACE_CACHE", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"


def test_an_unreadable_cache_file_is_a_miss_and_is_replaced(monkeypatch, tmp_path):
    from sim.data.builtin import generate
    from sim.data.npzdb import save_npz
    from sim.data.sequence import MotionDB
    from sim.motion.cache import graphs_for
    from sim.motion.graphfile import load_graphs

    db = generate("builtin")
    small = tmp_path / "small.npz"  # a few sequences: builds in a blink
    save_npz(MotionDB([s for s in db.sequences if s.subject == db.sequences[0].subject]), small)
    spec = f"npz:{small}"
    monkeypatch.setenv("CROWDFACE_CACHE", str(tmp_path))
    first = graphs_for(spec, compression=None, sample_threshold=8.0, merge_threshold=8.0)
    damages = [
        ("prepared", b"\xff\xfe not utf-8"),
        ("prepared", b"not a hash\n"),
        ("graphs", b"PK\x03\x04 truncated"),
    ]
    for kind, damage in damages:
        [victim] = (tmp_path / "graphs").glob(f"{kind}-*")
        good = victim.read_bytes()
        victim.write_bytes(damage)
        again = graphs_for(spec, compression=None, sample_threshold=8.0, merge_threshold=8.0)
        assert again.db_hash == first.db_hash, damage
        if kind == "prepared":
            assert victim.read_bytes() == good  # prepared again and rewritten
        else:
            assert load_graphs(victim).db_hash == first.db_hash  # rebuilt and replaced


# -- run: the whole output, and write errors ---------------------------------------------


@pytest.fixture
def box(tmp_path, monkeypatch, tmp_path_factory):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("CROWDFACE_CACHE", str(graph_cache(tmp_path_factory)))
    (tmp_path / "s.yaml").write_text(scene())
    return tmp_path


def test_a_new_run_leaves_no_old_file_beside_it(box, capsys):
    assert main(["run", "s.yaml", "--out", "out", "--csv", "--seconds", "0.2"]) == 0
    assert (box / "out" / "csv" / "bob.csv").is_file()
    assert main(["run", "s.yaml", "--out", "out", "--seconds", "0.2"]) == 0
    names = sorted(p.name for p in (box / "out").iterdir())
    assert names == [".crowdface-run", "events.jsonl", "tracks.npz"]
    assert sorted(p.name for p in box.iterdir()) == ["out", "s.yaml"]  # no stage left
    wrote = capsys.readouterr().out.splitlines()[-1]
    assert wrote.startswith("wrote ") and str(box / "out" / "tracks.npz") in wrote


def test_disk_full_after_the_simulation_is_one_line_and_keeps_the_old_output(
    box, monkeypatch, capsys
):
    assert main(["run", "s.yaml", "--out", "out", "--seconds", "0.2"]) == 0
    before = (box / "out" / "tracks.npz").read_bytes()

    def full(*args, **kw):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("sim.recorder.write_npz", full)
    capsys.readouterr()
    assert main(["run", "s.yaml", "--out", "out", "--seed", "5", "--seconds", "0.2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "--out out" in err
    assert (box / "out" / "tracks.npz").read_bytes() == before
    assert sorted(p.name for p in box.iterdir()) == ["out", "s.yaml"]


def test_includes_outside_the_scene_folder_need_the_flag(box, capsys):
    (box / "shared").mkdir()
    (box / "shared" / "m.yaml").write_text(
        "stimuli: {gift: {happiness: 0.5}}\nactions: {smile: {emotion: happiness, weight: 0.3}}\n"
    )
    (box / "scenes").mkdir()
    text = scene().replace("m: {stimuli", "m: {include: ../shared/m.yaml}\n  n: {stimuli", 1)
    (box / "scenes" / "s.yaml").write_text(text)
    args = ["run", "scenes/s.yaml", "--out", "out", "--seconds", "0.2"]
    assert main(args) == 2
    assert "outside the scene's folder" in capsys.readouterr().err
    assert main([*args, "--allow-include-outside"]) == 0


def test_mindmap_show_grows_linearly_with_chain_length():
    from sim.behaviour.mindmap_yaml import parse_mindmap
    from sim.behaviour.render import to_text
    from sim.yamlio import loads_yaml

    def size(n: int) -> int:
        acts = "".join(
            f"  a{i}: {{emotion: happiness, weight: 0.3"
            + (f", then: a{i + 1}}}\n" if i < n - 1 else "}\n")
            for i in range(n)
        )
        return len(to_text(parse_mindmap(loads_yaml("actions:\n" + acts, "m.yaml"), "m")))

    assert size(300) < 2.2 * size(150)


def test_big_csv_files_show_a_progress_bar_on_a_terminal(tmp_path, monkeypatch):
    import io

    from test_hostile_inputs import ROW, openface_csv

    import sim.data.tracks_csv as tracks_csv

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    path = tmp_path / "t.csv"
    path.write_text(openface_csv([ROW.replace("1, 1,", f"{i}, 1,", 1) for i in range(1, 50)]))
    term = Terminal()
    monkeypatch.setattr(tracks_csv, "PROGRESS_BYTES", 0)
    monkeypatch.setattr(sys, "stderr", term)
    [track] = tracks_csv.read_tracks(path)
    assert track.frames.shape == (49, 68, 2)
    assert "csv" in term.getvalue() and "B" in term.getvalue()
    monkeypatch.setattr(tracks_csv, "PROGRESS_BYTES", 10**12)
    monkeypatch.setattr(sys, "stderr", quiet := Terminal())
    tracks_csv.read_tracks(path)
    assert quiet.getvalue() == ""


def test_an_output_behind_a_symlink_is_replaced_where_it_lives(tmp_path):
    real = tmp_path / "disk" / "out"
    real.mkdir(parents=True)
    (real / "old.txt").write_text("old")
    link = tmp_path / "out"
    link.symlink_to(real)
    with staged_folder(link) as stage:
        (stage / "new.txt").write_text("new")
    assert link.is_symlink() and sorted(p.name for p in real.iterdir()) == ["new.txt"]
    assert sorted(p.name for p in (tmp_path / "disk").iterdir()) == ["out"]


def test_only_a_runs_output_is_replaced(tmp_path):
    from sim.commands.run import is_run_output

    (tmp_path / "pictures").mkdir()
    (tmp_path / "pictures" / "holiday.png").write_bytes(b"png")
    assert not is_run_output(tmp_path / "pictures")
    (tmp_path / "old").mkdir()
    for name in ("tracks.npz", "plaza.png", "plaza.mp4"):
        (tmp_path / "old" / name).write_bytes(b"x")
    (tmp_path / "old" / "csv").mkdir()
    assert is_run_output(tmp_path / "old")  # written by an older crowdface
    (tmp_path / "old" / "notes.txt").write_text("mine")
    assert not is_run_output(tmp_path / "old")
    (tmp_path / "empty").mkdir()
    assert is_run_output(tmp_path / "empty")
