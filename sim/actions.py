"""Every performing action of a scene's mind maps, by integer code."""

from __future__ import annotations

import numpy as np

from sim.behaviour.mindmap import MindMap
from sim.data.labels import LABELS


class ActionTable:
    """Every performing action of a scene's mind maps, by integer code.

    Parameters
    ----------
    mindmaps : mind maps in ``PlacementTable.mindmap_id`` order.
    emotions : the scene's emotions (E).

    Attributes
    ----------
    names : action name by code.
    code : per mind map, action name -> code.
    labels : (A,) int16 expression label (into ``LABELS``) by code.
    then : (A,) int32 code of the action's ``then:`` successor, -1 when none.
    representative : (M, E) int32 representative action code per mind map and emotion.
    """

    def __init__(self, mindmaps: list[MindMap], emotions: tuple[str, ...]) -> None:
        self.names: list[str] = []
        labels: list[int] = []
        self.code: list[dict[str, int]] = []
        self.representative = np.full((len(mindmaps), len(emotions)), -1, np.int32)
        for mid, mm in enumerate(mindmaps):
            codes = {}
            for name, action in mm.actions.items():
                codes[name] = len(self.names)
                self.names.append(name)
                labels.append(LABELS.index(action.label))
            self.code.append(codes)
            for emotion, name in mm.representative.items():
                if emotion in emotions and name in codes:
                    self.representative[mid, emotions.index(emotion)] = codes[name]
        self.labels = np.array(labels, np.int16)
        self.then = np.full(len(self.names), -1, np.int32)
        for mid, mm in enumerate(mindmaps):
            for name, action in mm.actions.items():
                if action.then is not None:
                    self.then[self.code[mid][name]] = self.code[mid][action.then]
