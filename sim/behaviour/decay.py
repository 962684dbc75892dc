"""Mood decay: from the mood a stimulus left back to the personality, over a duration.

With ``u = clip(elapsed / duration, 0, 1)`` and a curve fraction ``f(u)`` (``f(0) = 0``,
``f(1) = 1``) the mood is ``(1 - f) start + f target`` (exactly ``start`` at ``u = 0``
and exactly ``target`` at ``u = 1``). The curves:

- ``linear``: ``f(u) = u`` (midpoint 0.5)
- ``quadratic``: ``f(u) = u**2``: the feeling lingers, then fades (midpoint 0.25)
- ``sigmoid``: the logistic ``s(u) = 1 / (1 + exp(-k (u - 1/2)))``, ``k = 10``,
  normalised ``f(u) = (s(u) - s(0)) / (s(1) - s(0))`` so it meets 0 and 1 exactly
  (midpoint 0.5): slow start, fast middle, slow settling.

A zero duration means the mood is back at the target at once. A new stimulus restarts
the decay from the current mood (``DecayPool.restart``; the crowd's ``DecaySystem``
runs on this pool). Every ``hint_interval``
seconds of a running decay the representative action of the dominant emotion is due
as a hint (``hints_due``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sim.behaviour.columns import put_rows
from sim.behaviour.mindmap import CURVES

#: Steepness of the sigmoid curve (before normalisation).
SIGMOID_K = 10.0
#: Running rows stepped at once: their (CHUNK, E) temporaries fit a core's cache.
CHUNK = 4096


def curve_codes(curve: str | Sequence[str] | np.ndarray, n: int | None = None) -> np.ndarray:
    """Integer codes (index into ``CURVES``) from a name, names, or codes; shape (n,) or ()."""
    if isinstance(curve, str):
        if curve not in CURVES:
            raise ValueError(f"curve: expected one of {', '.join(CURVES)}, got {curve!r}")
        code = np.int8(CURVES.index(curve))
        return code if n is None else np.full(n, code, dtype=np.int8)
    arr = np.asarray(curve)
    if arr.dtype.kind in "US":
        bad = sorted(set(arr.ravel().tolist()) - set(CURVES))
        if bad:
            raise ValueError(f"curve: expected one of {', '.join(CURVES)}, got {bad[0]!r}")
        names = np.array(CURVES)
        order = np.argsort(names)  # searchsorted needs sorted names; CURVES need not be
        arr = order[np.searchsorted(names[order], arr)].astype(np.int8)
    if arr.dtype.kind not in "iu" or (arr.size and (arr.min() < 0 or arr.max() >= len(CURVES))):
        raise ValueError(f"curve codes must be integers in [0, {len(CURVES)}), got {arr!r}")
    return arr.astype(np.int8, copy=False)


def _sigmoid(u: np.ndarray) -> np.ndarray:
    s = 1.0 / (1.0 + np.exp(-SIGMOID_K * (u - 0.5)))
    lo = 1.0 / (1.0 + np.exp(SIGMOID_K * 0.5))
    hi = 1.0 / (1.0 + np.exp(-SIGMOID_K * 0.5))
    return (s - lo) / (hi - lo)


def decay_fraction(u: Any, curve: str | Sequence[str] | np.ndarray) -> np.ndarray:
    """The curve fraction ``f(u)`` (see the module docstring).

    Parameters
    ----------
    u : array_like, shape (N,) or ()
        Progress in [0, 1] (clipped).
    curve : str, or array_like of names or codes, shape (N,)

    Returns
    -------
    ndarray, float64, shape of ``u`` (broadcast with ``curve``)
    """
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    codes = curve_codes(curve)
    if codes.ndim == 0:
        name = CURVES[int(codes)]
        if name == "linear":
            return u.copy()
        if name == "quadratic":
            return u * u
        return _sigmoid(u)
    u, codes = np.broadcast_arrays(u, codes)
    f = u.copy()
    quad = codes == CURVES.index("quadratic")
    f[quad] = u[quad] ** 2
    sig = codes == CURVES.index("sigmoid")
    f[sig] = _sigmoid(u[sig])
    return f


def decay_mood(
    start: Any,
    target: Any,
    elapsed: Any,
    duration: Any,
    curve: str | Sequence[str] | np.ndarray,
    *,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The decaying mood ``elapsed`` seconds after decay started.

    Parameters
    ----------
    start : array_like, shape (N, E) or (E,)
        The mood when the decay (re)started.
    target : array_like, broadcastable to ``start``
        Where the mood decays to: the personality.
    elapsed : array_like, shape (N,) or ()
        Seconds since the decay started.
    duration : float or array_like, shape (N,)
        Seconds the decay takes (>= 0; 0 means at once).
    curve : str, or array_like of names or codes, shape (N,)
    out : ndarray, optional
        Where to write the result (may be ``start``).

    Returns
    -------
    ndarray, shape of ``start``, dtype of ``start`` when floating
    """
    s = np.asarray(start)
    dt = s.dtype if np.issubdtype(s.dtype, np.floating) else np.dtype(np.float64)
    elapsed = np.asarray(elapsed, dtype=np.float64)
    duration = np.asarray(duration, dtype=np.float64)
    if np.any(duration < 0) or np.any(elapsed < 0):
        raise ValueError("elapsed and duration must be >= 0")
    rows = s.shape[:-1]
    for name, arr in (("elapsed", elapsed), ("duration", duration)):
        if arr.shape not in ((), rows):
            raise ValueError(f"{name}: expected shape {rows} or a scalar, got {arr.shape}")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # tiny durations
        u = np.where(duration > 0, elapsed / np.where(duration > 0, duration, 1.0), 1.0)
    f = decay_fraction(u, curve).astype(dt)[..., None]
    towards = np.multiply(target, f, dtype=dt)  # before ``out`` may overwrite an input
    res = np.multiply(s, 1 - f, out=out, dtype=dt, casting="same_kind")
    res += towards
    return res


