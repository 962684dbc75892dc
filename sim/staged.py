"""Whole-output atomicity: a command's output folder appears all at once or not at all.

``staged_folder(target)`` yields an empty sibling folder ``.NAME.stage-PID-XXXX``; the
command writes everything there. On success the stage is swapped in for ``target``
with one atomic ``renameat2(RENAME_EXCHANGE)`` (Linux): at every instant ``target`` is
either the whole previous output or the whole new one. The previous output, now under
the stage's name, is then deleted. On error the stage is deleted and ``target`` is
untouched. Where the kernel or filesystem cannot exchange (not Linux, some network
filesystems) the old folder is renamed aside into ``.NAME.old-PID-XXXX/`` first and the
stage renamed in; a kill between those two renames leaves no ``target`` for a moment,
and the next ``staged_folder`` (or ``recover``) renames the old folder back.

Stages and old folders of processes that no longer run (killed runs) are removed the
next time anything stages into the same ``target``. ``StagedFolder`` is the form for a
command that must fail before its long work (``run`` makes it before simulating) and
adds files from several places (exports, bakes): write into ``.path``, then ``commit()``.

``CROWDFACE_KILL_AT=POINT`` makes the process SIGKILL itself at POINT (``staged``:
all files written, before the swap; ``swapped``: after the swap, before the old output
is deleted; ``aside``: fallback path, old folder moved aside, new not yet in). It exists
for the kill tests, which cannot hit a window of microseconds by timing alone.
"""

from __future__ import annotations

import ctypes
import errno
import os
import re
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from sim.atomic import current_umask

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _kill_point(name: str) -> None:
    if os.environ.get("CROWDFACE_KILL_AT") == name:
        os.kill(os.getpid(), signal.SIGKILL)


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap ``a`` and ``b``; False where the system cannot."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False  # not glibc >= 2.28 (or not Linux)
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _pattern(target: Path) -> re.Pattern[str]:
    return re.compile(rf"^\.{re.escape(target.name)}\.(stage|old)-(\d+)-[^/]*$")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


def stale_siblings(target: Path) -> list[Path]:
    """Stages and old folders of ``target`` left by processes that no longer run."""
    target = Path(os.path.realpath(target))
    pattern = _pattern(target)
    if not target.parent.is_dir():
        return []
    out = []
    for entry in target.parent.iterdir():
        m = pattern.match(entry.name)
        if m and not _alive(int(m.group(2))):
            out.append(entry)
    return sorted(out)


def recover(target: Path) -> None:
    """Undo what killed runs left beside ``target``.

    A missing ``target`` with an old folder beside it (a kill between the fallback's
    two renames) gets the old folder back; then stale stages and old folders go.
    """
    target = Path(os.path.realpath(target))
    stale = stale_siblings(target)
    if not target.exists():
        olds = [p for p in stale if ".old-" in p.name and (p / "content").exists()]
        if olds:
            os.replace(olds[-1] / "content", target)
    for path in stale:
        shutil.rmtree(path, ignore_errors=True)


class StagedFolder:
    """An output folder being written: ``path`` now, ``target`` after ``commit()``.

    ``StagedFolder(target)`` checks ``target`` (a folder that ``replaceable`` accepts, or
    nothing), cleans what killed runs left beside it and creates the empty stage, so an
    unwritable place fails before any work. ``commit()`` swaps the stage in;
    ``discard()`` (also on leaving a ``with`` block without commit) deletes it.

    Raises
    ------
    FileExistsError
        ``target`` is a file, or a folder ``replaceable`` refuses (checked at start and
        again just before the swap).
    OSError
        The stage cannot be made (no permission, read-only filesystem, ...).
    """

    def __init__(self, target: str | Path, replaceable: Callable[[Path], bool] | None = None):
        self.target = Path(os.path.realpath(target))
        self.replaceable = replaceable
        self.target.parent.mkdir(parents=True, exist_ok=True)
        recover(self.target)
        self._check()
        prefix = f".{self.target.name}.stage-{os.getpid()}-"
        self.path = Path(tempfile.mkdtemp(prefix=prefix, dir=self.target.parent))
        os.chmod(self.path, 0o777 & ~current_umask())  # mkdtemp made it private (0700)

    def _check(self) -> None:
        target = self.target
        if target.exists() and not target.is_dir():
            raise FileExistsError(errno.EEXIST, "expected a folder, found a file", str(target))
        if target.is_dir() and self.replaceable is not None and not self.replaceable(target):
            raise FileExistsError(
                errno.EEXIST, "refusing to replace a folder that is not this output", str(target)
            )

    def commit(self) -> list[Path]:
        """Swap the stage in for ``target``; return the files now in it (absolute).

        Every file must lie inside the stage (no links out of it): the last guard that
        nothing was written elsewhere under the output's name.
        """
        self._check()
        root = self.path.resolve()
        rel = files_in(self.path)
        for r in rel:
            if not (self.path / r).resolve().is_relative_to(root):
                raise OSError(errno.EXDEV, "an output file lies outside the output folder", str(r))
        _kill_point("staged")
        _swap_in(self.path, self.target)
        self.discard()  # after an exchange the stage holds the previous output
        return [self.target / r for r in rel]

    def discard(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> Path:
        return self.path

    def __exit__(self, kind: object, value: object, tb: object) -> None:
        try:
            if kind is None:
                self.commit()
        finally:
            self.discard()


@contextmanager
def staged_folder(
    target: str | Path, replaceable: Callable[[Path], bool] | None = None
) -> Iterator[Path]:
    """``with staged_folder(target) as tmp:`` write into ``tmp``; it becomes ``target``
    whole when the block succeeds (see ``StagedFolder``)."""
    with StagedFolder(target, replaceable) as path:
        yield path


def _swap_in(stage: Path, target: Path) -> None:
    """Make ``stage`` be ``target``; afterwards ``stage`` holds the old output (if any)."""
    if not target.exists():
        os.rename(stage, target)
        return
    if _exchange(stage, target):
        _kill_point("swapped")
        return
    aside = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-{os.getpid()}-", dir=target.parent))
    os.rename(target, aside / "content")
    _kill_point("aside")
    os.rename(stage, target)
    shutil.rmtree(aside, ignore_errors=True)


def files_in(folder: Path) -> list[Path]:
    """Every file under ``folder`` (sorted), relative to it."""
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())
