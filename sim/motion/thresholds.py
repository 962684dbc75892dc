"""Find the build thresholds that give a target compression ratio.

Both thresholds are tied, ``merge = ratio * sample = ratio * x``; compression grows
with ``x`` (bigger thresholds merge more poses into fewer nodes). ``search_scale``
brackets the target by steps of x4 from a data-driven first guess, then narrows the
bracket on ``log x`` with the Illinois variant of regula falsi (a bisection step
whenever interpolation stalls), until the compression is within ``tol`` of the target.
Greedy merging is monotone in ``x`` only up to small steps of a node or two; the
search keeps a bracket, so such steps cannot mislead it, they only bound how close it
can get (far below ``tol`` on any database of a few hundred frames).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from sim.errors import InputError

if TYPE_CHECKING:
    from sim.motion.build import BuildInputs, Progress
    from sim.motion.graph import BuildParams, MotionGraphs

#: Default distance to the target compression at which the search stops.
DEFAULT_TOL = 0.002
_MAX_EVALS = 40
_STEP = 4.0


def search_scale(
    evaluate: Callable[[float], float],
    target: float,
    x0: float,
    tol: float = DEFAULT_TOL,
    max_evals: int = _MAX_EVALS,
    x_min: float = 1e-9,
    x_max: float = 1e9,
) -> tuple[float, float, int]:
    """Find ``x > 0`` with ``|evaluate(x) - target| <= tol`` for an increasing ``evaluate``.

    Parameters
    ----------
    evaluate : callable float -> float
        Non-decreasing in ``x`` (up to small steps).
    target : float
    x0 : float
        First guess (> 0).
    tol : float
        Accepted distance to the target.
    max_evals : int
        Evaluations at most; the closest point seen is returned when they run out.
    x_min, x_max : float
        Limits of the bracketing walk.

    Returns
    -------
    (x, value, evals) : tuple of float, float, int
        The closest point found, its value and the number of evaluations.

    Raises
    ------
    InputError
        When the target lies outside ``[evaluate(x_min), evaluate(x_max)]`` as far as
        the walk reaches (``where="compression"``).
    """
    seen: list[tuple[float, float]] = []

    def f(x: float) -> float:
        v = float(evaluate(x))
        seen.append((x, v))
        return v - target

    def best() -> tuple[float, float, int]:
        x, v = min(seen, key=lambda p: abs(p[1] - target))
        return x, v, len(seen)

    x = float(x0)
    fx = f(x)
    if abs(fx) <= tol:
        return best()
    # Bracket: walk by x4 up (value too low) or down (too high) until the sign changes.
    step = _STEP if fx < 0 else 1.0 / _STEP
    while True:
        px, pfx = x, fx
        x *= step
        if not (x_min <= x <= x_max):
            which = (
                "the largest thresholds give" if step > 1 else "even the smallest thresholds give"
            )
            raise InputError(
                f"target {target:g} is out of reach for this database: {which} {seen[-1][1]:.4f}",
                param="compression",
            )
        fx = f(x)
        if abs(fx) <= tol:
            return best()
        if (fx > 0) == (step > 1):
            break
    (lo, flo), (hi, fhi) = sorted([(px, pfx), (x, fx)])  # increasing: f(lo) < 0 < f(hi)

    a, b = math.log(lo), math.log(hi)
    fa, fb = flo, fhi
    side = 0
    while len(seen) < max_evals and b - a > 1e-12:
        c = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (a < c < b):
            c = 0.5 * (a + b)
        fc = f(math.exp(c))
        if abs(fc) <= tol:
            break
        if fc < 0:
            a, fa = c, fc
            if side == -1:
                fb *= 0.5  # Illinois: halve the stale end so the bracket shrinks on both sides
            side = -1
        else:
            b, fb = c, fc
            if side == 1:
                fa *= 0.5
            side = 1
    return best()


def initial_scale(inputs: BuildInputs) -> float:
    """A first threshold guess: the median eq. 1 distance (no velocity term) between
    consecutive frames, averaged over the regions. Poses closer than one typical step
    merge, which lands near the middle of the compression range."""
    out = []
    for idx in inputs.regions.values():
        steps = [np.sqrt((np.diff(d[:, idx], axis=0) ** 2).sum(-1)).sum(-1) for d in inputs.disp]
        out.append(float(np.median(np.concatenate(steps))))
    x0 = float(np.mean(out))
    return x0 if x0 > 0 else 1.0


def search_thresholds(
    inputs: BuildInputs,
    params: BuildParams,
    tol: float = DEFAULT_TOL,
    *,
    progress: Progress | None = None,
) -> MotionGraphs:
    """Build the graphs whose compression is closest to ``params.compression``.

    Returns the graphs of the best thresholds found; their ``params`` hold those
    thresholds and the target, ``meta["search_evals"]`` the number of builds.
    ``progress`` (``sim.motion.build.Progress``) counts the region builds of every
    trial build, with no total until the search ends.
    """
    from sim.motion.build import build_from_inputs, build_params_with

    target = params.compression
    if target is None:
        raise InputError("a target compression is needed to search thresholds", param="compression")
    closest: list[MotionGraphs] = []  # only the closest build so far
    done: list[float] = []  # compression of every trial build so far
    n_regions = len(inputs.regions)

    def step(k: int, n: int, region: str) -> None:
        if progress is not None and k < n:  # a trial's own end is not the search's
            last = f", last {done[-1]:.4f}" if done else ""
            note = f"build {len(done) + 1} (target {target:g}{last}): {region}"
            progress(len(done) * n_regions + k, None, note)

    def evaluate(x: float) -> float:
        g = build_from_inputs(inputs, build_params_with(params, x), progress=step)
        c = g.compression()
        done.append(c)
        if not closest or abs(c - target) < abs(closest[0].compression() - target):
            closest[:] = [g]
        return c

    _, _, evals = search_scale(evaluate, target, initial_scale(inputs), tol)
    graphs = closest[0]
    graphs.params = replace(graphs.params, compression=target)
    graphs.meta["search_evals"] = evals
    if progress is not None:
        total = evals * n_regions
        progress(total, total, f"compression {graphs.compression():.4f}")
    return graphs
