"""Idle life of a face: blinks, small rigid head motion, saccade-like eye motion.

Columnar, one row per character; every random draw comes from the one generator
handed in, in row order, so the same seed gives the same life. Head motion is a 2D
similarity per character, ``(roll rad, log scale, tx px, ty px)``, kept apart from
the expression so exports can carry it as pose columns.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sim.data.labels import LABELS
from sim.face.lazy import MadeOnRead


@dataclass(frozen=True, slots=True)
class LifeConfig:
    """What a scene's ``life:`` section sets (rates per minute, times in seconds)."""

    blink: bool = True
    blink_rate: float = 17.0  # blinks per minute, per-character rates spread around it
    blink_duration: float = 0.2
    head: bool = True
    head_amplitude: float = 1.0  # 1 = a person standing and listening
    eyes: bool = True
    saccade_interval: float = 0.9  # mean fixation, seconds
    timing: bool = True
    latency: float = 0.18  # median reaction latency, seconds
    latency_per_metre: float = 0.06  # more for each metre from the stimulus source
    warp: float = 0.2  # spread of per-character playback speed (0.2 = +-20 %)
    amplitude: bool = True  # expression strength follows mood intensity
    wobble: float = 0.1  # a held expression's strength varies by up to +-10 % (0 = steady)


#: The expression strength wobbles at k / WOBBLE_PERIOD_S Hz, k a per-character
#: integer: every frequency repeats within the period, so the phase is exact in
#: float32 at any clock time (the clock is reduced modulo the period first).
WOBBLE_PERIOD_S = 64.0
WOBBLE_HZ = (0.25, 0.6)
WOBBLE_STREAM = 0xB0B  # spawn key of the wobble's own generator


def _substream(rng: np.random.Generator, key: int) -> np.random.Generator:
    """A generator derived from ``rng``'s seed and ``key``: neither advances ``rng``
    nor counts as one of its spawned children (``Generator.spawn`` would move every
    later child, such as the synthesiser's)."""
    ss = rng.bit_generator.seed_seq
    child = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, key))
    return np.random.Generator(type(rng.bit_generator)(child))


#: Head pose that goes with an expression at full amplitude: label -> (roll rad,
#: log scale, tx, ty), translations in face heights (y down: + is a nod down).
HEAD_WITH: dict[str, tuple[float, float, float, float]] = {
    "happiness": (0.035, 0.0, 0.0, -0.006),
    "sadness": (0.0, -0.012, 0.0, 0.035),  # head down
    "surprise": (0.0, 0.018, 0.0, -0.03),  # head back
    "fear": (0.0, -0.015, 0.0, -0.012),  # pulled back and in
    "anger": (0.0, 0.008, 0.0, 0.015),  # chin down, forward
    "disgust": (-0.03, -0.006, -0.012, 0.0),  # turned away
    "contempt": (0.045, 0.0, 0.01, -0.01),  # tilted, chin up
}
_HEAD_TABLE = np.array([HEAD_WITH.get(lab, (0.0, 0.0, 0.0, 0.0)) for lab in LABELS], np.float32)
_ZERO_THEN_HEAD = np.vstack([np.zeros((1, 4), np.float32), _HEAD_TABLE])  # [label + 1]
_HEAD_COLS = np.ascontiguousarray(_ZERO_THEN_HEAD.T)  # (4, 1 + labels): an axis a row


