"""glTF 2.0 binary (.glb): a face mesh per character with ARKit-52 morph targets.

Each character is a node with its own mesh: the 68-point face in its own neutral
(Delaunay-triangulated, the eye and inner-mouth openings left open), metres, y up,
facing +z. Its 52 morph targets are the ARKit shapes (named in ``mesh.extras.
targetNames``, which Blender and three.js read as shape-key names), so any ARKit rig
convention applies; each target is its AU's field from the solver's basis
(``sim.rig.basis``) at weight 1, so ``neutral + sum(weight * target)`` redraws the
solved face. Shapes the basis has no AU for are zero targets. One animation per
character drives its node's ``weights`` (linear, at the take's times).

Morph targets are per ARKit shape, not per AU: rigs (Blender shape keys, Unreal
MetaHumans, Unity) name their face shapes after ARKit, so the file drops into them.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from sim.atomic import atomic_path
from sim.errors import InputError
from sim.rig import basis as rb
from sim.rig.arkit import ARKIT_52, TABLE
from sim.rig.take import FaceTake

#: Assumed outer-eye-corner distance of a face, metres (the mesh's scale).
IOD_M = 0.09
#: Landmark groups left open in the mesh: the eyes and the inner mouth.
HOLES = (tuple(range(36, 42)), tuple(range(42, 48)), tuple(range(60, 68)))
FLOAT, USHORT = 5126, 5123
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def triangles(neutral: np.ndarray) -> np.ndarray:
    """Triangles (F, 3) of the face, counter-clockwise seen from the front (y up)."""
    from scipy.spatial import Delaunay

    pts = np.asarray(neutral, dtype=np.float64) * [1.0, -1.0]  # y up
    tri = Delaunay(pts).simplices
    keep = ~np.array([any(set(t) <= set(h) for h in HOLES) for t in tri.tolist()])
    tri = tri[keep]
    a, b, c = (pts[tri[:, k]] for k in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    tri[cross < 0] = tri[cross < 0][:, [0, 2, 1]]
    return tri.astype(np.uint16)


def shape_targets(neutral: np.ndarray) -> np.ndarray:
    """Per ARKit shape, the landmark displacement at weight 1: (52, 68, 2), neutral frame.

    Shape ``s`` is driven by columns ``k`` with gains ``TABLE[k, s]``; its target is
    ``sum_k B_k / sum_k gain_k``, so equal column weights ``w`` give weight ``w``-scaled
    fields back (``B_k / gain`` for the shapes of one column).
    """
    b = rb.au_basis(neutral).reshape(rb.K, -1)  # (K, 136)
    gains = TABLE.sum(axis=0)  # (52,)
    out = (TABLE > 0).T.astype(np.float64) @ b / np.where(gains > 0, gains, 1.0)[:, None]
    return out.reshape(len(ARKIT_52), 68, 2)


class _Buffer:
    """The BIN chunk being assembled, with its bufferViews and accessors."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, kind: str, target: int | None, minmax: bool) -> int:
        comp = USHORT if array.dtype == np.uint16 else FLOAT
        raw = np.ascontiguousarray(array).tobytes()
        while len(self.data) % 4:
            self.data.append(0)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.data.extend(raw)
        self.views.append(view)
        count = array.shape[0] if kind != "SCALAR" or array.ndim == 1 else array.size
        acc = {
            "bufferView": len(self.views) - 1,
            "componentType": comp,
            "count": int(count),
            "type": kind,
        }
        if minmax:
            flat = array.reshape(int(count), -1)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _to_3d(points: np.ndarray, origin: np.ndarray, metres_per_unit: float) -> np.ndarray:
    """(…, 68, 2) image-like points -> (…, 68, 3) float32 metres, y up, z 0."""
    p = (np.asarray(points, dtype=np.float64) - origin) * metres_per_unit
    out = np.zeros(p.shape[:-1] + (3,), dtype=np.float32)
    out[..., 0] = p[..., 0]
    out[..., 1] = -p[..., 1]
    return out


#: Largest .glb written (a GLB's length field is 32-bit; importers choke well before).
MAX_GLB_BYTES = 1 << 30


def glb_size(takes: list[FaceTake]) -> int:
    """About how many bytes ``glb_bytes(takes)`` takes (targets and weights dominate)."""
    per = 68 * 12 * (1 + len(ARKIT_52)) + 600  # positions, targets, indices
    return sum(per + t.n_frames * 4 * (1 + len(ARKIT_52)) for t in takes) + 4000 * len(takes)


def glb_bytes(takes: list[FaceTake], spacing: float = 0.25) -> bytes:
    """The .glb file of ``takes`` (one node, mesh and animation each), as bytes."""
    if glb_size(takes) > MAX_GLB_BYTES:
        raise InputError(
            f"a glTF of {len(takes)} characters would take about {glb_size(takes) / 2**30:.1f} "
            f"GiB (limit {MAX_GLB_BYTES / 2**30:.0f} GiB); export fewer frames (--stride) or "
            "use --export livelink / aus",
            "--export gltf",
        )
    buf = _Buffer()
    nodes, meshes, animations = [], [], []
    for i, take in enumerate(takes):
        neutral = np.asarray(take.neutral, dtype=np.float64)
        iod = float(np.linalg.norm(neutral[45] - neutral[36]))
        scale = IOD_M / iod if iod > 0 else 1.0
        origin = neutral.mean(axis=0)
        pos = buf.add(_to_3d(neutral, origin, scale), "VEC3", ARRAY_BUFFER, True)
        idx = buf.add(triangles(neutral).reshape(-1), "SCALAR", ELEMENT_ARRAY_BUFFER, False)
        deltas = _to_3d(shape_targets(neutral), 0.0, scale)  # (52, 68, 3)
        targets = [{"POSITION": buf.add(d, "VEC3", ARRAY_BUFFER, True)} for d in deltas]
        meshes.append(
            {
                "name": take.name,
                "primitives": [
                    {"attributes": {"POSITION": pos}, "indices": idx, "targets": targets}
                ],
                "weights": [0.0] * len(ARKIT_52),
                "extras": {"targetNames": list(ARKIT_52)},
            }
        )
        nodes.append({"name": take.name, "mesh": i, "translation": [i * spacing, 0.0, 0.0]})
        times = np.asarray(take.times, dtype=np.float32)
        if len(times) >= 1:
            inp = buf.add(times, "SCALAR", None, True)
            out = buf.add(take.arkit().astype(np.float32).reshape(-1), "SCALAR", None, False)
            animations.append(
                {
                    "name": take.name,
                    "samplers": [{"input": inp, "output": out, "interpolation": "LINEAR"}],
                    "channels": [{"sampler": 0, "target": {"node": i, "path": "weights"}}],
                }
            )
    while len(buf.data) % 4:
        buf.data.append(0)
    doc = {
        "asset": {"version": "2.0", "generator": "crowdface"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "animations": animations,
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.data)}],
    }
    if not animations:
        del doc["animations"]
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(buf.data)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(js), b"JSON"),
            js,
            struct.pack("<I4s", len(buf.data), b"BIN\x00"),
            bytes(buf.data),
        ]
    )


def write_glb(path: str | Path, takes: list[FaceTake]) -> Path:
    """Write ``takes`` as one .glb, atomically (the old file stays on error)."""
    data = glb_bytes(takes)
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return path
