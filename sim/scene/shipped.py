"""The scenes that ship with crowdface (``scenes/`` in the checkout, ``sim.scenes`` installed).

They are package data read through ``importlib.resources``, so an installed
crowdface finds them wherever it lives.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from sim.errors import InputError

PACKAGE = "sim.scenes"


def shipped_scene(name: str) -> Path:
    """The file of shipped scene ``name`` (e.g. ``plaza.yaml``).

    Scenes include their mind maps by relative paths, so they must be real files on
    disk (an unzipped install, as pip makes).
    """
    try:
        root = resources.files(PACKAGE)
    except ModuleNotFoundError:
        raise InputError(
            f"the shipped scenes ({PACKAGE}) are not installed; reinstall crowdface "
            "(pip install -e . in a checkout)"
        ) from None
    known = sorted(p.name for p in root.iterdir() if p.name.endswith(".yaml"))
    if name not in known:
        raise InputError(f"no shipped scene {name!r} (known: {', '.join(known)})")
    path = Path(str(root / name))
    if not path.is_file():
        raise InputError(f"shipped scene {name!r} is not a file on disk ({path})")
    return path
