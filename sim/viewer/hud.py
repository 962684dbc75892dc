"""The window's overlay panels: status line, selected-face readout, help, messages.

Functions take a ``TextOverlay`` and plain values (no world, no glfw); the caller
flushes the overlay once per frame (one draw call).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sim.viewer.palette import emotion_colors

HELP = """\
crowdface view - controls
drag            pan (any mouse button)
scroll          zoom at the cursor
click           select a face
1-9, 0          send stimulus N to the selected face
shift+1-9, 0    stimulus 11-20
W               world stimulus at the cursor
Tab             next world stimulus
[ ]             world stimulus radius
space           pause / resume
.               one tick (pauses)
+ -             simulation speed
R               reload the scene (camera kept)
F               fit the crowd in view
M               mind map panel of the selected face (H there: its keys)
H               this help
Esc, Q          quit"""

WHITE = (0.93, 0.94, 0.96, 1.0)
DIM = (0.62, 0.64, 0.68, 1.0)
RED = (1.0, 0.42, 0.38, 1.0)
PANEL = (0.0, 0.0, 0.0, 0.62)
_TRACK = (0.25, 0.26, 0.3, 1.0)
#: Glyph advance and line height at the overlay's scale 2, pixels.
CHAR_PX, LINE_PX = 12, 20
#: Height of the status strip along the top, pixels.
STATUS_PX = 28


def status(o, vp: tuple[int, int], text: str) -> None:
    """A dark strip along the top with ``text``."""
    o.box(0, 0, vp[0], STATUS_PX, PANEL)
    o.text(text, 10, 8, DIM)


def readout(
    o,
    vp: tuple[int, int],
    name: str,
    action: str | None,
    mood: np.ndarray,
    emotions: Sequence[str],
) -> None:
    """Top-right panel: the selected face's name, current action and one bar per emotion.

    Parameters
    ----------
    mood : array_like, shape (E,)
        Mood intensities in [0, 1] (clipped for the bars).
    """
    width, x = 300, vp[0] - 310
    o.box(x - 8, 30, width + 4, 64 + LINE_PX * len(emotions), PANEL)
    o.text(str(name)[:24], x, 38, WHITE)
    o.text(f"action: {action or 'idle'}"[:24], x, 60, DIM)
    colors = emotion_colors(emotions)
    for k, (e, c) in enumerate(zip(emotions, colors, strict=True)):
        y = 86 + LINE_PX * k
        v = float(np.clip(mood[k], 0.0, 1.0))
        o.text(e[:10], x, y, DIM)
        o.box(x + 128, y + 2, 150, 12, _TRACK)
        o.box(x + 128, y + 2, 150 * v, 12, (*map(float, c), 1.0))


def help_panels(o, stimuli: Sequence[str], world_stimulus: str | None, radius: float) -> None:
    """The controls, and the scene's stimuli with their keys, side by side."""
    keys = [f"{'shift+' if k >= 10 else ''}{(k + 1) % 10}  {n}" for k, n in enumerate(stimuli[:20])]
    listing = "stimuli (keys):\n" + ("\n".join(keys) or "(none)")
    listing += f"\n\nW: {world_stimulus or '(none)'}\nradius {radius:.2f}"
    x = 10
    for text in (HELP, listing):
        lines = text.split("\n")
        w = max(len(s) for s in lines) * CHAR_PX + 24
        o.box(x, 30, w, len(lines) * LINE_PX + 16, PANEL)
        o.text(text, x + 12, 38, WHITE)
        x += w + 8


def messages(o, vp: tuple[int, int], error: str | None, flash: str | None) -> None:
    """Bottom lines: an error (red, full width) and a short message above it."""
    y = vp[1] - 30
    if error:
        o.box(0, y - 6, vp[0], 30, PANEL)
        o.text(error[: max(vp[0] // CHAR_PX - 2, 10)], 10, y, RED)
        y -= 30
    if flash:
        o.box(0, y - 6, len(flash) * CHAR_PX + 20, 30, PANEL)
        o.text(flash, 10, y, WHITE)