class LifeTable:
    """Per-character life parameters and state (``ComposeSystem`` is the one writer;
    readers of ``head`` call ``settle`` first: the tick leaves it unwritten).

    Parameters
    ----------
    n : characters.
    config : the scene's settings.
    rng : the world's generator (draws the per-character parameters now).
    face_height : ndarray, shape (n,), or a function that returns it
        Each character's neutral face height in pixels (head translations scale by it);
        a function is called when ``height`` is first read (the neutrals are made then).
    arousal : ndarray, shape (E,)
        Weight of each emotion in speeding up blinks (fear, surprise, anger: 1).
    """

    NAME: ClassVar[str] = "life"

    height = MadeOnRead(lambda t: np.asarray(t._height_of(), np.float32))

    def __init__(
        self,
        n: int,
        config: LifeConfig,
        rng: np.random.Generator,
        face_height: np.ndarray | Callable[[], np.ndarray],
        arousal: np.ndarray,
    ) -> None:
        c = config
        self.config = c
        self.arousal = np.asarray(arousal, np.float32)
        if callable(face_height):  # made when the head is first read
            self._height_of = face_height
        else:
            self.height = np.asarray(face_height, np.float32)
        # per-character constants, drawn in one fixed order
        self.blink_rate = np.clip(c.blink_rate * np.exp(rng.normal(0, 0.3, n)), 0.5, 60)
        self.blink_len = np.clip(c.blink_duration * rng.uniform(0.8, 1.25, n), 0.1, 0.4)
        bound = np.array([np.deg2rad(1.4), 0.008, 0.008, 0.006]) * c.head_amplitude
        self.head_amp = uniform32(rng, 0.3, 1.0, n, bound[:, None] / 2)
        self.head_freq = uniform32(rng, 0.04, 0.25, n)  # Hz
        self.head_phase = uniform32(rng, 0, 2 * np.pi, n)
        self.gain = rng.uniform(0.78, 1.22, n).astype(np.float32)  # expressiveness
        self.latency = (c.latency * np.exp(rng.normal(0, 0.5, n))).astype(np.float32)
        self.rate = (1.0 + c.warp * rng.uniform(-1, 1, n)).astype(np.float32)  # time warp
        # state
        self.blink_start = rng.uniform(0, 60 / self.blink_rate).astype(np.float64)
        self.next_saccade = rng.exponential(c.saccade_interval, n)
        # held expressions are not frozen: their strength drifts slowly per character
        # (drawn from a stream of its own, so the world's draws and the behaviour
        # they decide stay as they were without it)
        own = _substream(rng, WOBBLE_STREAM)
        lo, hi = (round(f * WOBBLE_PERIOD_S) for f in WOBBLE_HZ)
        cycles = own.integers(lo, hi + 1, n).astype(np.float32)
        self.wobble_omega = cycles * np.float32(2 * np.pi / WOBBLE_PERIOD_S)  # rad/s
        self.wobble_phase = own.uniform(0, 2 * np.pi, n).astype(np.float32)
        self.gaze = np.zeros((n, 2), np.float32)
        # (n, 4), stored axis-major ((4, n) C order): the step eases an axis at a time
        self.head_expr = np.zeros((4, n), np.float32).T
        self.blink = np.zeros(n, np.float32)
        self.head = np.zeros((n, 4), np.float32)
        self._scratch: _LifeBuffers | None = None  # made at the first step
        self._head_at: float | None = None  # time of the step whose head is not written
        self._denormals_checked_s: int | None = None  # see step

    def wobble(self, t: float, out: np.ndarray) -> np.ndarray:
        """Write the expression strength factors ``1 + w sin(omega t + phase)`` at time
        ``t`` into ``out`` (n,) float32 (no temporaries) and return it."""
        np.multiply(self.wobble_omega, np.float32(t % WOBBLE_PERIOD_S), out=out)
        out += self.wobble_phase
        np.sin(out, out=out)
        out *= np.float32(self.config.wobble)
        out += np.float32(1.0)
        return out

    def _buffers(self) -> _LifeBuffers:
        if self._scratch is None:
            self._scratch = _LifeBuffers(len(self.blink))
        return self._scratch

    def step(
        self,
        t: float,
        dt: float,
        rng: np.random.Generator,
        mood: np.ndarray,
        label: np.ndarray | None,
        strength: np.ndarray,
        *,
        head_row: np.ndarray | Callable[[slice, np.ndarray], np.ndarray] | None = None,
    ) -> None:
        """Advance to time ``t``: writes ``blink`` (n,), ``gaze`` (n, 2) and what ``head``
        (n, 4) is made of; ``settle`` writes ``head`` itself, where it is read.

        Parameters
        ----------
        mood : ndarray, shape (n, E)
        label : ndarray, shape (n,)
            ``LABELS`` index of the expression shown (-1: none).
        strength : ndarray, shape (n,)
            Its amplitude (how far the head goes with it).
        head_row : ndarray, shape (n,), intp, or callable, optional
            ``label + 1`` (0: none), if the caller has it; ``label`` is then not read.
            A callable ``head_row(part, out)`` writes the rows of the faces ``part`` (a
            slice) into ``out`` (intp) and returns it: made a block at a time, where the
            block's easing reads them (no (n,) array written and read back from memory).
        """
        c = self.config
        if c.blink:
            self._blinks(t, rng, mood)
        if c.eyes:
            # faces whose saccade may fall due before the window's end: next_saccade
            # changes only here, so the others cannot be due (nonzero(next <= t))
            # (the window keeps its rows' times packed: no gather a tick)
            win = self._buffers().eyes
            soon = win.rows(t, self.next_saccade, np.less_equal)
            at = np.flatnonzero(win.times <= t)
            due = soon[at]
            if len(due):
                g = rng.normal(0.0, _GAZE_SD, (len(due), 2))
                _put_pairs(self.gaze, due, np.clip(g, _GAZE_LO, _GAZE_HI))
                fix = rng.lognormal(np.log(c.saccade_interval * 0.8), 0.5, len(due))
                self.next_saccade[due] = win.times[at] = t + np.clip(fix, 0.15, 4.0)
        if c.head:
            buf = self._buffers()
            ease = np.float32(1 - np.exp(-dt / 0.45))
            # head_expr eases towards the head pose of the expression shown (0: none),
            # axis by axis on its (4, n) storage (contiguous rows: a per-face factor
            # scales an axis in one SIMD pass, where (n, 4) rows took a strided pass
            # per axis), a block of faces at a time so the block stays in cache
            expr_t = self.head_expr.T  # (4, n) C-contiguous
            for s in range(0, len(strength), _HEAD_BLOCK):
                e = s + _HEAD_BLOCK
                # label -1 (no expression shown) takes row 0, the zero row; intp
                # indices and mode="clip" (all in range) take numpy's fast path (6x
                # the checked int16 one)
                # (a block's rows and scales in block-sized buffers, reused: hot in cache)
                size = min(e, len(strength)) - s
                if head_row is None:
                    row = np.add(label[s:e], 1, out=buf.row[:size])
                elif callable(head_row):
                    row = head_row(slice(s, e), buf.row[:size])
                else:
                    row = head_row[s:e]
                scale = np.multiply(strength[s:e], c.head_amplitude, out=buf.scale[:size])
                target = buf.target[: len(row)]
                for j in range(4):
                    np.take(_HEAD_COLS[j], row, out=target, mode="clip")
                    target *= scale
                    expr = expr_t[j, s:e]
                    target -= expr
                    target *= ease
                    expr += target
            # a face idle for ~40 s eases into float32 denormals, which make every later
            # pass over its block ~3x slower; once a simulated second they become 0
            # (what they round to in any pose: no visible or positional change)
            second = math.floor(t)
            if second != self._denormals_checked_s:
                self._denormals_checked_s = second
                for s in range(0, len(strength), _HEAD_BLOCK):
                    block = expr_t[:, s : s + _HEAD_BLOCK]
                    np.putmask(block, np.abs(block) < _FLOAT32_TINY, np.float32(0.0))
            # the head itself (a sine per face and axis: most of life's cost) is written
            # when read; it is a pure function of t and head_expr
            self._head_at = float(t)

    def settle(self) -> None:
        """Write ``head`` (n, 4) for the last ``step``'s time, if not yet written."""
        settle_head(self)

    def _blinks(self, t: float, rng: np.random.Generator, mood: np.ndarray) -> None:
        # u = (t - blink_start) / blink_len is > 0 (shut or done) only where
        # blink_start < t; faces whose blink starts after the window's end read 0
        # until then (written 0 when the window opens), so only the window's rows,
        # sorted as nonzero gives them, are computed: the same values and draws
        # (the window keeps its rows' start times and lengths packed)
        win = self._buffers().blinks
        fresh = win.stale(t)
        soon = win.rows(t, self.blink_start, np.less)
        if fresh:
            self.blink[:] = 0.0
            win.lens = self.blink_len[soon]
        u = np.subtract(t, win.times)
        u /= win.lens
        # only the shut rows and those whose blink just ended are written: a row of
        # the window reads 0 before its blink starts (a blink's start moves on only
        # when it ends, and its end writes 0)
        shut = np.flatnonzero((u > 0) & (u < 1))
        # float64 as computed, cast where stored
        self.blink[soon[shut]] = np.sin(np.pi * u[shut]) ** 0.6
        at = np.flatnonzero(u >= 1)
        done = soon[at]
        if len(done):
            self.blink[done] = 0.0
            # arousal (fear, surprise, anger) raises the rate by up to 60 %
            # (mood's (k, E) rows by take: 3.5 us for 950 rows, fancy indexing 12 us)
            speed = 1.0 + 0.6 * np.clip(mood.take(done, axis=0) @ self.arousal, 0.0, 1.0)
            mean = 60.0 / (self.blink_rate[done] * speed)
            gap = rng.gamma(3.0, mean / 3.0)
            start = self.blink_start[done] + (win.lens[at] + np.maximum(gap, 0.25))
            self.blink_start[done] = win.times[at] = start


