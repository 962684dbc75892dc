"""Bounds on what crowdface reads, so hostile or broken input fails fast and clearly.

Each limit is far above what a real scene or tracker file needs (the README lists
them); going over one is an ``InputError`` naming the file and the limit.
"""

from __future__ import annotations

#: A scene or mind map YAML file (the shipped plaza is 5 KB; loading is ~6 s per MiB).
MAX_YAML_BYTES = 1 * 2**20
#: A YAML mapping of track files to labels (one short line per file).
MAX_LABEL_MAP_BYTES = 16 * 2**20
#: Nesting of YAML mappings and lists (a scene needs about 6).
MAX_YAML_DEPTH = 32
#: Characters in one scene: named characters plus every crowd's count.
MAX_CHARACTERS = 1_000_000
#: Scripted events in one scene, and mind maps.
MAX_EVENTS = 100_000
MAX_MINDMAPS = 10_000
#: Simulation ticks of one run (duration x tick rate), and the tick rate.
MAX_TICKS = 10_000_000
MAX_TICK_RATE = 1000.0
#: One tracker CSV file, in bytes and in data rows (1M rows of OpenFace 2 is ~1.1 GB).
MAX_CSV_BYTES = 4 * 2**30
MAX_CSV_ROWS = 5_000_000
#: Uncompressed arrays of one native npz database.
MAX_NPZ_BYTES = 8 * 2**30
#: Clip variants kept per request for faces that ask together (``face.burst_variants``).
MAX_BURST_VARIANTS = 4096
#: Per-region lags (``face.region_lag``, seconds; ``face.lag_patterns``).
MAX_REGION_LAG = 1.0
MAX_LAG_PATTERNS = 256
