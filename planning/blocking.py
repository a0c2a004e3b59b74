"""Which objects block which approach corridor (spec, "Blocking"), for all queries and bins at once.

The corridor of query q in bin k is the half-strip {p_q + t·u + s·n : t ≥ 0, |s| ≤ w}. An
object blocks it iff its footprint's interior meets the strip, decided exactly: discs by the
distance to the strip, rectangles by separating axes. Overlaps thinner than `eps` count as
touching, which never blocks. Arrays are laid out (query, bin, piece) and built from x/y
components, which is several times faster than einsum at these sizes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from shelfpick.geometry import Disc, Piece, Rect

Floats = NDArray[np.float64]
Flags = NDArray[np.bool_]


def _frame(p: Floats, centres: Floats) -> tuple[Floats, Floats]:
    """Piece centres relative to each query: two (nq, 1, m) arrays."""
    return (centres[None, None, :, 0] - p[:, None, None, 0], centres[None, None, :, 1] - p[:, None, None, 1])


def _discs_block(p: Floats, ux: Floats, uy: Floats, w: Floats, pieces: list[Disc], eps: float) -> Flags:
    rx, ry = _frame(p, np.array([[d.cx, d.cy] for d in pieces]))
    r = np.array([d.r for d in pieces])
    t = ux * rx + uy * ry  # along the corridor
    s = uy * rx - ux * ry  # across it (n = (-uy, ux), sign irrelevant)
    dt = np.minimum(t, 0.0)
    ds = np.maximum(np.abs(s) - w, 0.0)
    reach = np.maximum(r - eps, 0.0)
    blocked: Flags = dt * dt + ds * ds < reach * reach
    return blocked


def _rects_block(p: Floats, ux: Floats, uy: Floats, w: Floats, pieces: list[Rect], eps: float) -> Flags:
    rx, ry = _frame(p, np.array([[q.cx, q.cy] for q in pieces]))
    hx = np.array([q.hx for q in pieces])
    hy = np.array([q.hy for q in pieces])
    yaw = np.array([q.yaw for q in pieces])
    c, s_ = np.cos(yaw), np.sin(yaw)  # e1 = (c, s), e2 = (-s, c)
    nx, ny = -uy, ux
    u1, u2 = ux * c + uy * s_, -ux * s_ + uy * c  # u·e1, u·e2: (nq, B, m)
    n1, n2 = nx * c + ny * s_, -nx * s_ + ny * c
    t = ux * rx + uy * ry
    s = nx * rx + ny * ry
    # corridor axes: the strip spans t in [0, inf) and s in [-w, w]
    ru = hx * np.abs(u1) + hy * np.abs(u2)
    rn = hx * np.abs(n1) + hy * np.abs(n2)
    separated = (t + ru <= eps) | (s - rn >= w - eps) | (s + rn <= -w + eps)
    # rectangle axes: the strip's projection is [-w|n·e|, w|n·e|], stretched to +inf when
    # u·e > 0 and to -inf when u·e < 0
    for m_rel, half, ue, ne in ((rx * c + ry * s_, hx, u1, n1), (-rx * s_ + ry * c, hy, u2, n2)):
        spread = w * np.abs(ne)
        separated |= (m_rel + half <= -spread + eps) & (ue >= 0)
        separated |= (m_rel - half >= spread - eps) & (ue <= 0)
    blocked: Flags = ~separated
    return blocked


def blocking_matrix(
    positions: Floats,
    angles: Floats,
    half_widths: Floats,
    footprints: list[list[Piece]],
    eps: float,
    owners: NDArray[np.intp] | None = None,
) -> Flags:
    """B[r, k, i]: object i blocks corridor k of query row r (never its own object).

    positions (rows, 2) of the queries, angles and half_widths (rows, k) of their corridors,
    footprints[i] the pieces of object i; owners[r] is the object query row r belongs to
    (default: row r is object r).
    """
    nq, bins = angles.shape
    ux, uy = np.cos(angles)[..., None], np.sin(angles)[..., None]  # (nq, B, 1)
    w = half_widths[..., None]
    out = np.zeros((nq, bins, len(footprints)), dtype=bool)
    tests: tuple[tuple[type[Piece], Callable[..., Flags]], ...] = ((Disc, _discs_block), (Rect, _rects_block))
    for kind, test in tests:
        owned = [(i, pc) for i, f in enumerate(footprints) for pc in f if isinstance(pc, kind)]
        if not owned:
            continue
        hit = test(positions, ux, uy, w, [pc for _, pc in owned], eps)  # (nq, B, m)
        # a footprint of several pieces blocks when any piece does
        for col, (owner, _) in enumerate(owned):
            out[:, :, owner] |= hit[:, :, col]
    rows = np.arange(nq)
    out[rows, :, rows if owners is None else owners] = False
    return out


def rects_block(positions: Floats, angles: Floats, half_widths: Floats, rects: list[Rect], eps: float) -> Flags:
    """W[r, k]: corridor k of query row r meets the interior of any of `rects` (fixed
    obstacles that belong to no object: the shelf's walls)."""
    if not rects:
        return np.zeros(angles.shape, dtype=bool)
    ux, uy = np.cos(angles)[..., None], np.sin(angles)[..., None]
    hit = _rects_block(positions, ux, uy, half_widths[..., None], rects, eps)  # (nq, B, m)
    flags: Flags = np.any(hit, axis=-1)
    return flags
