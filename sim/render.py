"""Top-down pictures of GridHome states: a PNG per state, a GIF per episode.

Walls are dark, free floor light, fixtures coloured by class with a letter; an openable fixture
has a dark border when closed and a white inset when open; a switched-on appliance or lamp gets a
yellow dot. Objects are small discs; objects inside a closed container are drawn as rings (the
picture is the god's-eye view, the agent cannot see them). The agent is a red triangle pointing
where it faces, and the cells it sees now are tinted. An optional heatmap (H, W) in [0, 1] is
blended on top in saturated magenta, a hue no object colour uses (``class_color`` keeps out of
the band), so the heatmap never reads as an object. ``captioned`` adds the caption band (task,
step, sub-goal) and the legend a GIF frame needs to be read on its own.
"""

from __future__ import annotations

import colorsys
import zlib
from collections.abc import Collection, Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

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
FLOOR_RGB = (236, 232, 224)
WALL_RGB = (55, 55, 60)
_VIEW = (255, 244, 200)
AGENT_RGB = (220, 30, 30)
HEAT_RGB = (230, 0, 230)  # hue 300: object colours stay out of HEAT_HUE_BAND
HEAT_HUE_BAND = (265.0, 345.0)  # degrees; no class colour has a hue in here
HEAT_ALPHA = 0.7


_ABBREV: dict[str, str] = {"StoveBurner": "St", "SinkBasin": "Si", "SideTable": "sT", "Shelf": "Sh"}


def abbreviation(cls: str) -> str:
    """A short label: the CamelCase initials (CounterTop -> CT), or the first two letters."""
    if cls in _ABBREV:
        return _ABBREV[cls]
    caps = "".join(ch for ch in cls if ch.isupper())
    return caps if len(caps) >= 2 else cls[:2]


def class_color(cls: str) -> tuple[int, int, int]:
    """A stable colour per class (hand-picked for common fixtures, hashed otherwise).

    Hashed colours are muted (saturation at most 0.6) and skip the heatmap's hue band, so
    a heatmap cell can never be mistaken for an object.
    """
    if cls in _FIXED:
        return _FIXED[cls]
    h = zlib.crc32(cls.encode())
    lo, hi = HEAT_HUE_BAND
    hue = (h % 360) * (360.0 - (hi - lo)) / 360.0  # [0, 280): then lift past the band
    if hue >= lo:
        hue += hi - lo
    sat = 0.3 + ((h >> 9) % 31) / 100.0
    val = 0.55 + ((h >> 17) % 31) / 100.0
    r, g, b = colorsys.hsv_to_rgb(hue / 360.0, sat, val)
    return (round(r * 255), round(g * 255), round(b * 255))


