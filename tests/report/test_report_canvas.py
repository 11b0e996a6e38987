"""The report's drawing layer (gridwalk.report.canvas): round ticks, the colour map, and a figure's pixel size."""
from io import BytesIO

import numpy as np
from PIL import Image

from gridwalk.report.canvas import CIVIDIS, Canvas, colour_map, nice_ticks, rgb, tick_label


def test_ticks_are_round_and_inside_the_range():
    assert nice_ticks(0, 618.6) == [0, 100, 200, 300, 400, 500, 600]
    assert nice_ticks(-25, 525) == [0, 100, 200, 300, 400, 500]
    assert nice_ticks(-0.03, 1.05) == [0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert nice_ticks(0, 3, most=11, integer=True) == [0, 1, 2, 3]  # a map axis: whole cells only
    assert nice_ticks(0, 1023, most=11, integer=True)[:3] == [0, 100, 200]
    assert nice_ticks(5, 5) == [5]
    assert [tick_label(v, [0.95, 0.96]) for v in (0.95, 1.0)] == ["0.95", "1.00"]
    assert tick_label(-20.0, [-20.0, 0.0]) == "−20" and tick_label(0.0, [0.0, 0.2]) == "0"


def test_the_colour_map_runs_from_dark_blue_to_yellow():
    c = colour_map(np.array([0.0, 0.5, 1.0, -3.0, np.nan]))
    assert c.dtype == np.uint8 and c.shape == (5, 3)
    assert tuple(c[0]) == rgb(CIVIDIS[0]) and tuple(c[2]) == rgb(CIVIDIS[-1]) and tuple(c[1]) == rgb(CIVIDIS[8])
    assert tuple(c[3]) == tuple(c[0]) and tuple(c[4]) == tuple(c[0])  # clipped, NaN as the low end
    assert (np.diff(c.astype(int).sum(axis=1)[:3]) > 0).all()  # brighter towards 1


def test_a_canvas_is_its_size_in_pixels_and_draws_what_it_is_told():
    c = Canvas(3.0, 2.0)
    ax = c.panel(0.6, 0.5, 2.2, 1.3, (0, 10), (0, 1))
    ax.frame(xlabel="x", ylabel="y")
    ax.rect(2, 0, 4, 0.5, "#0072B2")
    im = Image.open(BytesIO(c.png()))
    assert im.size == (300, 200) and c._repr_png_() == c.png()
    px = np.asarray(im.convert("RGB"), dtype=int)
    # the box from x = 2..4 and y = 0..0.5 lands where the panel's transform puts it
    x0, y_top = round(100 * (0.6 + 2.2 * 0.3)), round(100 * (2.0 - 0.5 - 1.3 * 0.25))
    assert (np.abs(px[y_top, x0] - [0x00, 0x72, 0xB2]).sum()) < 30
    assert (px[20, 20] == 255).all()  # and nothing where nothing was drawn
