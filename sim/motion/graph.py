"""Region motion graphs: the data classes, build parameters and the byte layout.

One ``RegionGraph`` per facial region (paper sec. 4.1); ``MotionGraphs`` holds them
with the face's mean neutral pose and how they were built.

Memory and compression
----------------------
Both a graph and its baseline, the *node-per-pose graph* (one node for every pose
the builder consumed, i.e. every frame of every prepared sequence, reversed copies
included, and one edge for every pair of consecutive frames), are counted with the
same layout, the one the graph file stores:

- per node of a region with ``Lr`` landmarks and ``K = len(LABELS)`` labels:
  ``disp`` and ``vel`` (``2 * Lr * 2`` float32), ``merge_count`` (1 float32),
  ``labels`` and ``peak`` (``2 * K`` bool), ``peak_len_mean`` and ``peak_len_std``
  (``2 * K`` float32), one CSR row pointer (int32):
  ``node_bytes = 16 * Lr + 4 + 2 * K + 8 * K + 4``;
- per edge: its column index (int32) and weight (float32): ``edge_bytes = 8``.

Per-region constants (landmark indices, neutral pose) are left out of both. Then
``compression = 1 - graph bytes / node-per-pose bytes``, summed over the regions.
Reversed copies count in the baseline (they are poses of the prepared database) but
share their forward twin's nodes, so a prepared database's graphs never compress much
less than about 0.5, however small the thresholds.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
import scipy.sparse

from sim.data.labels import LABELS
from sim.errors import InputError
from sim.motion.similarity import DEFAULT_LAMBDA

#: Bytes per edge in the layout above (int32 column + float32 weight).
EDGE_BYTES = 8
#: Default ratio merge threshold / sample threshold when searching for a compression.
DEFAULT_RATIO = 1.0


def node_bytes(n_region_landmarks: int, n_labels: int = len(LABELS)) -> int:
    """Bytes per node of a region with ``n_region_landmarks`` landmarks (module doc)."""
    return 16 * n_region_landmarks + 4 + 2 * n_labels + 8 * n_labels + 4


@dataclass(frozen=True)
class BuildParams:
    """How a set of region graphs is built.

    Either both thresholds are given (eq. 1 units: pixels summed over a region's
    landmarks), or ``compression`` is the target the threshold search meets (with
    ``merge_threshold = ratio * sample_threshold``). After a build, the graphs' params
    hold the thresholds used and, for a search, the target too.

    Parameters
    ----------
    sample_threshold : float or None
        A frame merges into its most similar sample-graph node when eq. 1 is below it.
    merge_threshold : float or None
        A sample-graph node merges into its most similar final node below it.
    lam : float
        Weight of the velocity influence in eq. 1 (>= 0).
    seed : int
        Seed of the generator that picks the sample graph the final graph starts from.
    compression : float or None
        Target compression ratio in (0, 1) for the threshold search.
    ratio : float
        ``merge_threshold / sample_threshold`` during the search (> 0).
    """

    sample_threshold: float | None = None
    merge_threshold: float | None = None
    lam: float = DEFAULT_LAMBDA
    seed: int = 0
    compression: float | None = None
    ratio: float = DEFAULT_RATIO

    def __post_init__(self) -> None:
        for name in ("sample_threshold", "merge_threshold"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise InputError(f"expected a positive threshold, got {v!r}", param=name)
        if (self.sample_threshold is None) != (self.merge_threshold is None):
            raise InputError(
                "give both thresholds (sample and merge) or neither",
                param="sample_threshold" if self.sample_threshold is None else "merge_threshold",
            )
        if self.compression is not None and not (0.0 < self.compression < 1.0):
            raise InputError(
                f"expected a compression ratio in (0, 1), got {self.compression!r}",
                param="compression",
            )
        if self.sample_threshold is None and self.compression is None:
            raise InputError("give the thresholds or a target compression", param="compression")
        if not (math.isfinite(self.lam) and self.lam >= 0):
            raise InputError(f"expected lambda >= 0, got {self.lam!r}", param="lam")
        if not (math.isfinite(self.ratio) and self.ratio > 0):
            raise InputError(
                f"expected a positive threshold ratio, got {self.ratio!r}", param="ratio"
            )
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, int | np.integer)
            or self.seed < 0
        ):
            raise InputError(
                f"expected a non-negative integer seed, got {self.seed!r}", param="seed"
            )

    @property
    def has_thresholds(self) -> bool:
        return self.sample_threshold is not None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BuildParams:
        """Inverse of ``to_dict``; unknown keys are an error (``InputError``)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise InputError(f"unknown build parameter(s) {', '.join(unknown)}", param="params")
        return cls(**d)


