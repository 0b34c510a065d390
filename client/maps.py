"""Numpy helpers for the two arrays that cross the wire: semantic maps and heatmaps.

Axes follow ``thinkbot.client.schema``: a map is ``(C, H, W)`` indexed ``[channel, y, x]``
(x = column, y = row, origin top-left); a heatmap is ``(H, W)``.

Decoding is strict on purpose: a map whose bytes do not match its declared shape is a
client bug, and guessing (truncating, padding) would silently shift every cell. Each
``MapDecodeError`` message states what was expected and what arrived.
"""

from __future__ import annotations

import base64
import binascii
import math
from collections.abc import Sequence

import numpy as np

from thinkbot.client.schema import Heatmap, HeatmapEncoding, MapEncoding, SemanticMap

__all__ = [
    "MapDecodeError",
    "MapEncodeError",
    "decode_heatmap",
    "decode_map",
    "encode_heatmap",
    "encode_map",
]


class MapDecodeError(ValueError):
    """A map or heatmap whose ``data`` does not match its declared shape or encoding."""


class MapEncodeError(ValueError):
    """An array that cannot be sent as a map or heatmap (wrong rank, values outside [0, 1])."""


def _shape_text(shape: Sequence[int]) -> str:
    return "x".join(str(n) for n in shape)


def _check_unit_range(arr: np.ndarray, what: str, error: type[ValueError]) -> None:
    """Values must be finite and in [0, 1]: they are probabilities or confidences."""
    if arr.size == 0:
        return
    lo, hi = arr.min(), arr.max()  # one pass each; NaN makes both tests below fail
    if lo >= 0.0 and hi <= 1.0:
        return
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise error(f"{what} holds a non-finite value at index {tuple(int(i) for i in bad)}")
    if float(lo) < 0.0 or float(hi) > 1.0:
        bad_mask = (arr < 0.0) | (arr > 1.0)
        bad = np.argwhere(bad_mask)[0]
        value = float(arr[tuple(bad)])
        raise error(
            f"{what} holds {value!r} at index {tuple(int(i) for i in bad)}; "
            "values must be in [0, 1]"
        )


