"""The built-in procedural prints: what a snack box or a can on a real shelf looks like to a camera.

A print is drawn on the object's net (uv_layout.py) so that its parts land where a carton's
would: a white label with rows of text-like dashes and a logo on the face towards the robot,
bands that run round the object, solid blocks on any face. Several colours per object; with
`keep_main_colour` the object's palette colour stays the ground and keeps at least the drawn
share of the surface (an element that would take more is left out), so colour still says
roughly which object is which; without it every colour is drawn at random. Everything drawn
comes from the generator passed in: same generator state, same print.
"""

from __future__ import annotations

import numpy as np

from shelfpick.config import PrintConfig, Span
from shelfpick.execution.uv_layout import Net, Rect


def _uniform(rng: np.random.Generator, span: Span) -> float:
    return float(rng.uniform(span.lo, span.hi))


def _count(rng: np.random.Generator, span) -> int:
    return int(rng.integers(span.lo, span.hi + 1))


def _accent(rng: np.random.Generator, ground: np.ndarray, cfg: PrintConfig) -> np.ndarray:
    """A colour far enough from the ground to read as another colour."""
    draws = rng.uniform(0.0, 1.0, (cfg.colour_tries, 3))
    dist = np.linalg.norm(draws - ground, axis=1)
    far = np.flatnonzero(dist >= cfg.min_colour_distance)
    return draws[far[0]] if far.size else draws[int(np.argmax(dist))]


def _front(net: Net) -> Rect:
    """The part of the surface facing the robot: a box's front face, the middle half of a round band."""
    if "front" in net.faces:
        return net.faces["front"]
    x, y, w, h = net.faces["side"]
    return (x + w / 4, y, w / 2, h)


def _band(net: Net) -> Rect:
    """The band of side faces round the object."""
    rects = [net.faces[s] for s in net.sides]
    x0, y0 = min(r[0] for r in rects), min(r[1] for r in rects)
    x1 = max(r[0] + r[2] for r in rects)
    return (x0, y0, x1 - x0, rects[0][3])


def _sub(rng: np.random.Generator, rect: Rect, w_share: float, h_share: float) -> Rect:
    """A rectangle of the given shares of `rect`, at a random place inside it."""
    x, y, w, h = rect
    sw, sh = w * w_share, h * h_share
    return (x + rng.uniform(0, w - sw), y + rng.uniform(0, h - sh), sw, sh)


class _Canvas:
    def __init__(self, net: Net, shape: tuple[int, int], ground: np.ndarray, min_share: float):
        self.net, self.ground, self.min_share = net, ground, min_share
        self.img = np.empty((*shape, 3), dtype=np.float64)
        self.img[:] = ground
        self.worn = np.zeros(shape, dtype=bool)  # pixels some face wears (the spare is not counted)
        for rect in net.faces.values():
            r0, r1, c0, c1 = net.pixels(rect, shape)
            self.worn[r0:r1, c0:c1] = True
        self.is_ground = self.worn.copy()

    def paint(self, mask: np.ndarray, colour) -> bool:
        """Paint where `mask` is, unless that leaves the ground less than its share of the surface."""
        mask = mask & self.worn
        left = self.is_ground & ~mask
        if left.sum() < self.min_share * self.worn.sum():
            return False
        self.img[mask] = colour
        self.is_ground = left
        return True

    def rect_mask(self, rect: Rect) -> np.ndarray:
        r0, r1, c0, c1 = self.net.pixels(rect, self.is_ground.shape)
        m = np.zeros(self.is_ground.shape, dtype=bool)
        m[r0:r1, c0:c1] = True
        return m

    def disc_mask(self, cx: float, cy: float, radius: float, inner: float = 0.0) -> np.ndarray:
        h, w = self.is_ground.shape
        rows, cols = np.mgrid[0:h, 0:w]
        x = (cols + 0.5) / w * self.net.width
        y = (rows + 0.5) / h * self.net.height
        d = np.hypot(x - cx, y - cy)
        return (d <= radius) & (d >= inner)


