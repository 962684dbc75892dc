"""EMFACS emotion prototypes: which action units make which expression.

The one table crowdface labels expressions with (segmentation of recordings, label
agreement in ``crowdface db check``, apex checks of given clips). Each prototype is a
tuple of AU *groups*; a group is satisfied by any one of its AUs (``(5, 7)``: AU5 or
AU7), and an expression's score is the mean of its groups' strongest activation, so a
half-made expression (AU12 without AU6) scores half.

Source: the EMFACS prototypes (Friesen & Ekman 1983, EMFACS-7) as summarised in
Lucey et al. 2010, "The Extended Cohn-Kanade Dataset (CK+)", Table 2, and in the
FACS Investigator's Guide (Ekman, Friesen & Hager 2002, Table 10-1); contempt is the
unilateral lip-corner tightener / puller (Matsumoto & Ekman 2004). Per-file AU columns
are not lateralised, so contempt is scored from AU12/AU14 times the measured asymmetry
of the lip corners (``UNILATERAL``).
"""

from __future__ import annotations

#: label -> AU groups (any AU of a group counts).
PROTOTYPES: dict[str, tuple[tuple[int, ...], ...]] = {
    "happiness": ((6,), (12,)),
    "sadness": ((1,), (4,), (15,)),
    "surprise": ((1,), (2,), (5,), (26,)),
    "fear": ((1,), (2,), (4,), (5,), (20,), (26,)),
    "anger": ((4,), (5, 7), (23,)),
    "disgust": ((9, 10), (15,)),
    "contempt": ((12, 14),),
}
#: Prototypes whose AUs act on one side of the face only.
UNILATERAL: frozenset[str] = frozenset({"contempt"})
#: Every AU a prototype uses.
PROTOTYPE_AUS: tuple[int, ...] = tuple(
    sorted({au for groups in PROTOTYPES.values() for g in groups for au in g})
)
