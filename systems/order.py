"""The order of the tick, written down once (esper runs higher priorities first).

Always pass these to ``esper.add_processor(p, priority=PRIORITY[name])``: esper
overwrites a ``priority`` class attribute.
"""

from __future__ import annotations

#: step name -> esper priority, in tick order (DESIGN.md, "Data flow").
PRIORITY: dict[str, int] = {
    "events": 80,
    "perception": 70,
    "stimulus": 60,
    "decay": 50,
    "synthesis": 40,
    "idle": 30,
    "bake_schedule": 25,  # bakes only: reads this tick's starts and idle writes
    "playback": 20,
    "compose": 15,
    "face": 15,
    "recorder": 10,
    "bake_keyframes": 5,  # bakes only: moods and keyframes once the tick is done
}
