"""Expression label of a pose by nearest label centroid, per region, then voted.

Centroids are the mean peak displacement (last frame minus first frame, in the
prepared database's aligned face frame) of each label's forward samples, per region.
A pose's displacement from the mean neutral is compared with every centroid of every
region; each region votes for its nearest label, weighted by how well that region
alone tells the database's own peaks apart (its accuracy on them): a region an
expression leaves still (the jaw in a smile) would otherwise vote at random. Ties go
to the label with the smallest summed, per-region normalised distance.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from sim.data.labels import LABELS, NEUTRAL
from sim.errors import InputError

if TYPE_CHECKING:
    from sim.data.sequence import MotionDB


class LabelClassifier:
    """Nearest-centroid classifier of expression peaks.

    Parameters
    ----------
    centroids : dict of str to ndarray, shape (C, Lr, 2)
        Region -> per-label mean peak displacement, labels in ``labels`` order.
    regions : dict of str to ndarray, shape (Lr,)
        Region -> landmark indices.
    labels : tuple of str
        The C labels, in centroid order.
    neutral : ndarray, shape (L, 2)
        Mean neutral face the displacements are taken from.
    weights : dict of str to float
        Region -> vote weight.
    """

    def __init__(self, centroids, regions, labels, neutral, weights) -> None:
        self.centroids = centroids
        self.regions = regions
        self.labels = tuple(labels)
        self.neutral = np.asarray(neutral, dtype=np.float32)
        self.weights = weights

    @classmethod
    def from_db(
        cls, db: MotionDB, regions: Mapping[str, np.ndarray], neutral: np.ndarray | None = None
    ) -> LabelClassifier:
        """Centroids of the forward samples' peaks of a *prepared* database."""
        fwd = [s for s in db.sequences if not s.reversed and s.label != NEUTRAL]
        if not fwd:
            raise InputError("the database has no expression samples to classify with", param="db")
        labels = tuple(lab for lab in LABELS if any(s.label == lab for s in fwd))
        disp = np.stack([s.frames[-1] - s.frames[0] for s in fwd]).astype(np.float64)
        y = np.array([labels.index(s.label) for s in fwd])
        if neutral is None:
            neutral = db.meta.get("mean_neutral")
        if neutral is None:
            neutral = np.mean([s.frames[0] for s in fwd], axis=0)
        regs = {name: np.asarray(idx, dtype=np.int64) for name, idx in regions.items()}
        centroids = {
            name: np.stack([disp[y == c][:, idx].mean(axis=0) for c in range(len(labels))])
            for name, idx in regs.items()
        }
        clf = cls(centroids, regs, labels, neutral, dict.fromkeys(regs, 1.0))
        dist = clf._distances(disp)
        clf.weights = {name: float(np.mean(np.argmin(d, axis=1) == y)) for name, d in dist.items()}
        return clf

    def _distances(self, disp: np.ndarray) -> dict[str, np.ndarray]:
        """Region -> (n, C) Frobenius distance of each displacement to each centroid."""
        out = {}
        for name, idx in self.regions.items():
            d = disp[:, idx][:, None] - self.centroids[name][None]
            out[name] = np.sqrt((d**2).sum(axis=(2, 3)))
        return out

    def predict_disp(self, disp: np.ndarray) -> list[str]:
        """Labels of displacements from the neutral, shape (n, L, 2)."""
        disp = np.asarray(disp, dtype=np.float64)
        dist = self._distances(disp)
        n, c = disp.shape[0], len(self.labels)
        votes = np.zeros((n, c))
        score = np.zeros((n, c))
        for name, d in dist.items():
            votes[np.arange(n), np.argmin(d, axis=1)] += self.weights[name]
            score += d / (d.mean(axis=1, keepdims=True) + 1e-9)
        best = votes.max(axis=1, keepdims=True)
        score = np.where(votes >= best - 1e-12, score, np.inf)
        return [self.labels[i] for i in np.argmin(score, axis=1)]

    def predict(self, poses: np.ndarray) -> list[str]:
        """Labels of absolute poses, shape (n, L, 2) (e.g. the last frames of clips)."""
        return self.predict_disp(np.asarray(poses, dtype=np.float64) - self.neutral)