@dataclass
class RegionGraph:
    """The directed motion graph of one facial region.

    Attributes
    ----------
    name : str
    landmarks : ndarray, shape (Lr,), int64
        Indices into the face's landmarks.
    neutral : ndarray, shape (Lr, 2), float32
        The region's mean neutral pose (absolute, prepared-database pixels).
    disp : ndarray, shape (N, Lr, 2), float32
        Node pose as displacement from ``neutral``; node 0 is the source (zeros).
    vel : ndarray, shape (N, Lr, 2), float32
        Mean landmark velocity of the frames merged in, px/frame, in the samples'
        neutral-to-peak direction (reversed copies add their velocity negated, so the
        two passes over a pose agree instead of cancelling).
    merge_count : ndarray, shape (N,), float32
        Mean length of the runs of consecutive sample frames merged into the node (>= 1).
    labels : ndarray, shape (N, K), bool
        Labels (``LABELS`` order) of the samples whose frames merged in.
    peak : ndarray, shape (N, K), bool
        A forward sample of label k ended (peaked) in this node.
    peak_len_mean, peak_len_std : ndarray, shape (N, K), float32
        Mean and (population) standard deviation of the frame count of those samples,
        neutral and peak frames included; nan where ``peak`` is False.
    edges : scipy.sparse.csr_matrix, shape (N, N), float32
        Directed edges; weight = eq. 1 similarity of the two node poses plus
        ``EDGE_EPS`` (strictly positive, so csgraph keeps zero-distance edges).
    """

    name: str
    landmarks: np.ndarray
    neutral: np.ndarray
    disp: np.ndarray
    vel: np.ndarray
    merge_count: np.ndarray
    labels: np.ndarray
    peak: np.ndarray
    peak_len_mean: np.ndarray
    peak_len_std: np.ndarray
    edges: scipy.sparse.csr_matrix

    @property
    def n_nodes(self) -> int:
        return int(self.disp.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges.nnz)

    @property
    def source(self) -> int:
        """The neutral source node (always 0)."""
        return 0

    def poses(self) -> np.ndarray:
        """Absolute node poses, shape (N, Lr, 2), float32."""
        return self.neutral[None] + self.disp

    def peak_nodes(self, label: str) -> np.ndarray:
        """Indices of the nodes where samples of ``label`` peaked, shape (P,), int64."""
        if label not in LABELS:
            raise InputError(f"unknown label {label!r} (expected one of {', '.join(LABELS)})")
        return np.flatnonzero(self.peak[:, LABELS.index(label)])

    def peak_counts(self) -> dict[str, int]:
        """Label -> number of peak nodes, for labels with at least one."""
        counts = self.peak.sum(axis=0)
        return {lab: int(c) for lab, c in zip(LABELS, counts, strict=True) if c}

    def nbytes(self) -> int:
        """Bytes in the layout of the module doc."""
        return self.n_nodes * node_bytes(len(self.landmarks)) + self.n_edges * EDGE_BYTES


@dataclass
class MotionGraphs:
    """The region graphs of one database, built with one set of parameters.

    Attributes
    ----------
    regions : dict of str to RegionGraph
    neutral : ndarray, shape (L, 2), float32
        The full mean neutral face.
    n_landmarks : int
    params : BuildParams
        Thresholds used (and the target compression, when searched for).
    db_hash : str
        ``MotionDB.content_hash()`` of the prepared database the graphs come from.
    n_poses : int
        Poses the builder consumed (frames of all prepared sequences): the node count
        of the node-per-pose baseline, per region.
    n_transitions : int
        Consecutive frame pairs consumed: the baseline's edge count, per region.
    meta : dict
        Free-form JSON-able extras (database spec, build time, ...).
    """

    regions: dict[str, RegionGraph]
    neutral: np.ndarray
    n_landmarks: int
    params: BuildParams
    db_hash: str
    n_poses: int = 0
    n_transitions: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    def nbytes(self) -> int:
        """Graph bytes summed over the regions (module doc layout)."""
        return sum(g.nbytes() for g in self.regions.values())

    def baseline_nbytes(self) -> int:
        """Bytes of the node-per-pose graphs of the same regions, same layout."""
        return sum(
            self.n_poses * node_bytes(len(g.landmarks)) + self.n_transitions * EDGE_BYTES
            for g in self.regions.values()
        )

    def compression(self) -> float:
        """``1 - nbytes() / baseline_nbytes()`` (nan without a baseline)."""
        base = self.baseline_nbytes()
        return 1.0 - self.nbytes() / base if base else float("nan")

    def info(self) -> dict[str, Any]:
        """Summary for ``crowdface graph info --json``."""
        return {
            "regions": {
                name: {
                    "nodes": g.n_nodes,
                    "edges": g.n_edges,
                    "peak_nodes": g.peak_counts(),
                    "bytes": g.nbytes(),
                }
                for name, g in self.regions.items()
            },
            "n_landmarks": self.n_landmarks,
            "bytes": self.nbytes(),
            "baseline_bytes": self.baseline_nbytes(),
            "compression": round(self.compression(), 6),
            "params": self.params.to_dict(),
            "db_hash": self.db_hash,
        }
