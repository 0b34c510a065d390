"""Top-down pictures of GridHome states: a PNG per state, a GIF per episode.

Walls are dark, free floor light, fixtures coloured by class with a letter; an openable fixture
has a dark border when closed and a white inset when open; a switched-on appliance or lamp gets a
yellow dot. Objects are small discs; objects inside a closed container are drawn as rings (the
picture is the god's-eye view, the agent cannot see them). The agent is a red triangle pointing
where it faces, and the cells it sees now are tinted. An optional heatmap (H, W) in [0, 1] is
blended on top in magenta.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from thinkbot.sim.capabilities import CLASSES
from thinkbot.sim.perception import visibility
from thinkbot.sim.world import State

_FIXED: dict[str, tuple[int, int, int]] = {
    "CounterTop": (196, 164, 120),
    "Fridge": (150, 200, 230),
    "Microwave": (90, 90, 110),
    "Cabinet": (150, 105, 60),
    "Drawer": (175, 125, 80),
    "SinkBasin": (120, 170, 210),
    "StoveBurner": (60, 60, 60),
    "DiningTable": (140, 95, 55),
    "Bed": (120, 140, 200),
    "Sofa": (160, 80, 80),
    "Toilet": (235, 235, 235),
    "BathtubBasin": (200, 225, 240),
    "Shelf": (110, 80, 50),
}
_FLOOR = (236, 232, 224)
_WALL = (55, 55, 60)
_VIEW = (255, 244, 200)


_ABBREV: dict[str, str] = {"StoveBurner": "St", "SinkBasin": "Si", "SideTable": "sT", "Shelf": "Sh"}


def abbreviation(cls: str) -> str:
    """A short label: the CamelCase initials (CounterTop -> CT), or the first two letters."""
    if cls in _ABBREV:
        return _ABBREV[cls]
    caps = "".join(ch for ch in cls if ch.isupper())
    return caps if len(caps) >= 2 else cls[:2]


def class_color(cls: str) -> tuple[int, int, int]:
    """A stable colour per class (hand-picked for common fixtures, hashed otherwise)."""
    if cls in _FIXED:
        return _FIXED[cls]
    h = zlib.crc32(cls.encode())
    return (60 + h % 160, 60 + (h >> 8) % 160, 60 + (h >> 16) % 160)


def render_state(
    state: State,
    *,
    heatmap: np.ndarray | None = None,
    cell_px: int = 16,
    show_view: bool = True,
) -> Image.Image:
    """A top-down RGB image of ``state``; ``heatmap`` (H, W) in [0, 1] is overlaid if given."""
    if cell_px < 4:
        raise ValueError("cell_px must be at least 4")
    sc = state.scene
    w, h, p = sc.width, sc.height, cell_px
    img = Image.new("RGB", (w * p, h * p), _FLOOR)
    draw = ImageDraw.Draw(img)
    seen = visibility(sc, state.agent) if show_view else {}
    for x, y in seen:
        if (x, y) in sc.free:
            draw.rectangle([x * p, y * p, (x + 1) * p - 1, (y + 1) * p - 1], fill=_VIEW)
    for x, y in sc.walls:
        draw.rectangle([x * p, y * p, (x + 1) * p - 1, (y + 1) * p - 1], fill=_WALL)
    for fx in sc.fixtures:
        o = state.obj(fx.id)
        ci = CLASSES[fx.cls]
        color = class_color(fx.cls)
        for x, y in fx.cells:
            box = [x * p, y * p, (x + 1) * p - 1, (y + 1) * p - 1]
            draw.rectangle(
                box, fill=color, outline=(30, 30, 30) if ci.openable and not o.is_open else None
            )
            if ci.openable and o.is_open:
                m = p // 4
                draw.rectangle(
                    [x * p + m, y * p + m, (x + 1) * p - 1 - m, (y + 1) * p - 1 - m],
                    fill=(255, 255, 255),
                )
        x0, y0 = fx.cells[0]
        draw.text((x0 * p + 2, y0 * p + 1), abbreviation(fx.cls), fill=(0, 0, 0))
        if o.is_on:
            draw.ellipse(
                [x0 * p + p - 7, y0 * p + 2, x0 * p + p - 2, y0 * p + 7], fill=(255, 220, 0)
            )
    per_cell: dict[tuple[int, int], int] = {}
    r = max(2, p // 6)
    for o in state.objects:
        if o.cell is None or CLASSES[o.cls].fixture:
            continue
        k = per_cell.get(o.cell, 0)
        per_cell[o.cell] = k + 1
        cx = o.cell[0] * p + r + 1 + (k % 3) * (2 * r + 1)
        cy = o.cell[1] * p + p - r - 2 - (k // 3 % 3) * (2 * r + 1)
        box = [cx - r, cy - r, cx + r, cy + r]
        if state.hidden(o.id):
            draw.ellipse(box, outline=class_color(o.cls), width=1)
        else:
            draw.ellipse(box, fill=class_color(o.cls), outline=(20, 20, 20))
        if o.is_on:
            draw.ellipse([cx - 1, cy - 1, cx + 1, cy + 1], fill=(255, 220, 0))
    if heatmap is not None:
        hm = np.asarray(heatmap, dtype=np.float32)
        if hm.shape != (h, w):
            raise ValueError(f"heatmap shape {hm.shape} does not match the scene ({h}, {w})")
        if not np.isfinite(hm).all() or hm.min() < 0 or hm.max() > 1:
            raise ValueError("heatmap values must be finite and in [0, 1]")
        alpha = np.kron(hm, np.ones((p, p), dtype=np.float32))[..., None] * 0.65  # (H*p, W*p, 1)
        base = np.asarray(img, dtype=np.float32)
        tint = np.array([220, 0, 180], dtype=np.float32)
        img = Image.fromarray((base * (1 - alpha) + tint * alpha).astype(np.uint8))
        draw = ImageDraw.Draw(img)
    ax, ay = state.agent.x * p, state.agent.y * p
    m = p // 8
    tri = {
        "N": [(ax + p // 2, ay + m), (ax + m, ay + p - m), (ax + p - m, ay + p - m)],
        "S": [(ax + p // 2, ay + p - m), (ax + m, ay + m), (ax + p - m, ay + m)],
        "E": [(ax + p - m, ay + p // 2), (ax + m, ay + m), (ax + m, ay + p - m)],
        "W": [(ax + m, ay + p // 2), (ax + p - m, ay + m), (ax + p - m, ay + p - m)],
    }[state.agent.heading]
    draw.polygon(tri, fill=(220, 30, 30), outline=(80, 0, 0))
    return img


def save_gif(frames: Sequence[Image.Image], path: str | Path, fps: float = 4.0) -> Path:
    """Writes ``frames`` as a looping GIF; returns the path."""
    if not frames:
        raise ValueError("no frames to write")
    if fps <= 0:
        raise ValueError("fps must be positive")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    first, *rest = [f.convert("P", palette=Image.Palette.ADAPTIVE) for f in frames]
    first.save(out, save_all=True, append_images=rest, duration=int(1000 / fps), loop=0)
    return out
