"""The mood model, eq. 2-4 of the paper, vectorised over many characters.

Every function takes (N, E) arrays (N characters, E emotions; a single (E,) row works
too) and per-row parameters of shape (N,) or (N, 1), or scalars. Results have the
dtype of the first array argument when it is floating (float32 pools stay float32),
else float64. ``out=`` may be any of the inputs, for in-place updates of a pool.

- eq. 2: ``Stimulus = (1 - lambda) ActionEmot + lambda Affect[target, source]``
- eq. 3: ``PTraits = (Personality + BGContext) / 2``
- eq. 4, ``form="paper"`` (as printed):
  ``mood = |(1 - beta) mood - beta (alpha Stimulus + (1 - alpha) PTraits)|``
- eq. 4, ``form="blend"`` (default):
  ``mood = clip((1 - beta) mood + beta (alpha Stimulus + (1 - alpha) PTraits), 0, 1)``

As printed, eq. 4 subtracts the new input from the kept mood, so a strong stimulus
*towards* an emotion the character already feels strongly lowers that emotion (mood
0.9, stimulus 1, traits 1, alpha = beta = 0.5: 0.45 - 0.5 = -0.05 -> 0.05). ``blend``
is the convex combination the text describes in words: it moves the mood towards the
stimulus and the traits and stays in [0, 1] by construction (the clip only guards
against inputs outside [0, 1]).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.behaviour.mindmap import FORMS

ArrayLike = Any


def _dtype(a: np.ndarray) -> np.dtype:
    return a.dtype if np.issubdtype(a.dtype, np.floating) else np.dtype(np.float64)


def _param(value: ArrayLike, name: str, shape: tuple[int, ...], dtype: np.dtype) -> Any:
    """A scalar, or per-row values shaped (N, 1) to broadcast over (N, E); checked in [0, 1]."""
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim == 0:
        v = float(arr)
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{name} must be in [0, 1], got {v}")
        return dtype.type(v)
    if len(shape) != 2:
        raise ValueError(f"{name}: expected a scalar for arrays of shape {shape}, got {arr.shape}")
    n = shape[0]
    if arr.shape not in ((n,), (n, 1)):
        raise ValueError(
            f"{name}: expected a scalar or shape ({n},) / ({n}, 1) for arrays of shape "
            f"{shape}, got shape {arr.shape}"
        )
    if not np.all((arr >= 0.0) & (arr <= 1.0)):
        raise ValueError(f"{name} must be in [0, 1] for every row")
    return arr.reshape(n, 1)


def _check(name: str, arr: np.ndarray, shape: tuple[int, ...]) -> None:
    try:
        ok = np.broadcast_shapes(arr.shape, shape) == shape
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"{name}: expected shape {shape} (or broadcastable), got {arr.shape}")


def stimulus_vector(
    action_emot: ArrayLike,
    affect: ArrayLike | None = None,
    lam: ArrayLike = 0.3,
    *,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. 2: the stimulus a target perceives.

    Parameters
    ----------
    action_emot : array_like, shape (N, E) or (E,)
        The stimulus' weights on the emotions (from the mind map), in [0, 1].
    affect : array_like, shape (N, E) or (E,), optional
        The target's affection towards the source, per emotion; zero when absent.
    lam : float or array_like, shape (N,) or (N, 1)
        Weight of affection against the action's emotion, in [0, 1].
    out : ndarray, optional
        Where to write the result (may be ``action_emot``).

    Returns
    -------
    ndarray, shape of ``action_emot`` (broadcast with ``affect``)
    """
    a = np.asarray(action_emot)
    dt = _dtype(a)
    shape = a.shape if affect is None else np.broadcast_shapes(a.shape, np.shape(affect))
    lam = _param(lam, "lam", shape, dt)
    if affect is None:
        return np.multiply(a, 1 - lam, out=out, dtype=dt, casting="same_kind")
    aff = np.multiply(affect, lam, dtype=dt)  # computed before ``out`` may overwrite inputs
    res = np.multiply(a, 1 - lam, out=out, dtype=dt, casting="same_kind")
    res += aff
    return res


def ptraits(
    personality: ArrayLike, context: ArrayLike | None = None, *, out: np.ndarray | None = None
) -> np.ndarray:
    """Eq. 3: personality traits ``(Personality + BGContext) / 2``.

    Parameters
    ----------
    personality : array_like, shape (N, E) or (E,)
    context : array_like, shape (N, E) or (E,), optional
        The background context the character stands in; zero when absent.

    Returns
    -------
    ndarray, shape of ``personality`` (broadcast with ``context``)
    """
    p = np.asarray(personality)
    dt = _dtype(p)
    if context is None:
        return np.multiply(p, 0.5, out=out, dtype=dt, casting="same_kind")
    res = np.add(p, context, out=out, dtype=dt, casting="same_kind")
    res *= 0.5
    return res


