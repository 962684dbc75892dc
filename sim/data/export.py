"""Write a ``MotionDB`` as a CK+ folder or as the native npz file, atomically.

Both writers build the output beside its final name and swap it in only when complete
(the npz file through ``sim.atomic``, the CK+ folder through ``sim.staged``, one atomic
exchange): an interrupted export leaves the previous output whole under the final name,
or the new one, never a mix or nothing.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from pathlib import Path

from sim.atomic import atomic_path
from sim.data.ckplus import EMOTION_SUFFIX, LANDMARK_SUFFIX
from sim.data.labels import CKPLUS_CODE_OF
from sim.data.npzdb import save_npz
from sim.data.sequence import MotionDB
from sim.errors import DatabaseError
from sim.staged import staged_folder

FORMATS = ("ckplus", "npz")
#: File name used when ``--out`` for npz is a folder.
NPZ_NAME = "motiondb.npz"
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def export_db(
    db: MotionDB,
    fmt: str,
    out: str | Path,
    progress: Callable[[Iterable], Iterable] | None = None,
) -> Path:
    """Write ``db`` in ``fmt`` (``ckplus`` or ``npz``) to ``out``; return what was written.

    ``ckplus``: ``out`` is the folder (``out/Landmarks``, ``out/Emotion``). ``npz``:
    ``out`` is the file when it ends in ``.npz``, else a folder that gets ``motiondb.npz``.
    """
    if fmt == "ckplus":
        return export_ckplus(db, out, progress)
    if fmt == "npz":
        return export_npz(db, out)
    raise DatabaseError(f"unknown export format {fmt!r} (expected one of {', '.join(FORMATS)})")


def export_npz(db: MotionDB, out: str | Path) -> Path:
    """Write the native npz file (see ``sim.data.npzdb``) through a temporary file."""
    out = Path(out).expanduser()
    target = out if out.suffix.lower() == ".npz" else out / NPZ_NAME
    if target.is_dir():
        raise DatabaseError("output is a folder, expected an .npz file name", str(target))
    with atomic_path(target) as tmp, open(tmp, "wb") as fh:
        save_npz(db, fh)  # a file object: numpy does not append ".npz" to the temp name
    return target


def export_ckplus(
    db: MotionDB, out: str | Path, progress: Callable[[Iterable], Iterable] | None = None
) -> Path:
    """Write ``db`` in the CK+ layout under the folder ``out``.

    Subjects become ``Landmarks/<subject>/<NNN>/`` (sequences numbered per subject from
    001, in database order); frame ``k`` (1-based) is
    ``<subject>_<NNN>_<kkkkkkkk>_landmarks.txt`` with CK+'s ``%16.7e`` numbers; the
    label goes into ``Emotion/...`` on the last frame. Reversed copies have no CK+ form.
    An existing ``out`` is replaced only if it is a CK+ folder (or empty).
    """
    out = Path(out).expanduser()
    if any(s.reversed for s in db.sequences):
        raise DatabaseError(
            "the CK+ layout cannot mark reversed copies: export the database before "
            "preparation, or use --format npz",
            str(out),
        )
    if out.exists() and not out.is_dir():
        raise DatabaseError("expected a folder for the CK+ layout, found a file", str(out))
    if out.exists() and not _replaceable_ckplus(out):
        raise DatabaseError(
            "refusing to replace a folder that is not a CK+ export (no Landmarks/ inside)",
            str(out),
        )
    seqs = progress(db.sequences) if progress is not None else db.sequences
    with staged_folder(out, _replaceable_ckplus) as tmp:
        numbers: dict[str, int] = {}
        for seq in seqs:
            subject = _UNSAFE.sub("_", seq.subject) or "S"
            numbers[subject] = numbers.get(subject, 0) + 1
            name = f"{numbers[subject]:03d}"
            lm_dir = tmp / "Landmarks" / subject / name
            lm_dir.mkdir(parents=True)
            for k, frame in enumerate(seq.frames, start=1):
                text = "".join(f"{x:16.7e}{y:16.7e}\n" for x, y in frame.tolist())
                (lm_dir / f"{subject}_{name}_{k:08d}{LANDMARK_SUFFIX}").write_text(text)
            em_dir = tmp / "Emotion" / subject / name
            em_dir.mkdir(parents=True)
            code = float(CKPLUS_CODE_OF[seq.label])
            (em_dir / f"{subject}_{name}_{seq.n_frames:08d}{EMOTION_SUFFIX}").write_text(
                f"{code:16.7e}\n"
            )
    return out


def _replaceable_ckplus(path: Path) -> bool:
    if not path.is_dir():
        return False
    entries = {p.name for p in path.iterdir()}
    return not entries or "Landmarks" in entries