#: Faces per block of ``uniform32``'s float64 draws (4 MB: no 64 MB temporaries).
_DRAW_BLOCK = 65536


def uniform32(
    rng: np.random.Generator, low: float, high: float, n: int, factor: np.ndarray | None = None
) -> np.ndarray:
    """``(rng.uniform(low, high, (n, 4, 2)) * factor).astype(float32)``, block by block.

    The same bits and the same draws (``uniform`` is ``low + (high - low) * random()``
    per value, in order), through one reused float64 block instead of (n, 4, 2)
    temporaries; ``factor`` (4, 2) float64 or None.
    """
    out = np.empty((n, 4, 2), np.float32)
    buf = np.empty((min(n, _DRAW_BLOCK), 4, 2))
    span = high - low
    for a in range(0, n, _DRAW_BLOCK):
        b = buf[: min(_DRAW_BLOCK, n - a)]
        rng.random(out=b)
        b *= span
        b += low
        if factor is not None:
            b *= factor
        out[a : a + len(b)] = b
    return out


def settle_head(life: LifeTable) -> None:
    """``LifeTable.settle``: touches only the head columns (attributes, no methods)."""
    t = life._head_at
    if t is None:
        return
    life._head_at = None
    # in place through reused buffers (no fresh (n, 4, 2) temporaries a tick);
    # the same float32 operations, in the same order, as written out plainly:
    # head = (sum(amp * sin(2 pi freq t + phase)) + head_expr) * (1, 1, height, height)
    wave = life._scratch.wave  # (n, 4, 2); made by the step that set _head_at
    head = life.head
    np.multiply(2 * np.pi, life.head_freq, out=wave)
    wave *= t
    wave += life.head_phase
    np.sin(wave, out=wave)
    wave *= life.head_amp
    np.add(wave[..., 0], wave[..., 1], out=head)  # sum(-1): numpy's is slow on 2
    head += life.head_expr
    height = life.height
    head[:, 2] *= height
    head[:, 3] *= height