def update_mood(
    mood: ArrayLike,
    stimulus: ArrayLike,
    ptraits: ArrayLike,
    *,
    alpha: ArrayLike = 0.5,
    beta: ArrayLike = 0.5,
    form: str = "blend",
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. 4: the mood after a stimulus.

    Parameters
    ----------
    mood : array_like, shape (N, E) or (E,)
        Current moods, in [0, 1].
    stimulus : array_like, broadcastable to ``mood``
        Eq. 2 stimuli, in [0, 1].
    ptraits : array_like, broadcastable to ``mood``
        Eq. 3 traits, in [0, 1].
    alpha, beta : float or array_like, shape (N,) or (N, 1)
        ``alpha`` weighs the stimulus against the traits, ``beta`` the new input
        against the current mood; both in [0, 1].
    form : {"blend", "paper"}
        ``blend`` (default): convex combination clipped to [0, 1]; ``paper``: the
        absolute difference as printed (see the module docstring).
    out : ndarray, optional
        Where to write the result; ``out=mood`` updates a pool in place.

    Returns
    -------
    ndarray, shape of ``mood``
    """
    if form not in FORMS:
        raise ValueError(f"form: expected one of {', '.join(FORMS)}, got {form!r}")
    m = np.asarray(mood)
    dt = _dtype(m)
    s = np.asarray(stimulus)
    p = np.asarray(ptraits)
    _check("stimulus", s, m.shape)
    _check("ptraits", p, m.shape)
    a = _param(alpha, "alpha", m.shape, dt)
    b = _param(beta, "beta", m.shape, dt)
    if out is not None and any(np.may_share_memory(out, x) for x in (s, p)):
        # ``out`` aliases an input read after ``out`` is written: go through a copy.
        np.copyto(out, update_mood(m, s, p, alpha=a, beta=b, form=form), casting="same_kind")
        return out
    # One scratch array, no other temporaries (this runs on whole crowd pools).
    tmp = np.empty(m.shape, dtype=dt)
    np.multiply(s, b * a, out=tmp)
    res = np.multiply(m, 1 - b, out=out, dtype=dt, casting="same_kind")
    sign = np.add if form == "blend" else np.subtract
    sign(res, tmp, out=res)
    np.multiply(p, b * (1 - a), out=tmp)
    sign(res, tmp, out=res)
    if form == "blend":
        np.clip(res, 0, 1, out=res)
    else:
        np.abs(res, out=res)
    return res


def mood_after_stimuli(
    mood: np.ndarray,
    action_emot: np.ndarray,
    affect: np.ndarray,
    lam: np.ndarray,
    personality: np.ndarray,
    context: np.ndarray,
    *,
    alpha: float,
    beta: float,
    form: str,
) -> np.ndarray:
    """Eq. 2-4 at once for k receivers of one mind map: ``update_mood(mood,
    stimulus_vector(action_emot, affect, lam), ptraits(personality, context))``, bit for
    bit, without the argument checks (the stimulus system's hot path; its inputs come
    from the tables and the checked mind map).

    Parameters
    ----------
    mood, action_emot, affect, personality, context : ndarray, shape (k, E), float32
    lam : ndarray, shape (k,), float32
        Eq. 2's lambda per receiver (0 where the stimulus has no source).
    alpha, beta : float
        The mind map's, in [0, 1].
    form : {"blend", "paper"}

    Returns
    -------
    ndarray, shape (k, E), float32, fresh
    """
    dt = mood.dtype
    lam = lam.reshape(-1, 1)
    stim = np.multiply(action_emot, 1 - lam, dtype=dt)  # eq. 2
    stim += np.multiply(affect, lam, dtype=dt)
    pt = np.add(personality, context, dtype=dt)  # eq. 3
    pt *= 0.5
    a, b = dt.type(alpha), dt.type(beta)
    sign = np.add if form == "blend" else np.subtract  # eq. 4
    stim *= b * a
    res = np.multiply(mood, 1 - b, dtype=dt)
    sign(res, stim, out=res)
    pt *= b * (1 - a)
    sign(res, pt, out=res)
    if form == "blend":
        np.clip(res, 0, 1, out=res)
    else:
        np.abs(res, out=res)
    return res
