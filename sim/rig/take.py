"""A face take: one character's landmarks with its AUs, ARKit weights and head pose.

Every rig export (OpenFace 2 CSV, Live Link Face CSV, glTF) writes ``FaceTake``s, and
every source (synthesised clips, crowd tracks, tracker CSVs) becomes one through
``take_from_aligned`` (frames already in their neutral's frame: clips, crowd tracks)
or ``take_from_raw`` (tracker output: head motion removed first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.rig import arkit, aus


@dataclass(frozen=True, slots=True)
class FaceTake:
    """One character over T frames.

    Attributes
    ----------
    name : str
    frames : ndarray, shape (T, 68, 2)
        Landmarks as they are exported (pixels or the scene's face frame), y down.
    neutral : ndarray, shape (68, 2)
        The face at rest, in the aligned frame.
    weights : ndarray, shape (T, K)
        Sided AU weights (``basis.COLUMNS``), 1.0 = full intensity.
    gap : ndarray, shape (T,)
        Lip gap beyond the neutral, face units (AU25).
    head : ndarray, shape (T, 4)
        Roll (rad), scale, x and y shift (px) of the head; zeros and scale 1 if none.
    times : ndarray, shape (T,)
        Seconds from the start of the take (the sim clock for crowd runs).
    """

    name: str
    frames: np.ndarray
    neutral: np.ndarray
    weights: np.ndarray
    gap: np.ndarray
    head: np.ndarray
    times: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    def openface(self) -> tuple[np.ndarray, np.ndarray]:
        """OpenFace ``AU_r`` (T, 17) and ``AU_c`` (T, 18)."""
        return aus.openface_aus(self.weights, self.gap)

    def arkit(self) -> np.ndarray:
        """ARKit-52 weights, (T, 52) in [0, 1]."""
        return arkit.arkit_weights(self.weights)


def no_head(t: int) -> np.ndarray:
    """The head track of a face that does not move its head, shape (T, 4)."""
    head = np.zeros((t, 4))
    head[:, 1] = 1.0
    return head


def takes_from_aligned(
    names: list[str], frames: np.ndarray, neutral: np.ndarray, times: np.ndarray
) -> list[FaceTake]:
    """Takes of N characters whose frames are already in their neutral's frame.

    Parameters
    ----------
    names : N names
    frames : ndarray, shape (T, N, 68, 2)
        As recorded (``tracks.npz`` poses) or synthesised.
    neutral : ndarray, shape (68, 2) or (N, 68, 2)
    times : ndarray, shape (T,)
    """
    frames = np.asarray(frames)  # recorded tracks are float32: no float64 copy of them all
    t, n = frames.shape[:2]
    neutral = np.broadcast_to(np.asarray(neutral, dtype=np.float64), (n, 68, 2))
    by_face = frames.transpose(1, 0, 2, 3)  # (N, T, 68, 2)
    w = aus.solve_aus(by_face, neutral)  # batch-independent: a bake's chunks agree
    gap = aus.lip_gap(by_face, neutral)
    return [
        FaceTake(nm, by_face[i], neutral[i], w[i], gap[i], no_head(t), np.asarray(times, float))
        for i, nm in enumerate(names)
    ]


def take_from_raw(name: str, frames: np.ndarray, fps: float) -> FaceTake:
    """A take of a raw tracker track (T, 68, 2) in pixels; its first frame is the neutral."""
    aligned, neutral, head = aus.align_to_neutral(frames)
    w = aus.solve_aus(aligned, neutral)
    gap = aus.lip_gap(aligned, neutral)
    times = np.arange(len(frames)) / float(fps)
    return FaceTake(name, np.asarray(frames, np.float64), neutral, w, gap, head, times)