def _label(canvas: _Canvas, rng: np.random.Generator, cfg: PrintConfig) -> None:
    lab = cfg.label
    rect = _sub(rng, _front(canvas.net), _uniform(rng, lab.size), _uniform(rng, lab.size))
    if not canvas.paint(canvas.rect_mask(rect), lab.colour):
        return
    x, y, w, h = rect
    mx, my = x + w * lab.margin, y + h * lab.margin
    mw, mh = w * (1 - 2 * lab.margin), h * (1 - 2 * lab.margin)
    rows = _count(rng, lab.marks)
    if rows == 0:
        return
    pitch = mh / rows
    marks = np.zeros(canvas.is_ground.shape, dtype=bool)
    for i in range(rows):
        row_h = min(h * _uniform(rng, lab.mark_height), pitch)
        top = my + i * pitch + (pitch - row_h) / 2
        pos = mx
        while pos < mx + mw:
            length = min(row_h * _uniform(rng, lab.dash), mx + mw - pos)
            marks |= canvas.rect_mask((pos, top, length, row_h))
            pos += length + row_h * lab.gap
    # the marks sit on the label, which is no longer ground: they never cost the ground its share
    canvas.img[marks & canvas.worn] = lab.mark_colour


def _logo(canvas: _Canvas, rng: np.random.Generator, cfg: PrintConfig, colour) -> None:
    x, y, w, h = _front(canvas.net)
    radius = min(w, h) * _uniform(rng, cfg.logo.size) / 2
    cx, cy = x + rng.uniform(radius, w - radius), y + rng.uniform(radius, h - radius)
    inner = radius * cfg.logo.ring_inner if rng.uniform() < cfg.logo.ring_probability else 0.0
    canvas.paint(canvas.disc_mask(cx, cy, radius, inner), colour)


def _stripes(canvas: _Canvas, rng: np.random.Generator, cfg: PrintConfig, accents: list[np.ndarray]) -> None:
    x, y, w, h = _band(canvas.net)
    for _ in range(_count(rng, cfg.stripes.count)):
        sh = h * _uniform(rng, cfg.stripes.width)
        top = y + rng.uniform(0, h - sh)
        canvas.paint(canvas.rect_mask((x, top, w, sh)), accents[int(rng.integers(len(accents)))])


def _blocks(canvas: _Canvas, rng: np.random.Generator, cfg: PrintConfig, accents: list[np.ndarray]) -> None:
    faces = list(canvas.net.faces.values())
    for _ in range(_count(rng, cfg.blocks.count)):
        face = faces[int(rng.integers(len(faces)))]
        rect = _sub(rng, face, _uniform(rng, cfg.blocks.size), _uniform(rng, cfg.blocks.size))
        canvas.paint(canvas.rect_mask(rect), accents[int(rng.integers(len(accents)))])


def image_shape(net: Net, cfg: PrintConfig) -> tuple[int, int]:
    """Rows and columns of a print on `net`: `pixels_per_m`, capped at `max_side_px` per side."""
    scale = min(cfg.pixels_per_m, cfg.max_side_px / max(net.width, net.height))
    return max(1, round(net.height * scale)), max(1, round(net.width * scale))


def procedural_print(net: Net, main_colour, cfg: PrintConfig, rng: np.random.Generator) -> np.ndarray:
    """An RGB uint8 print for an object whose surface is laid out as `net`."""
    ground = np.asarray(main_colour, dtype=np.float64) if cfg.keep_main_colour else rng.uniform(0.0, 1.0, 3)
    min_share = _uniform(rng, cfg.main_share) if cfg.keep_main_colour else 0.0
    accents = [_accent(rng, ground, cfg) for _ in range(max(1, _count(rng, cfg.colours)))]
    canvas = _Canvas(net, image_shape(net, cfg), ground, min_share)
    # the background first, the label and logo printed over it
    if rng.uniform() < cfg.stripes.probability:
        _stripes(canvas, rng, cfg, accents)
    if rng.uniform() < cfg.blocks.probability:
        _blocks(canvas, rng, cfg, accents)
    if rng.uniform() < cfg.label.probability:
        _label(canvas, rng, cfg)
    if rng.uniform() < cfg.logo.probability:
        _logo(canvas, rng, cfg, accents[0])
    return np.clip(np.rint(canvas.img * 255.0), 0, 255).astype(np.uint8)
