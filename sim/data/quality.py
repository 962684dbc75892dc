"""Quality report of a motion database (``crowdface db check``), before graphs are built.

Per sequence: frames, frames dropped and why (recordings, ``sim.data.recording``), the
head-motion residual after rigid alignment (RMS of the ``RIGID`` landmarks about the
first frame, IOD: what a 2D similarity could not remove, mostly out-of-plane turns),
the apex displacement per region (mean landmark distance, last frame from first, IOD),
whether the AU prototypes agree with the label (tracks with AU columns) and the
warnings. Per label: the spread (mean and standard deviation over sequences) of the
apex displacement per region, where a label's samples disagree with each other.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.data.faceframe import RIGID, align, iod
from sim.data.sequence import MotionDB
from sim.motion.regions import DEFAULT_REGIONS


def sequence_measures(frames: np.ndarray) -> tuple[float, dict[str, float]]:
    """(head-motion residual, apex displacement per region) of one (T, 68, 2) sequence, IOD."""
    ref = frames[0].astype(np.float64)
    scale = iod(ref)
    aligned = align(frames, ref)
    rigid = list(RIGID)
    residual = np.sqrt(((aligned[:, rigid] - ref[rigid]) ** 2).sum(-1).mean()) / scale
    moved = np.linalg.norm(aligned[-1] - ref, axis=-1) / scale
    regions = {name: float(moved[list(idx)].mean()) for name, idx in DEFAULT_REGIONS.items()}
    return float(residual), regions


def check_db(db: MotionDB) -> dict[str, Any]:
    """The report as a JSON-ready dict (see the module docstring)."""
    notes = db.meta.get("recording", {})
    rows = []
    for seq in db.sequences:
        if seq.reversed:
            continue
        residual, apex = sequence_measures(seq.frames)
        note = notes.get(seq.source, {})
        proto = note.get("prototype")
        rows.append(
            {
                "source": seq.source,
                "label": seq.label,
                "subject": seq.subject,
                "frames": seq.n_frames,
                "dropped": note.get("dropped", {}),
                "head_residual_iod": round(residual, 4),
                "apex_iod": {k: round(v, 4) for k, v in apex.items()},
                "prototype": proto,
                "agrees": None if proto is None else proto == seq.label,
                "warnings": note.get("warnings", []),
            }
        )
    labels: dict[str, Any] = {}
    for label in sorted({r["label"] for r in rows}):
        mine = [r for r in rows if r["label"] == label]
        table = np.array([[r["apex_iod"][k] for k in DEFAULT_REGIONS] for r in mine])
        agree = [r["agrees"] for r in mine if r["agrees"] is not None]
        labels[label] = {
            "sequences": len(mine),
            "apex_mean_iod": dict(
                zip(DEFAULT_REGIONS, np.round(table.mean(0), 4).tolist(), strict=True)
            ),
            "apex_std_iod": dict(
                zip(DEFAULT_REGIONS, np.round(table.std(0), 4).tolist(), strict=True)
            ),
            "agreement": None if not agree else round(sum(agree) / len(agree), 3),
        }
    return {
        "spec": db.meta.get("spec", ""),
        "sequences": rows,
        "labels": labels,
        "dropped_rows": dict(db.meta.get("dropped_rows", {})),
        "skipped": dict(db.meta.get("skipped", {})),
        "warnings": dict(db.meta.get("warnings", {})),
    }


def format_report(report: dict[str, Any]) -> str:
    """A readable table of ``check_db``."""
    regions = list(DEFAULT_REGIONS)
    head = f"{'sequence':<40} {'label':<10} {'frames':>6} {'head':>6} " + " ".join(
        f"{r[:7]:>7}" for r in regions
    )
    lines = [f"database   {report['spec']}", "", head]
    for r in report["sequences"]:
        mark = {True: "", False: f"  (AUs say {r['prototype']})", None: ""}[r["agrees"]]
        dropped = ", ".join(f"{n} {k}" for k, n in r["dropped"].items())
        lines.append(
            f"{_short(r['source']):<40} {r['label']:<10} {r['frames']:>6} "
            f"{r['head_residual_iod']:>6.3f} "
            + " ".join(f"{r['apex_iod'][k]:>7.3f}" for k in regions)
            + mark
            + (f"  dropped {dropped}" if dropped else "")
        )
        lines += [f"    warning: {w}" for w in r["warnings"]]
    lines += ["", "per label: apex displacement mean +- std (IOD)"]
    for label, s in report["labels"].items():
        agree = "" if s["agreement"] is None else f", AU agreement {s['agreement']:.0%}"
        lines.append(
            f"{label:<10} {s['sequences']:>3} seq  "
            + "  ".join(
                f"{k} {s['apex_mean_iod'][k]:.3f}+-{s['apex_std_iod'][k]:.3f}" for k in regions
            )
            + agree
        )
    for key, what in (
        ("dropped_rows", "dropped"),
        ("skipped", "skipped"),
        ("warnings", "warnings"),
    ):
        if report[key]:
            lines.append(f"{what:<10} " + ", ".join(f"{n} {k}" for k, n in report[key].items()))
    return "\n".join(lines)


def _short(source: str) -> str:
    return source if len(source) <= 40 else "..." + source[-37:]