_GAZE_SD = np.array([0.022, 0.008])  # x, y (interocular distances)
_GAZE_LO, _GAZE_HI = np.array([-0.05, -0.02]), np.array([0.05, 0.02])


def _put_pairs(table: np.ndarray, rows: np.ndarray, values: np.ndarray) -> None:
    """``table[rows] = values`` for an (n, 2) float32 ``table``: each pair one
    complex64 item (fancy assignment of short rows is several times slower)."""
    if not table.flags.c_contiguous:
        table[rows] = values
        return
    pairs = np.ascontiguousarray(values, np.float32).view(np.complex64).reshape(-1)
    table.view(np.complex64).reshape(-1)[rows] = pairs


#: Faces per block of the head's easing (32768 faces: 128 kB an axis).
_HEAD_BLOCK = 32768
_FLOAT32_TINY = np.float32(np.finfo(np.float32).tiny)  # the smallest normal float32

#: Seconds a ``_Window`` of upcoming blinks or saccades looks ahead (its rows are
#: found in one pass over the crowd, then only they are checked each tick).
WINDOW_S = 0.25


class _Window:
    """The rows whose next event (a blink's start, a saccade) is at or before the end
    of a short window of time: a superset of the rows any tick in it can touch, found
    once per window. Only the step moves the event times, and a row it moves stays in
    the window; a clock that goes back or jumps past the window opens a new one."""

    def __init__(self) -> None:
        self.end = -np.inf
        self.last = np.inf
        self._rows = np.zeros(0, np.int64)
        self.times = np.zeros(0)  # (k,) the event times of the rows, kept by the caller
        self.lens = np.zeros(0)  # (k,) blinks: their lengths

    def stale(self, t: float) -> bool:
        """Whether time ``t`` needs a new window."""
        return not (self.last <= t <= self.end)

    def rows(self, t: float, when: np.ndarray, before) -> np.ndarray:
        """(k,) sorted rows with ``before(when, end)`` (``np.less`` / ``np.less_equal``)
        for a window holding ``t``."""
        if self.stale(t):
            self.end = t + WINDOW_S
            self._rows = np.flatnonzero(before(when, self.end))
            self.times = when[self._rows]
        self.last = t
        return self._rows


class _LifeBuffers:
    """Scratch arrays ``LifeTable.step`` reuses every tick (not columns: no state
    beyond the windows, which a new step can always rebuild)."""

    def __init__(self, n: int) -> None:
        self.wave = np.empty((n, 4, 2), np.float32)
        self.target = np.empty(min(n, _HEAD_BLOCK), np.float32)
        self.scale = np.empty(n, np.float32)
        self.row = np.empty(n, np.intp)
        self.blinks = _Window()
        self.eyes = _Window()


def arousal_weights(emotions: tuple[str, ...]) -> np.ndarray:
    """Which emotions speed up blinking: (E,) ones for fear, surprise, anger."""
    return np.array([e in ("fear", "surprise", "anger") for e in emotions], np.float32)


def blink_count(closure: np.ndarray) -> np.ndarray:
    """Blinks started in closure tracks (T, n) -> (n,): rising edges above 0.5."""
    shut = closure > 0.5
    return (shut[1:] & ~shut[:-1]).sum(0) + shut[0]