def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled scalable font (no system fonts needed) at ``size`` pixels."""
    return ImageFont.load_default(size=size)


def render_state(
    state: State,
    *,
    heatmap: np.ndarray | None = None,
    cell_px: int = 16,
    show_view: bool = True,
    names: Collection[str] | None = None,
) -> Image.Image:
    """A top-down RGB image of ``state``; ``heatmap`` (H, W) in [0, 1] is overlaid if given.

    With ``names`` (object classes), fixtures are labelled with their full class names and
    the objects of those classes with theirs; without it, with short initials.
    """
    if cell_px < 4:
        raise ValueError("cell_px must be at least 4")
    sc = state.scene
    w, h, p = sc.width, sc.height, cell_px
    img = Image.new("RGB", (w * p, h * p), FLOOR_RGB)
    draw = ImageDraw.Draw(img)
    seen = visibility(sc, state.agent) if show_view else {}
    for x, y in seen:
        if (x, y) in sc.free:
            draw.rectangle([x * p, y * p, (x + 1) * p - 1, (y + 1) * p - 1], fill=_VIEW)
    for x, y in sc.walls:
        draw.rectangle([x * p, y * p, (x + 1) * p - 1, (y + 1) * p - 1], fill=WALL_RGB)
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
        if names is None:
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
        cells = np.where(hm > 0.02, hm, 0.0)  # below that the tint only muddies the floor
        alpha = np.kron(cells, np.ones((p, p), dtype=np.float32))[..., None] * HEAT_ALPHA
        base = np.asarray(img, dtype=np.float32)  # alpha is (H*p, W*p, 1)
        tint = np.array(HEAT_RGB, dtype=np.float32)
        img = Image.fromarray((base * (1 - alpha) + tint * alpha).astype(np.uint8))
        draw = ImageDraw.Draw(img)
    if names is not None:
        _label_fixtures_and_objects(draw, state, p, set(names))
    ax, ay = state.agent.x * p, state.agent.y * p
    m = p // 8
    tri = {
        "N": [(ax + p // 2, ay + m), (ax + m, ay + p - m), (ax + p - m, ay + p - m)],
        "S": [(ax + p // 2, ay + p - m), (ax + m, ay + m), (ax + p - m, ay + m)],
        "E": [(ax + p - m, ay + p // 2), (ax + m, ay + m), (ax + m, ay + p - m)],
        "W": [(ax + m, ay + p // 2), (ax + p - m, ay + m), (ax + p - m, ay + p - m)],
    }[state.agent.heading]
    draw.polygon(tri, fill=AGENT_RGB, outline=(80, 0, 0))
    return img


def _label_fixtures_and_objects(
    draw: ImageDraw.ImageDraw, state: State, p: int, names: set[str]
) -> None:
    """Full class names with a white halo: fixtures over their cells, named objects below
    theirs (one label per cell)."""
    size = max(10, min(14, int(p * 0.45)))
    f = font(size)
    white = (255, 255, 255)
    for fx in state.scene.fixtures:
        xs = [c[0] for c in fx.cells]
        ys = [c[1] for c in fx.cells]
        cx = (min(xs) + max(xs) + 1) * p / 2
        room = (max(xs) - min(xs) + 1) * p - 2  # a neighbour's label starts there
        text, tf = _fitting(fx.cls, room, size)
        draw.text(
            (cx, min(ys) * p + 1),
            text,
            fill=(0, 0, 0),
            font=tf,
            anchor="ma",
            stroke_width=2,
            stroke_fill=white,
        )
    labelled: set[tuple[int, int]] = set()
    for o in state.objects:
        if o.cell is None or CLASSES[o.cls].fixture or o.cls not in names or o.cell in labelled:
            continue
        labelled.add(o.cell)
        x, y = o.cell
        draw.text(
            ((x + 0.5) * p, (y + 1) * p + 1),
            o.cls,
            fill=(0, 0, 0),
            font=f,
            anchor="ma",
            stroke_width=2,
            stroke_fill=white,
        )


def _fitting(
    cls: str, room: float, size: int
) -> tuple[str, ImageFont.FreeTypeFont | ImageFont.ImageFont]:
    """The full name if it fits ``room`` pixels (a size smaller if need be), else the
    initials: the legend beside the picture spells every class out."""
    for text, s in ((cls, size), (cls, size - 2), (abbreviation(cls), size)):
        f = font(s)
        if f.getlength(text) <= room:
            return text, f
    return abbreviation(cls), font(size - 2)


def captioned(frame: Image.Image, lines: Sequence[str], legend: Sequence[str]) -> Image.Image:
    """``frame`` with a caption band above (one line each: task, step, sub-goal) and a
    legend beside it: ``legend`` names the classes shown (in their colours); the agent,
    the hidden-object ring and the heatmap's scale are always there."""
    f = font(15)
    small = font(13)
    line_h = 20
    band_h = 10 + line_h * len(lines)
    sw = 14
    entries: list[tuple[str, str, tuple[int, int, int]]] = [
        ("agent (points where it faces)", "agent", AGENT_RGB),
        ("localizer heatmap, low to high", "heat", HEAT_RGB),
        ("object inside a closed container", "ring", (80, 80, 80)),
        ("closed container (dark border)", "closed", (150, 105, 60)),
        ("what the agent sees now", "box", _VIEW),
    ] + [(c, "box" if CLASSES[c].fixture else "disc", class_color(c)) for c in legend]
    legend_w = 250
    rows_fit = max(1, (frame.height - 8) // 18)
    columns = (len(entries) + rows_fit - 1) // rows_fit
    out = Image.new(
        "RGB", (frame.width + legend_w * columns, band_h + frame.height), (255, 255, 255)
    )
    out.paste(frame, (0, band_h))
    draw = ImageDraw.Draw(out)
    draw.rectangle([0, 0, out.width, band_h - 4], fill=(32, 36, 44))
    for i, text in enumerate(lines):
        draw.text((8, 6 + i * line_h), text, fill=(255, 255, 255) if i else (255, 230, 120), font=f)
    for k, (name, kind, rgb) in enumerate(entries):
        col, row = divmod(k, rows_fit)
        x = frame.width + 10 + col * legend_w
        y = band_h + 6 + row * 18
        box = [x, y, x + sw, y + sw]
        if kind == "heat":
            for j in range(sw * 3):
                a = j / (sw * 3 - 1) * HEAT_ALPHA
                mix = tuple(round(FLOOR_RGB[c] * (1 - a) + HEAT_RGB[c] * a) for c in range(3))
                draw.line([x + j, y, x + j, y + sw], fill=mix)
            tx = x + sw * 3 + 6
        elif kind == "ring":
            draw.ellipse(box, outline=rgb, width=2)
            tx = x + sw + 6
        elif kind == "closed":
            draw.rectangle(box, fill=rgb, outline=(30, 30, 30), width=2)
            tx = x + sw + 6
        elif kind == "disc":
            draw.ellipse(box, fill=rgb, outline=(20, 20, 20))
            tx = x + sw + 6
        elif kind == "agent":
            draw.polygon([(x + sw / 2, y), (x, y + sw), (x + sw, y + sw)], fill=rgb)
            tx = x + sw + 6
        else:
            draw.rectangle(box, fill=rgb, outline=(40, 40, 40))
            tx = x + sw + 6
        draw.text((tx, y), name, fill=(20, 20, 20), font=small)
    return out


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
