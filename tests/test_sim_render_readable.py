"""Pictures that read on their own: a heatmap colour no object uses, full names, and a
caption band and legend on every GIF frame."""

from __future__ import annotations

import colorsys

import numpy as np

from thinkbot.sim.capabilities import CLASSES
from thinkbot.sim.render import (
    HEAT_HUE_BAND,
    HEAT_RGB,
    captioned,
    class_color,
    render_state,
)
from thinkbot.sim.splits import make_episode


def _hsv(rgb: tuple[int, int, int]) -> tuple[float, float, float]:
    h, s, v = colorsys.rgb_to_hsv(*(c / 255 for c in rgb))
    return h * 360, s, v


def test_no_object_colour_is_on_the_heatmap_scale() -> None:
    heat_hue, heat_sat, _ = _hsv(HEAT_RGB)
    lo, hi = HEAT_HUE_BAND
    assert lo < heat_hue < hi and heat_sat == 1.0
    for cls in CLASSES:
        hue, sat, _ = _hsv(class_color(cls))
        # Either outside the heat hues, or so muted it cannot pass for the saturated heat.
        assert not (lo <= hue <= hi) or sat < 0.35, (cls, class_color(cls))
        assert sat <= 0.65 or not (lo - 20 <= hue <= hi + 20), (cls, class_color(cls))


def test_captioned_frame_has_band_names_and_legend() -> None:
    ep = make_episode("valid_seen", 1)
    sc = ep.state.scene
    heat = np.zeros((sc.height, sc.width), dtype=np.float32)
    heat[sc.height // 2, sc.width // 2] = 1.0
    names = {o.cls for o in ep.state.objects}
    plain = render_state(ep.state, heatmap=heat, cell_px=28)
    named = render_state(ep.state, heatmap=heat, cell_px=28, names=names)
    assert named.size == plain.size == (sc.width * 28, sc.height * 28)
    assert not np.array_equal(np.asarray(plain), np.asarray(named))  # the full names
    lines = ["Task: put a mug away", "step 3/40 · human step 1/2: Take the mug.", "sub-goal: x"]
    legend = sorted(names)
    frame = captioned(named, lines, legend)
    assert frame.height > named.height + 3 * 18  # the band holds three readable lines
    assert frame.width > named.width + 200  # the legend beside the map
    band = np.asarray(frame)[: frame.height - named.height - 4]
    assert (band.reshape(-1, 3) > 200).all(axis=1).mean() > 0.01  # light text on the band