def _b64decode(data: str, what: str) -> bytes:
    try:
        return base64.b64decode(data, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise MapDecodeError(f"{what} is not valid base64: {exc}") from exc


def encode_map(
    grid: np.ndarray,
    categories: Sequence[str],
    encoding: MapEncoding | str = MapEncoding.BITS_B64,
) -> SemanticMap:
    """A ``SemanticMap`` from a ``(C, H, W)`` array in [0, 1] and one category per channel.

    ``bits-b64`` keeps a cell when its value is >= 0.5 (maps are usually binary masks);
    ``uint8-b64`` keeps 256 confidence levels; ``list`` keeps the floats as they are.
    """
    encoding = MapEncoding(encoding)
    arr = np.asarray(grid)
    if arr.ndim != 3:
        raise MapEncodeError(f"a map array must be (C, H, W); got {arr.ndim} dimensions")
    c, h, w = arr.shape
    if len(categories) != c:
        raise MapEncodeError(f"the array has {c} channels but {len(categories)} categories")
    if h == 0 or w == 0 or c == 0:
        raise MapEncodeError(f"a map needs at least one channel, row and column; got {arr.shape}")
    values = arr.astype(np.float32)
    _check_unit_range(values, "the map array", MapEncodeError)
    data: str | list[list[list[float]]]
    if encoding is MapEncoding.BITS_B64:
        packed = np.packbits((values >= 0.5).ravel(), bitorder="big")
        data = base64.b64encode(packed.tobytes()).decode("ascii")
    elif encoding is MapEncoding.UINT8_B64:
        as_bytes = np.rint(values * 255.0).astype(np.uint8)
        data = base64.b64encode(as_bytes.tobytes()).decode("ascii")
    else:
        data = values.astype(float).tolist()
    return SemanticMap(categories=list(categories), height=h, width=w, encoding=encoding, data=data)


def _decode_list_map(data: list[list[list[float]]], c: int, h: int, w: int) -> np.ndarray:
    # Walk the nesting so the error names the first row that is off, not just "bad shape".
    if len(data) != c:
        raise MapDecodeError(f"data holds {len(data)} channels; the map declares {c} categories")
    for ci, channel in enumerate(data):
        if len(channel) != h:
            raise MapDecodeError(f"data[{ci}] holds {len(channel)} rows; height is {h}")
        for yi, row in enumerate(channel):
            if len(row) != w:
                raise MapDecodeError(f"data[{ci}][{yi}] holds {len(row)} values; width is {w}")
    arr = np.asarray(data, dtype=np.float32)
    _check_unit_range(arr, "data", MapDecodeError)
    return arr


def decode_map(semantic_map: SemanticMap) -> np.ndarray:
    """The map as float32 ``(C, H, W)`` in [0, 1]; raises ``MapDecodeError`` on any mismatch."""
    c, h, w = len(semantic_map.categories), semantic_map.height, semantic_map.width
    shape = _shape_text((c, h, w))
    encoding = semantic_map.encoding
    data = semantic_map.data
    if encoding is MapEncoding.LIST:
        if isinstance(data, str):
            raise MapDecodeError(
                "encoding 'list' needs data as nested lists [C][H][W], got a string"
            )
        return _decode_list_map(data, c, h, w)
    if not isinstance(data, str):
        raise MapDecodeError(
            f"encoding {encoding.value!r} needs data as a base64 string, got lists"
        )
    cells = c * h * w
    raw = _b64decode(data, "data")
    if encoding is MapEncoding.BITS_B64:
        need = math.ceil(cells / 8)
        if len(raw) != need:
            raise MapDecodeError(
                f"data holds {len(raw)} bytes after base64 decoding; "
                f"bits-b64 of {shape} needs {need}"
            )
        bits = np.unpackbits(np.frombuffer(raw, dtype=np.uint8), bitorder="big")
        if bits[cells:].any():
            raise MapDecodeError(
                f"data sets padding bits after the {cells} cells of {shape}; they must be zero"
            )
        return bits[:cells].reshape(c, h, w).astype(np.float32)
    if len(raw) != cells:
        raise MapDecodeError(
            f"data holds {len(raw)} bytes after base64 decoding; uint8-b64 of {shape} needs {cells}"
        )
    return (np.frombuffer(raw, dtype=np.uint8).reshape(c, h, w) / np.float32(255.0)).astype(
        np.float32
    )


_F16_MIN_NORMAL = np.float32(2.0**-14)


def _float16_bytes(arr: np.ndarray) -> bytes:
    """``arr.astype("<f2").tobytes()`` for values in [0, 1], the same bits, faster.

    numpy converts a value below float16's smallest normal (2**-14, 6.1e-5) on a slow path,
    about 27x slower than the rest (110 us against 4 us for a 64x64 sigmoid heatmap, a third
    of whose cells are that small). Those values are float16 subnormals, whose bit pattern
    is the value in units of 2**-24 rounded half to even: ``rint(x * 2**24)`` (exact
    scaling, then numpy's round-half-even), 1024 being the smallest normal's own pattern.
    Checked against numpy's conversion on every float32 in [0, 1] once (0 mismatches in
    1,065,353,217 values, 5 minutes); ``tests/test_client_maps.py`` checks each rounding
    boundary of the subnormal range and a random sample of the rest.
    """
    flat = np.ascontiguousarray(arr, dtype=np.float32).ravel()
    small = flat < _F16_MIN_NORMAL
    if not small.any():
        return flat.astype("<f2").tobytes()
    bits = np.empty(flat.shape, dtype="<u2")
    normal = ~small
    bits[normal] = flat[normal].astype("<f2").view("<u2")
    tiny = flat[small]
    bits[small] = np.rint(tiny * np.float32(2.0**24)).astype("<u2") | (
        np.signbit(tiny).astype("<u2") << 15  # -0.0 stays -0.0
    )
    return bits.tobytes()


def encode_heatmap(
    heat: np.ndarray, encoding: HeatmapEncoding | str = HeatmapEncoding.FLOAT16_B64
) -> Heatmap:
    """A ``Heatmap`` from an ``(H, W)`` array of probabilities in [0, 1]."""
    encoding = HeatmapEncoding(encoding)
    arr = np.asarray(heat, dtype=np.float32)
    if arr.ndim != 2:
        raise MapEncodeError(f"a heatmap must be (H, W); got {arr.ndim} dimensions")
    h, w = arr.shape
    if h == 0 or w == 0:
        raise MapEncodeError(f"a heatmap needs at least one row and column; got {arr.shape}")
    _check_unit_range(arr, "the heatmap", MapEncodeError)
    data: str | list[list[float]]
    if encoding is HeatmapEncoding.FLOAT16_B64:
        data = base64.b64encode(_float16_bytes(arr)).decode("ascii")
    else:
        data = arr.astype(float).tolist()
    return Heatmap(height=h, width=w, encoding=encoding, data=data)


def decode_heatmap(heatmap: Heatmap) -> np.ndarray:
    """The heatmap as float32 ``(H, W)``; raises ``MapDecodeError`` on any mismatch."""
    h, w = heatmap.height, heatmap.width
    if h <= 0 or w <= 0:
        raise MapDecodeError(f"a heatmap needs positive height and width; got {h}x{w}")
    data = heatmap.data
    if heatmap.encoding is HeatmapEncoding.LIST:
        if isinstance(data, str):
            raise MapDecodeError("encoding 'list' needs data as nested lists [H][W], got a string")
        if len(data) != h:
            raise MapDecodeError(f"data holds {len(data)} rows; height is {h}")
        for yi, row in enumerate(data):
            if len(row) != w:
                raise MapDecodeError(f"data[{yi}] holds {len(row)} values; width is {w}")
        return np.asarray(data, dtype=np.float32).reshape(h, w)
    if not isinstance(data, str):
        raise MapDecodeError("encoding 'float16-b64' needs data as a base64 string, got lists")
    raw = _b64decode(data, "heatmap data")
    need = h * w * 2
    if len(raw) != need:
        raise MapDecodeError(
            f"heatmap data holds {len(raw)} bytes after base64 decoding; "
            f"float16-b64 of {h}x{w} needs {need}"
        )
    return np.frombuffer(raw, dtype="<f2").reshape(h, w).astype(np.float32)