def hints_due(prev: Any, now: Any, duration: Any, interval: Any) -> np.ndarray:
    """Which decays crossed a multiple of ``interval`` in (prev, now], before the end.

    Parameters
    ----------
    prev, now : array_like, shape (N,)
        Elapsed decay seconds before and after this step.
    duration : float or array_like, shape (N,)
    interval : float or array_like, shape (N,)
        Seconds between hints; ``inf`` (or nan) means no hints.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    prev = np.asarray(prev, dtype=np.float64)
    now = np.asarray(now, dtype=np.float64)
    interval = np.asarray(interval, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok = np.isfinite(interval) & (interval > 0)
        safe = np.where(ok, interval, 1.0)
        crossed = np.floor(now / safe) > np.floor(prev / safe)
    return ok & crossed & (now < np.asarray(duration, dtype=np.float64))


class DecayPool:
    """Columnar decay state of N characters (one row each).

    ``restart(rows, mood)`` starts (or restarts) the decay of ``rows`` from their
    current mood; ``advance(dt, mood, target)`` moves every running decay on by
    ``dt`` seconds, writes the decayed moods into ``mood`` and returns the rows due a
    representative hint. A decay that reaches its duration stops, exactly at the target.

    While every row shares one step table (one set of parameters, restarts with lag 0
    or ``dt``, the same ``dt`` each step), each running row keeps its step number
    (``_Running``): a step is an integer increment and table look-ups, with no float
    time arithmetic and no check; ``elapsed`` is brought up to date when read.

    Attributes
    ----------
    start : ndarray, shape (N, E)
        Mood when each decay (re)started.
    elapsed, duration, hint_interval : ndarray, shape (N,), float64
        Seconds (``elapsed`` is negative during a restart's ``lag``; ``hint_interval``
        only counts where ``hints``).
    hints : ndarray, shape (N,), bool
        Rows whose decay plays representative hints.
    curve : ndarray, shape (N,), int8
        Codes into ``CURVES``.
    active : ndarray, shape (N,), bool
        Rows whose mood is decaying.
    """

    def __init__(self, n: int, n_emotions: int, dtype: Any = np.float32) -> None:
        self.start = np.zeros((n, n_emotions), dtype=dtype)
        self._elapsed = np.zeros(n)
        self.duration = np.full(n, 5.0)
        self.hint_interval = np.zeros(n)
        self.hints = np.zeros(n, dtype=bool)
        self.curve = np.full(n, CURVES.index("sigmoid"), dtype=np.int8)
        self.active = np.zeros(n, dtype=bool)
        self._steps: dict[float, _Steps | None] = {}  # by dt; None: parameters vary by row
        self._running: _Running | None = None  # the running rows on one step table

    @property
    def elapsed(self) -> np.ndarray:
        """Seconds since each decay started, shape (N,), float64 (see the class)."""
        if self._running is not None:
            self._running.sync(self._elapsed, self.active)
        return self._elapsed

    def _leave_running(self) -> None:
        """Back to the whole-pool path (``elapsed`` written for every running row)."""
        if self._running is not None:
            self._running.sync(self._elapsed, self.active)
            self._running = None

    def configure(
        self,
        rows: Any,
        *,
        duration: Any,
        curve: str | Sequence[str] | np.ndarray,
        hint_interval: Any = None,
    ) -> None:
        """Set decay parameters of ``rows`` (e.g. from their mind map's ``MoodParams``).

        ``rows`` is anything that indexes an (N,) array (indices, a mask, a slice);
        ``duration`` and ``hint_interval`` are seconds, scalars or one per row
        (``hint_interval`` None: no hints).
        """
        self._leave_running()  # its table holds the old parameters
        self.duration[rows] = duration
        self.curve[rows] = curve_codes(curve)
        self.hints[rows] = hint_interval is not None
        self.hint_interval[rows] = 0.0 if hint_interval is None else hint_interval
        self._steps = {}  # the step tables (``_steps_for``) hold the old parameters

    def restart(self, rows: Any, mood: np.ndarray, *, lag: float = 0.0) -> None:
        """Start the decay of ``rows`` afresh from ``mood[rows]`` (after a stimulus).

        ``lag`` (seconds, >= 0) is how long the mood stays at ``mood[rows]`` before it
        starts to fade: the crowd's world restarts a decay in the tick it then also
        advances, and passes ``lag=dt`` so that tick keeps the mood the stimulus left.
        Hints count from the end of the lag.
        """
        if not lag >= 0.0:
            raise ValueError(f"lag must be >= 0, got {lag!r}")
        run = self._running
        if run is not None and not run.takes(lag):
            self._leave_running()
            run = None
        if isinstance(rows, np.ndarray) and rows.dtype.kind in "iu" and rows.ndim == 1:
            put_rows(self.start, rows, mood.take(rows, axis=0).astype(self.start.dtype, copy=False))
        else:
            self.start[rows] = mood[rows]
        if run is None:
            self._elapsed[rows] = -float(lag)
        else:  # the step says it (``elapsed`` is written when read)
            run.restart(rows, lag)
        self.active[rows] = True

    def advance(self, dt: float, mood: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Advance running decays by ``dt`` s; write ``mood``; return rows due a hint.

        Parameters
        ----------
        dt : float
        mood : ndarray, shape (N, E)
            The mood pool, written in place for decaying rows.
        target : ndarray, shape (N, E)
            The personality pool.

        Returns
        -------
        ndarray of int64
            Row indices, ascending, whose hint interval elapsed during this step.
        """
        run = self._running
        if run is not None:
            if run.dt == dt:
                return run.advance(self.start, mood, target, self.active, self._elapsed)
            self._leave_running()
        active = self.active
        rows = active.nonzero()[0]
        if rows.size == 0:
            return rows
        # Gathers by ``take`` (row fancy-indexing of (N, E) is several times slower);
        # rows at rest are not touched at all.
        prev = self._elapsed.take(rows)
        now = prev + dt
        self._elapsed[rows] = now
        steps = self._steps_for(dt)
        if steps is not None:
            # every row on the table's steps (checked: the raw elapsed time before
            # this step is the table's, so the time after it is too): the fraction,
            # hint and end are looked up, not computed
            k = now * (1.0 / dt)
            k += 0.5
            k = k.astype(np.intp)
            np.minimum(k, len(steps.prev) - 1, out=k)  # (np.clip's wrapper costs more)
            np.maximum(k, 0, out=k)
            if (steps.prev.take(k) == prev).all():
                frac = steps.frac.take(k, axis=0)
                res = np.subtract(1, frac)  # 1 - f, as the table's would be
                res *= self.start.take(rows, axis=0)
                towards = target.take(rows, axis=0).astype(res.dtype, copy=False)
                towards *= frac
                res += towards
                put_rows(mood, rows, res)
                end = steps.end.take(k)
                active[rows[end]] = False
                # from now on only the running rows are stepped (each on the table)
                left = ~end
                self._running = _Running(steps, dt, rows[left], k[left], len(active))
                return rows[steps.due.take(k)]
        np.maximum(prev, 0.0, out=prev)  # still in a restart's lag
        np.maximum(now, 0.0, out=now)
        dur = self.duration.take(rows)
        curve = self.curve.take(rows)
        if not (curve != curve[0]).any():  # one curve (one mind map): the scalar
            curve = curve[:1].reshape(())  # branch, same values, no masks
        res = self._decayed(rows, now, dur, curve, target)
        if self.hints.any():
            due = hints_due(prev, now, dur, self.hint_interval.take(rows))
            due &= self.hints.take(rows)
        else:
            due = np.zeros(now.shape, bool)
        put_rows(mood, rows, res)
        active[rows[now >= dur]] = False
        return rows[due]

    def _steps_for(self, dt: float) -> _Steps | None:
        """The step table of ``dt`` when every row has the same parameters (one mind
        map), else None. Made once per dt and ``configure``."""
        if dt in self._steps:
            return self._steps[dt]
        steps = None
        n = len(self.duration)
        cols = (self.duration, self.curve, self.hints, self.hint_interval)
        if n and dt > 0 and all((c == c[0]).all() for c in cols):
            dur, curve, hints, interval = (c[0] for c in cols)
            steps = _Steps.make(
                float(dt),
                float(dur),
                int(curve),
                bool(hints),
                float(interval),
                self.start.dtype,
                self.start.shape[1],
            )
        self._steps[dt] = steps
        return steps

    def _decayed(
        self,
        rows: np.ndarray,
        now: np.ndarray,
        dur: np.ndarray,
        curve: np.ndarray,
        target: np.ndarray,
    ) -> np.ndarray:
        """``decay_mood(start[rows], target[rows], now, dur, curve)``, bit for bit, with
        the rows gathered by ``take`` and no other (k, E) temporary."""
        dt = self.start.dtype
        if dur.size and dur.min() > 0:
            u = now / dur
        else:
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                u = np.where(dur > 0, now / np.where(dur > 0, dur, 1.0), 1.0)
        # one fraction per element, flat: broadcasting (k, 1) over (k, E) runs an
        # inner loop of E elements per row
        f = np.repeat(decay_fraction(u, curve).astype(dt), self.start.shape[1])
        res = self.start.take(rows, axis=0)
        flat = res.reshape(-1)
        flat *= 1 - f
        towards = target.take(rows, axis=0).astype(dt, copy=False).reshape(-1)
        towards *= f
        flat += towards
        return res


class _Steps:
    """What a decay with one set of parameters does at each step ``k`` of ``dt``.

    Every row restarted with ``lag`` 0 or ``dt`` and advanced by ``dt`` has, after
    step ``k`` of its decay, the raw elapsed time ``now[k]`` (the same float64 sums
    for every row), so its fraction, hint and end are the table's at ``k``: computed
    here once, by the same functions ``advance`` calls otherwise, so bit for bit the
    same. ``prev[k]`` is the raw elapsed time before step ``k`` (``-dt`` at ``k = 0``,
    a restart's lag); ``advance`` uses the table only where it holds for every row.

    Attributes
    ----------
    prev : ndarray, shape (K,), float64
    frac : ndarray, shape (K, E)
        The curve fraction ``f`` in the pool's dtype, per element (``1 - f`` is one
        subtraction from a gathered block, cheaper than a second gather).
    due, end : ndarray, shape (K,), bool
        A hint is due at step ``k``; the decay is over after it.
    after : ndarray, shape (K + 1,), float64
        The raw elapsed time after step ``k - 1`` (``-dt`` at 0: a lagged restart).
    event : ndarray, shape (K,), uint8
        ``due`` + 2 ``end``: one gather tells whether anything happens at a step.
    """

    def __init__(self, prev, frac, due, end, after) -> None:
        self.prev, self.frac, self.due, self.end = prev, frac, due, end
        self.after = after
        self.event = due.astype(np.uint8) + 2 * end.astype(np.uint8)

    @classmethod
    def make(
        cls,
        dt: float,
        duration: float,
        curve: int,
        hints: bool,
        interval: float,
        dtype: np.dtype,
        n_emotions: int,
    ) -> _Steps:
        now = [0.0]  # -dt + dt: the raw time after a lagged restart's first step
        while now[-1] < duration:  # the decay ends at the first step reaching it
            now.append(now[-1] + dt)
        now_a = np.array(now)
        prev = np.r_[-dt, now_a[:-1]]
        p, t = np.maximum(prev, 0.0), np.maximum(now_a, 0.0)
        dur = np.full(len(t), duration)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            u = np.where(dur > 0, t / np.where(dur > 0, dur, 1.0), 1.0)
        f = decay_fraction(u, np.int8(curve).reshape(())).astype(dtype)
        frac = np.repeat(f[:, None], n_emotions, axis=1)
        due = hints_due(p, t, dur, np.full(len(t), interval)) if hints else np.zeros(len(t), bool)
        return cls(prev, frac, due, t >= dur, np.r_[-dt, now_a])


class _Running:
    """The running decays of a pool on one step table (``_Steps`` of ``dt``).

    ``steps`` counts this set's steps; a running row's decay is at step
    ``steps - began[row]`` after them (-1: restarted with lag ``dt``, not stepped yet;
    0 after a restart with lag 0); rows at rest hold stale values. A step looks the
    fraction, hint and end up in the table at that step, as ``DecayPool.advance``'s
    table path does after its check, so the bits are the same; nothing per row is
    written but the moods. The rows are gathered in ascending order
    (``active.nonzero()``), which keeps the (N, E) gathers and the scatter of the moods
    close to sequential.
    """

    def __init__(self, steps: _Steps, dt: float, rows: np.ndarray, k: np.ndarray, n: int) -> None:
        self.table, self.dt = steps, dt
        self.steps = 0
        # int32 halves the bytes a step gathers (100k rows: 400 kB less per tick);
        # step counts stay far below 2**31 (two years of ticks at 30 per second)
        self.began = np.zeros(n, np.int32)
        self.began[rows] = -k
        # no running row began before: while the oldest can't be at the last step yet,
        # no decay ends (a restart only moves a row's start later)
        self.oldest = -int(k.max()) if len(k) else 0
        self.stale = False  # the pool's ``elapsed`` lags behind the steps

    def takes(self, lag: float) -> bool:
        """Whether a restart with ``lag`` stays on the table (lag 0 needs a step 1)."""
        return lag == self.dt or (lag == 0.0 and len(self.table.prev) > 1)

    def restart(self, rows: Any, lag: float) -> None:
        """Rows restarted with ``lag`` (one ``takes``): at step -1 or 0."""
        self.began[rows] = self.steps + (1 if lag == self.dt else 0)
        self.stale = True

    def sync(self, elapsed: np.ndarray, active: np.ndarray) -> None:
        """Write the raw elapsed time of every running row into ``elapsed`` (N,)."""
        if self.stale:
            rows = active.nonzero()[0]
            k = self.steps - self.began.take(rows)
            elapsed[rows] = self.table.after.take(k + 1)
            self.stale = False

    def advance(
        self,
        start: np.ndarray,
        mood: np.ndarray,
        target: np.ndarray,
        active: np.ndarray,
        elapsed: np.ndarray,
    ) -> np.ndarray:
        """One step of every running row: ``mood`` written, ended rows out of
        ``active`` (their ``elapsed`` written); the rows due a hint, ascending."""
        rows = active.nonzero()[0]
        if not len(rows):
            return rows
        steps = self.table
        self.steps += 1
        k = self.began.take(rows)
        np.subtract(self.steps, k, out=k)  # each row's step
        self.stale = True
        n, cast = len(rows), target.dtype != start.dtype
        # (about CHUNK, E) temporaries stay in the core's cache; chunks of equal size
        # (no short last one: each chunk is a dozen numpy calls)
        size = -(-n // max(1, (n + CHUNK // 2) // CHUNK))
        for lo in range(0, n, size):
            r, kk = (rows, k) if n <= size else (rows[lo : lo + size], k[lo : lo + size])
            frac = steps.frac.take(kk, axis=0)
            res = np.subtract(1, frac)  # 1 - f in the pool's dtype, as make's was
            res *= start.take(r, axis=0)
            towards = target.take(r, axis=0)
            if cast:
                towards = towards.astype(res.dtype)
            towards *= frac
            res += towards
            put_rows(mood, r, res)
        event = steps.event.take(k)
        hit = event.nonzero()[0]
        last = len(steps.prev) - 1  # the step a decay ends at
        if not len(hit) or self.steps - self.oldest < last:  # only hints, if anything
            return rows.take(hit)
        what = event.take(hit)
        gone = hit[what >= 2]
        if len(gone):
            done = rows.take(gone)
            active[done] = False
            elapsed[done] = steps.after.take(k.take(gone) + 1)
            self.oldest = self.steps - last + 1  # every row left is past this step
        return rows.take(hit[(what & 1) != 0])
