"""crowdface from Python: a small facade over the World for notebooks and tool scripts.

>>> from sim import api
>>> crowd = api.load("scenes/plaza.yaml", seed=1)
>>> crowd.send("gift", to="bob", source="alice")
>>> crowd.step(30)                      # one second at 30 ticks/s
>>> crowd.moods.shape, crowd.aus().shape, crowd.arkit().shape
((205, 7), (205, 17), (205, 52))
>>> crowd.export("livelink", "out/rig")  # or openface, gltf, aus; from the recording

Everything returned is a numpy array (copies, safe to keep): ``moods`` (N, E) in
``emotions`` order, ``poses`` (N, 68, 2), ``aus()`` (N, 17) OpenFace AU_r 0-5 in
``AU_NAMES`` order, ``arkit()`` (N, 52) in ``ARKIT_NAMES`` order. ``record=True`` (the
default) keeps every tick, so ``export`` writes the whole take since ``load``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.errors import InputError
from sim.rig import arkit, aus
from sim.rig.live import world_neutral

AU_NAMES: tuple[str, ...] = tuple(f"{aus.au_name(a)}_r" for a in aus.OPENFACE_AU_R)
ARKIT_NAMES: tuple[str, ...] = arkit.ARKIT_52


class Crowd:
    """A running scene (see the module doc). Build it with ``load``."""

    def __init__(self, world) -> None:
        self.world = world
        self._neutral = world_neutral(world)
        self._solver = aus.make_solver(self._neutral.reshape(-1, 68, 2)[:1])
        self._cached: tuple[int, np.ndarray] | None = None

    # -- reading ----------------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return list(self.world.names)

    @property
    def emotions(self) -> tuple[str, ...]:
        return tuple(self.world.emotions)

    @property
    def time(self) -> float:
        """Seconds of simulation so far."""
        return float(self.world.time)

    @property
    def tick(self) -> int:
        return int(self.world.tick)

    @property
    def moods(self) -> np.ndarray:
        """Moods now, (N, E) float32."""
        return np.array(self.world.moods)

    @property
    def poses(self) -> np.ndarray:
        """Landmarks now, (N, 68, 2) float32 (the scene's face frame, y down)."""
        return np.array(self.world.poses)

    def weights(self) -> np.ndarray:
        """Sided AU weights now, (N, K) (``sim.rig.basis.COLUMNS``), 1.0 = full."""
        if self._cached is None or self._cached[0] != self.tick:
            poses = np.asarray(self.world.poses, dtype=np.float64)
            w = aus.solve_weights(poses[None] - self._neutral, self._solver)[0]
            self._cached = (self.tick, w)
        return self._cached[1].copy()

    def aus(self) -> np.ndarray:
        """OpenFace AU intensities now, (N, 17), 0-5 in ``AU_NAMES`` order."""
        gap = aus.lip_gap(np.asarray(self.world.poses, np.float64), self._neutral)
        return aus.openface_aus(self.weights(), gap)[0]

    def arkit(self) -> np.ndarray:
        """ARKit-52 blendshape weights now, (N, 52) in [0, 1], ``ARKIT_NAMES`` order."""
        return arkit.arkit_weights(self.weights())

    # -- acting -----------------------------------------------------------------------
    def step(self, ticks: int = 1) -> None:
        """Advance ``ticks`` fixed ticks."""
        for _ in range(int(ticks)):
            self.world.step()

    def _row(self, who: str | int) -> int:
        if isinstance(who, str):
            try:
                return self.world.row_of(who)
            except KeyError:
                raise InputError(f"no character {who!r} in the scene", "name") from None
        return int(who)

    def send(self, stimulus: str, to: str | int, source: str | int | None = None) -> None:
        """Send ``stimulus`` to a character (name or row), from ``source`` (None: a player)."""
        self.world.send_stimulus(
            self._row(to), stimulus, None if source is None else self._row(source)
        )

    def world_stimulus(self, name: str, at: tuple[float, float], radius: float) -> None:
        """A world stimulus (the scene's ``world_stimuli``) for everyone near ``at``."""
        self.world.world_stimulus(name, at, radius)

    # -- writing ----------------------------------------------------------------------
    def export(self, kind: str, folder: str | Path) -> list[Path]:
        """Write rig export ``kind`` (openface, livelink, gltf, aus) of the recording."""
        from sim.rig.exports import check_kinds, write_exports
        from sim.rig.take import takes_from_aligned

        kinds = check_kinds([kind], "kind")
        tracks = getattr(self.world, "tracks", None)
        if tracks is None or len(tracks) == 0:
            raise InputError("nothing recorded yet: load(..., record=True) and step first", "kind")
        arrays = tracks.arrays(self.world)
        takes = takes_from_aligned(self.names, arrays["poses"], self._neutral, arrays["times"])
        return write_exports(Path(folder), kinds, takes, self.world.tick_rate)

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> Crowd:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def load(scene: str | Path, seed: int | None = None, record: bool = True) -> Crowd:
    """Load a scene YAML and build its world (motion graphs from the cache)."""
    from sim.assembly import build_world
    from sim.scene import load_scene

    return Crowd(build_world(load_scene(scene), seed=seed, record=record))
