"""Expression labels and the CK+ emotion codes."""

from __future__ import annotations

NEUTRAL = "neutral"
#: The seven CK+ emotions, in CK+ code order (codes 1..7).
EMOTIONS: tuple[str, ...] = (
    "anger",
    "contempt",
    "disgust",
    "fear",
    "happiness",
    "sadness",
    "surprise",
)
#: Every label a sequence may carry.
LABELS: tuple[str, ...] = (NEUTRAL, *EMOTIONS)
#: CK+ ``Emotion/*_emotion.txt`` code -> label.
CKPLUS_CODES: dict[int, str] = {0: NEUTRAL, **{i + 1: e for i, e in enumerate(EMOTIONS)}}
CKPLUS_CODE_OF: dict[str, int] = {v: k for k, v in CKPLUS_CODES.items()}
#: Common aliases found in other tools' outputs (py-feat: Happy, Sad, ...).
ALIASES: dict[str, str] = {
    "happy": "happiness",
    "sad": "sadness",
    "angry": "anger",
    "surprised": "surprise",
    "afraid": "fear",
    "disgusted": "disgust",
    "contemptuous": "contempt",
}


def normalise_label(name: str) -> str | None:
    """Return the canonical label for ``name`` (case-insensitive, aliases allowed), or None."""
    key = name.strip().lower()
    if key in LABELS:
        return key
    return ALIASES.get(key)
