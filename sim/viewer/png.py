"""PNG files with zlib and struct only (8-bit RGB/RGBA, no Pillow)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from sim.atomic import atomic_path

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def encode_png(image: np.ndarray, level: int = 6) -> bytes:
    """PNG bytes of ``image``, shape (H, W, 3) or (H, W, 4) uint8, rows top to bottom."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or 0 in img.shape[:2]:
        raise ValueError(f"expected an image of shape (H, W, 3|4), got {img.shape}")
    h, w, c = img.shape
    raw = np.zeros((h, 1 + w * c), np.uint8)  # filter byte 0 (None) per row
    raw[:, 1:] = img.reshape(h, w * c)
    header = struct.pack(">IIBBBBB", w, h, 8, 2 if c == 3 else 6, 0, 0, 0)
    return (
        _SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(raw.tobytes(), level))
        + _chunk(b"IEND", b"")
    )


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write ``image`` (H, W, 3|4) uint8 to ``path`` atomically; return the path."""
    data = encode_png(image)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def read_png(path: str | Path) -> np.ndarray:
    """Read an 8-bit RGB/RGBA non-interlaced PNG (what ``write_png`` and most tools write).

    Returns
    -------
    ndarray, shape (H, W, 3|4), uint8
    """
    data = Path(path).read_bytes()
    if not data.startswith(_SIGNATURE):
        raise ValueError(f"{path}: not a PNG file")
    pos, idat, header = 8, [], None
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError(f"{path}: PNG without IHDR")
    w, h, depth, ctype, _, _, interlace = header
    if depth != 8 or ctype not in (2, 6) or interlace:
        raise ValueError(f"{path}: expected 8-bit RGB/RGBA non-interlaced, got {header}")
    c = 3 if ctype == 2 else 4
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, 1 + w * c)
    out = np.zeros((h, w * c), np.int32)
    for y in range(h):
        out[y] = _unfilter(raw[y, 0], raw[y, 1:].astype(np.int32), out[y - 1] if y else None, c)
    return out.astype(np.uint8).reshape(h, w, c)


def _unfilter(kind: int, row: np.ndarray, prev: np.ndarray | None, c: int) -> np.ndarray:
    up = np.zeros_like(row) if prev is None else prev
    if kind == 0:
        return row
    if kind == 2:
        return (row + up) & 0xFF
    out = row.copy()
    for i in range(len(row)):  # Sub, Average, Paeth depend on the left neighbour
        left = out[i - c] if i >= c else 0
        ul = up[i - c] if i >= c else 0
        if kind == 1:
            pred = left
        elif kind == 3:
            pred = (left + up[i]) // 2
        elif kind == 4:
            pa, pb, pc = abs(up[i] - ul), abs(left - ul), abs(left + up[i] - 2 * ul)
            pred = left if pa <= pb and pa <= pc else (up[i] if pb <= pc else ul)
        else:
            raise ValueError(f"bad PNG filter type {kind}")
        out[i] = (row[i] + pred) & 0xFF
    return out


def _chunk(kind: bytes, body: bytes) -> bytes:
    crc = zlib.crc32(kind + body) & 0xFFFFFFFF
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)
