"""The report's drawing layer: a figure laid out in inches, drawn with Pillow into a PNG.

Why not matplotlib: importing it costs about 0.5 s and drawing the run's three figures another 0.5 s, as much
as the whole `gridwalk run` on the paper map; the report's figures are fixed layouts of lines, boxes, markers
and text, which Pillow draws in a few milliseconds. Everything is drawn at twice the size and reduced with a
box filter, so lines and text are smooth. Sizes are matplotlib's conventions: inches at 100 dpi, line widths
and font sizes in points (1/72 in), the origin at the lower left.

    c = Canvas(6, 4)
    ax = c.panel(0.8, 0.6, 5.0, 3.0, xlim=(0, 10), ylim=(0, 1))
    ax.line(xs, ys, BLUE, 2.0)
    ax.frame(xlabel="episode", ylabel="share")
    png = c.png()
"""

from __future__ import annotations

import io
import math
from functools import lru_cache
from pathlib import Path

import numpy as np

DPI = 100
SS = 2  # drawn at SS x the pixel size, reduced at the end
PX_PER_PT = DPI / 72.0 * SS
BLACK, GRID, TEXT_GREY = "#000000", "#dedede", "#444444"
# cividis (Nunez, Anderton & Renslow 2018: readable with colour-vision deficiency), 17 samples, interpolated
CIVIDIS = ("#00224e", "#002e6a", "#1a386f", "#32436d", "#434e6c", "#535a6d", "#61656f", "#6f7073", "#7d7c78",
           "#8c8878", "#9b9476", "#aba072", "#bcae6c", "#cdbb63", "#dec958", "#f0d846", "#fee838")


def rgb(colour: str) -> tuple[int, int, int]:
    c = colour.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def colour_map(t: np.ndarray, anchors=CIVIDIS) -> np.ndarray:
    """t in [0, 1] (any shape) -> uint8 RGB (shape + (3,)), linear between the anchor colours."""
    a = np.array([rgb(c) for c in anchors], dtype=float)
    x = np.linspace(0.0, 1.0, len(a))
    t = np.clip(np.nan_to_num(np.asarray(t, dtype=float)), 0.0, 1.0)
    return np.stack([np.interp(t, x, a[:, k]) for k in range(3)], axis=-1).round().astype(np.uint8)


def _font_file(bold: bool) -> str | None:
    """DejaVu Sans: matplotlib's copy where it is installed (the test extra), else the system's (Debian: fonts-dejavu-core);
    without either, Pillow's own scalable font."""
    import importlib.util

    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    places = []
    spec = importlib.util.find_spec("matplotlib")
    if spec is not None and spec.origin:
        places.append(Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / name)
    places.append(Path("/usr/share/fonts/truetype/dejavu") / name)
    return next((str(p) for p in places if p.is_file()), None)


@lru_cache(maxsize=None)
def font(size_pt: float, bold: bool = False):
    from PIL import ImageFont

    px = max(1, round(size_pt * PX_PER_PT))
    path = _font_file(bold)
    return ImageFont.truetype(path, px) if path else ImageFont.load_default(px)


def nice_ticks(lo: float, hi: float, most: int = 8, integer: bool = False) -> list[float]:
    """Round tick values (1, 2 or 5 times a power of ten) inside [lo, hi], about `most` of them at most."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    raw = (hi - lo) / max(1, most)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw * 0.999)
    if integer:
        step = max(1.0, round(step))
    first = math.ceil(lo / step - 1e-9) * step
    n = int(math.floor((hi - first) / step + 1e-9)) + 1
    return [round(first + i * step, 10) for i in range(max(0, n))]


def tick_label(v: float, ticks: list[float]) -> str:
    step = abs(ticks[1] - ticks[0]) if len(ticks) > 1 else 1.0
    decimals = max(0, -math.floor(math.log10(step) + 1e-9)) if step > 0 else 0
    if step * 10 ** decimals % 1 > 1e-6:  # 2.5, 0.25 ...
        decimals += 1
    s = f"{v:.{decimals}f}"
    return "0" if s.strip("-0.") == "" else s.replace("-", "−")


class Canvas:
    def __init__(self, width_in: float, height_in: float):
        from PIL import Image, ImageDraw

        self.width_in, self.height_in = width_in, height_in
        self.size = (round(width_in * DPI), round(height_in * DPI))  # of the PNG
        self.im = Image.new("RGB", (self.size[0] * SS, self.size[1] * SS), "white")
        self.draw = ImageDraw.Draw(self.im)

    # inches from the lower left -> pixels of the drawing (origin top left)
    def px(self, x_in: float, y_in: float) -> tuple[float, float]:
        return x_in * DPI * SS, (self.height_in - y_in) * DPI * SS

    def text(self, x: float, y: float, s: str, size: float = 10, bold: bool = False, colour: str = BLACK,
             anchor: str = "la", rotate: bool = False, spacing: float = 1.25, inches: bool = True) -> None:
        """Text at (x, y) (inches, or pixels with inches=False). anchor is Pillow's: l/m/r then a (top), m or d
        (bottom). rotate: read from the bottom up, as a y axis label, centred on y; anchor "md" puts the text's
        bottom (now its right side) at x, "ma" its top (now its left side)."""
        pos = self.px(x, y) if inches else (x, y)
        f = font(size, bold)
        gap = round(f.size * (spacing - 1.0)) + 1
        if not rotate:
            self.draw.multiline_text(pos, s, font=f, fill=colour, anchor=anchor, spacing=gap,
                                     align={"l": "left", "m": "center", "r": "right"}[anchor[0]])
            return
        from PIL import Image, ImageDraw

        box = self.draw.multiline_textbbox((0, 0), s, font=f, anchor="la", spacing=gap, align="center")
        w, h = math.ceil(box[2]) + 2, math.ceil(box[3]) + 2
        mask = Image.new("L", (w, h), 0)
        ImageDraw.Draw(mask).multiline_text((0, 0), s, font=f, fill=255, anchor="la", spacing=gap, align="center")
        mask = mask.rotate(90, expand=True)
        mw, mh = mask.size
        ox = {"a": 0, "m": mw / 2, "d": mw}[anchor[1]]
        oy = mh / 2
        self.im.paste(rgb(colour), (round(pos[0] - ox), round(pos[1] - oy)), mask)

    def width(self, s: str, size: float, bold: bool = False) -> float:
        """Pixels (of the drawing) of the widest line of s."""
        return max(self.draw.textlength(line, font=font(size, bold)) for line in s.split("\n"))

    def title(self, text: str, sub: str | None = None) -> None:
        self.text(0.1, self.height_in - 0.12, text, size=12.5, bold=True)
        if sub:
            self.text(0.1, self.height_in - 0.38, sub, size=9.5, colour=TEXT_GREY)

    def panel(self, left, bottom, width, height, xlim, ylim) -> "Panel":
        return Panel(self, left, bottom, width, height, xlim, ylim)

    def legend(self, x_in: float, y_in: float, entries: list[tuple], columns: int = 1, size: float = 9,
               col_in: float | None = None, row_in: float = 0.24) -> float:
        """A legend from (x_in, y_in) down, `columns` entries per row; returns the y (in) below its last row.
        Entries: (kind, colour, label[, edge[, direction]]), kind "line", "thin", "dash", "patch", "none" (the
        label only) or a marker name (see `marker`)."""
        sample = 0.32
        widths = [self.width(e[2], size) / (DPI * SS) for e in entries]
        cols = [col_in or (max(widths[k::columns], default=0) + sample + 0.35) for k in range(columns)]
        for i, e in enumerate(entries):
            x = x_in + sum(cols[: i % columns])
            y = y_in - (i // columns) * row_in - row_in / 2
            kind, colour, label = e[:3]
            edge = e[3] if len(e) > 3 else None
            (x0, yc), (x1, _) = self.px(x, y), self.px(x + sample, y)
            if kind in ("line", "dash", "thin"):
                w = {"line": 2.2, "dash": 1.8, "thin": 0.8}[kind] * PX_PER_PT
                pts = [(x0, yc), (x1, yc)]
                (dashed_line(self.draw, pts, colour, w) if kind == "dash"
                 else self.draw.line(pts, fill=colour, width=round(w)))
            elif kind == "patch":
                self.draw.rectangle([x0, yc - 0.07 * DPI * SS, x1, yc + 0.07 * DPI * SS], fill=colour)
            elif kind != "none":
                marker(self.draw, (x0 + x1) / 2, yc, kind, 9 * PX_PER_PT, colour, edge or BLACK, 0.8 * PX_PER_PT,
                       e[4] if len(e) > 4 else (0.0, 1.0))
            self.text(x + sample + 0.08, y, label, size=size, anchor="lm")
        rows = (len(entries) + columns - 1) // columns
        return y_in - rows * row_in

    def png(self) -> bytes:
        out = self.im.reduce(SS) if SS > 1 else self.im
        buf = io.BytesIO()
        out.save(buf, format="PNG", compress_level=3)
        return buf.getvalue()

    def _repr_png_(self) -> bytes:  # shown as a picture in a notebook
        return self.png()


def dashed_line(draw, pts, colour, width, on=5.0, off=3.5) -> None:
    """A polyline drawn dashed: on/off lengths in multiples of the line width."""
    p = np.asarray(pts, dtype=float)
    if len(p) < 2:
        return
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    period, on_len = (on + off) * width, on * width
    for a in np.arange(0.0, s[-1], period):
        b = min(a + on_len, s[-1])
        inner = (s > a) & (s < b)
        xs = np.concatenate([[np.interp(a, s, p[:, 0])], p[inner, 0], [np.interp(b, s, p[:, 0])]])
        ys = np.concatenate([[np.interp(a, s, p[:, 1])], p[inner, 1], [np.interp(b, s, p[:, 1])]])
        draw.line(list(zip(xs, ys)), fill=colour, width=max(1, round(width)))


def marker(draw, x, y, kind, size_px, fill, edge=BLACK, edge_px=0.0, direction=(0.0, 1.0)) -> None:
    """A marker centred at pixel (x, y): "o" circle, "*" star, "^" triangle pointing along `direction` (dx, dy
    with y up), "x" cross (drawn in `fill`). size_px: its diameter."""
    r = size_px / 2
    ew = max(1, round(edge_px)) if edge_px else 0
    if kind == "o":
        draw.ellipse([x - r, y - r, x + r, y + r], fill=fill, outline=edge if ew else None, width=ew)
    elif kind == "x":
        w = max(1, round(size_px / 6))
        draw.line([(x - r, y - r), (x + r, y + r)], fill=fill, width=w)
        draw.line([(x - r, y + r), (x + r, y - r)], fill=fill, width=w)
    else:
        if kind == "*":
            ang = np.pi / 2 + np.arange(10) * np.pi / 5
            rad = np.where(np.arange(10) % 2 == 0, r * 1.25, r * 0.5)
        else:  # "^"
            base = math.atan2(direction[1], direction[0])
            ang = base + np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
            rad = np.full(3, r * 1.1)
        pts = list(zip(x + rad * np.cos(ang), y - rad * np.sin(ang)))
        draw.polygon(pts, fill=fill, outline=edge if ew else None, width=ew)


class Panel:
    """A rectangle of the canvas with data coordinates: xlim and ylim map onto its sides (y up)."""

    def __init__(self, canvas: Canvas, left, bottom, width, height, xlim, ylim):
        self.c, self.draw = canvas, canvas.draw
        self.box_in = (left, bottom, width, height)
        self.x0, self.y0 = canvas.px(left, bottom + height)  # top left, pixels
        self.x1, self.y1 = canvas.px(left + width, bottom)
        self.xlim, self.ylim = tuple(map(float, xlim)), tuple(map(float, ylim))

    def X(self, x):
        lo, hi = self.xlim
        return self.x0 + (np.asarray(x, dtype=float) - lo) / (hi - lo) * (self.x1 - self.x0)

    def Y(self, y):
        lo, hi = self.ylim
        return self.y1 - (np.asarray(y, dtype=float) - lo) / (hi - lo) * (self.y1 - self.y0)

    def pts(self, xs, ys) -> list[tuple[float, float]]:
        return list(zip(self.X(xs).tolist(), self.Y(ys).tolist()))

    def cell_px(self) -> float:
        """Pixels (of the drawing) per data unit along x."""
        return (self.x1 - self.x0) / (self.xlim[1] - self.xlim[0])

    # -------------------------------------------------------------------------------- marks
    def line(self, xs, ys, colour, width_pt=1.5, dash: bool = False, round_joints: bool = False) -> None:
        p = self.pts(xs, ys)
        if len(p) < 2:
            return
        w = width_pt * PX_PER_PT
        if dash:
            dashed_line(self.draw, p, colour, w)
        else:
            self.draw.line(p, fill=colour, width=max(1, round(w)), joint="curve" if round_joints else None)
            if round_joints:  # round caps
                r = w / 2
                for x, y in (p[0], p[-1]):
                    self.draw.ellipse([x - r, y - r, x + r, y + r], fill=colour)

    def rect(self, x0, y0, x1, y1, fill, outline=None, width_pt=0.0) -> None:
        """A box in data coordinates; outline drawn inside it (Pillow's rule)."""
        X0, X1 = sorted((float(self.X(x0)), float(self.X(x1))))
        Y0, Y1 = sorted((float(self.Y(y0)), float(self.Y(y1))))
        self.draw.rectangle([X0, Y0, max(X0, X1 - 1), max(Y0, Y1 - 1)], fill=fill, outline=outline,
                            width=max(1, round(width_pt * PX_PER_PT)) if outline else 0)

    def polygon(self, xs, ys, fill, outline=None, width_pt=0.0) -> None:
        self.draw.polygon(self.pts(xs, ys), fill=fill, outline=outline,
                          width=max(1, round(width_pt * PX_PER_PT)) if outline else 0)

    def marker(self, x, y, kind, size_pt, fill, edge=BLACK, edge_pt=0.8, direction=(0.0, 1.0)) -> None:
        marker(self.draw, float(self.X(x)), float(self.Y(y)), kind, size_pt * PX_PER_PT, fill, edge,
               edge_pt * PX_PER_PT, direction)

    def text(self, x, y, s, size=9, bold=False, colour=BLACK, anchor="mm", box: str | None = None) -> None:
        X, Y = float(self.X(x)), float(self.Y(y))
        if box:
            b = self.draw.multiline_textbbox((X, Y), s, font=font(size, bold), anchor=anchor)
            pad = 0.12 * size * PX_PER_PT
            self.draw.rectangle([b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad], fill=box)
        self.c.text(X, Y, s, size=size, bold=bold, colour=colour, anchor=anchor, inches=False)

    def image(self, rgb_rows: np.ndarray) -> None:
        """An (rows, cols, 3) uint8 picture filling the panel, first row at the top: cells as blocks when the
        panel has more pixels than cells, averaged when it has fewer."""
        from PIL import Image

        w, h = round(self.x1 - self.x0), round(self.y1 - self.y0)
        im = Image.fromarray(np.ascontiguousarray(rgb_rows, dtype=np.uint8), "RGB")
        small = im.width > w or im.height > h
        self.c.im.paste(im.resize((w, h), Image.BOX if small else Image.NEAREST), (round(self.x0), round(self.y0)))

    # -------------------------------------------------------------------------------- axes
    def frame(self, xlabel: str | None = None, ylabel: str | None = None, xticks=None, yticks=None,
              xticklabels=None, yticklabels=None, grid: str = "", box: bool = False, size: float = 10,
              ticklabel_size: float = 10, xlabels_shown: bool = True) -> None:
        """Axis lines (left and bottom; all four with box), ticks with labels, light grid lines, axis labels.
        xticks/yticks: values (None: round ones; [] none)."""
        d, tick = self.draw, 3.5 * PX_PER_PT
        lw = max(1, round(0.8 * PX_PER_PT))
        xt = nice_ticks(*self.xlim) if xticks is None else list(xticks)
        yt = nice_ticks(*self.ylim) if yticks is None else list(yticks)
        xl = xticklabels if xticklabels is not None else [tick_label(v, xt) for v in xt]
        yl = yticklabels if yticklabels is not None else [tick_label(v, yt) for v in yt]
        if "x" in grid:
            for X in self.X(xt):
                d.line([(X, self.y0), (X, self.y1)], fill=GRID, width=lw)
        if "y" in grid:
            for Y in self.Y(yt):
                d.line([(self.x0, Y), (self.x1, Y)], fill=GRID, width=lw)
        d.line([(self.x0, self.y1), (self.x1, self.y1)], fill=BLACK, width=lw)
        d.line([(self.x0, self.y0), (self.x0, self.y1)], fill=BLACK, width=lw)
        if box:
            d.line([(self.x0, self.y0), (self.x1, self.y0)], fill=BLACK, width=lw)
            d.line([(self.x1, self.y0), (self.x1, self.y1)], fill=BLACK, width=lw)
        for X, s in zip(self.X(xt), xl):
            d.line([(X, self.y1), (X, self.y1 + tick)], fill=BLACK, width=lw)
            if xlabels_shown:
                self.c.text(X, self.y1 + tick * 1.6, s, size=ticklabel_size, anchor="ma", inches=False)
        for Y, s in zip(self.Y(yt), yl):
            d.line([(self.x0 - tick, Y), (self.x0, Y)], fill=BLACK, width=lw)
            self.c.text(self.x0 - tick * 1.6, Y, s, size=ticklabel_size, anchor="rm", inches=False)
        if xlabel:
            gap = (tick * 1.6 + 1.45 * ticklabel_size * PX_PER_PT) if xlabels_shown else tick * 2
            self.c.text((self.x0 + self.x1) / 2, self.y1 + gap, xlabel, size=size, anchor="ma", inches=False)
        if ylabel:
            widest = max((d.textlength(part, font=font(ticklabel_size)) for s in yl for part in s.split("\n")),
                         default=0)
            self.c.text(self.x0 - tick * 2.6 - widest, (self.y0 + self.y1) / 2, ylabel, size=size, anchor="md",
                        rotate=True, inches=False)

    def title(self, text: str, size: float = 10.5) -> None:
        """Above the panel's top left corner."""
        self.c.text(self.x0, self.y0 - 0.05 * DPI * SS, text, size=size, anchor="ld", inches=False, spacing=1.3)

    def legend(self, entries: list[tuple], where: str = "lower right", size: float = 9) -> None:
        """A legend inside the panel, in one of its corners (or "center right")."""
        widths = [self.c.width(e[2], size) for e in entries]
        w_in = (max(widths, default=0) / (DPI * SS)) + 0.32 + 0.08
        h_in = 0.24 * len(entries)
        left, bottom, width, height = self.box_in
        x = left + width - w_in - 0.15 if "right" in where else left + 0.15
        y = {"lower": bottom + 0.12 + h_in, "upper": bottom + height - 0.12, "center": bottom + (height + h_in) / 2}[
            where.split()[0]]
        self.c.legend(x, y, entries, size=size)
