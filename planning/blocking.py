"""Which objects block which approach corridor (spec, "Blocking"), for all queries and bins at once.

The corridor of query q in bin k is the half-strip {p_q + t·u + s·n : t ≥ 0, |s| ≤ w}. An
object blocks it iff its footprint's interior meets the strip, decided exactly: discs by the
distance to the strip, rectangles by separating axes. Overlaps thinner than `eps` count as
touching, which never blocks.
"""

from __future__ import annotations

import numpy as np

from shelfpick.geometry import Disc, Piece, Rect


def _discs_block(p, u, n, w, pieces: list[tuple[int, Disc]], eps):
    c = np.array([[d.cx, d.cy] for _, d in pieces])          # (m, 2)
    r = np.array([d.r for _, d in pieces])                    # (m,)
    rel = c[None, None, :, :] - p[:, None, None, :]          # (nq, 1, m, 2)
    t = np.einsum("qkc,qkmc->qkm", u, rel)                    # (nq, B, m)
    s = np.einsum("qkc,qkmc->qkm", n, rel)
    dt = np.minimum(t, 0.0)
    ds = np.maximum(np.abs(s) - w[..., None], 0.0)
    reach = np.maximum(r - eps, 0.0)
    return dt * dt + ds * ds < reach * reach


def _rects_block(p, u, n, w, pieces: list[tuple[int, Rect]], eps):
    c = np.array([[q.cx, q.cy] for _, q in pieces])
    hx = np.array([q.hx for _, q in pieces])
    hy = np.array([q.hy for _, q in pieces])
    yaw = np.array([q.yaw for _, q in pieces])
    e1 = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)        # (m, 2)
    e2 = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)
    rel = c[None, None, :, :] - p[:, None, None, :]           # (nq, 1, m, 2)
    w = w[..., None]                                          # (nq, B, 1)

    def dot(a, b):
        return np.einsum("qkc,mc->qkm", a, b)

    u1, u2, n1, n2 = dot(u, e1), dot(u, e2), dot(n, e1), dot(n, e2)   # (nq, B, m)
    t = np.einsum("qkc,qkmc->qkm", u, rel)
    s = np.einsum("qkc,qkmc->qkm", n, rel)
    # corridor axes: the strip spans t in [0, inf) and s in [-w, w]
    ru = hx * np.abs(u1) + hy * np.abs(u2)
    rn = hx * np.abs(n1) + hy * np.abs(n2)
    separated = (t + ru <= eps) | (s - rn >= w - eps) | (s + rn <= -w + eps)
    # rectangle axes: the strip's projection is [-w|n·e|, w|n·e|], stretched to +inf when
    # u·e > 0 and to -inf when u·e < 0
    flat = rel[:, 0]                                          # (nq, m, 2)
    for e, half, ue, ne in ((e1, hx, u1, n1), (e2, hy, u2, n2)):
        m_rel = np.einsum("qmc,mc->qm", flat, e)[:, None, :]  # (nq, 1, m)
        spread = w * np.abs(ne)
        below = (m_rel + half <= -spread + eps) & (ue >= 0)
        above = (m_rel - half >= spread - eps) & (ue <= 0)
        separated |= below | above
    return ~separated


def blocking_matrix(positions: np.ndarray, angles: np.ndarray, half_widths: np.ndarray,
                    footprints: list[list[Piece]], eps: float) -> np.ndarray:
    """B[q, k, i]: object i blocks bin k of query q (never i == q).

    positions (n, 2) of the queries, angles and half_widths (n, bins) of their corridors,
    footprints[i] the pieces of object i.
    """
    nq, bins = angles.shape
    u = np.stack([np.cos(angles), np.sin(angles)], axis=-1)   # (nq, B, 2)
    nrm = np.stack([-np.sin(angles), np.cos(angles)], axis=-1)
    out = np.zeros((nq, bins, len(footprints)), dtype=bool)
    discs = [(i, pc) for i, f in enumerate(footprints) for pc in f if isinstance(pc, Disc)]
    rects = [(i, pc) for i, f in enumerate(footprints) for pc in f if isinstance(pc, Rect)]
    for pieces, test in ((discs, _discs_block), (rects, _rects_block)):
        if not pieces:
            continue
        owners = np.array([i for i, _ in pieces])
        hit = test(positions, u, nrm, half_widths, pieces, eps)    # (nq, B, m)
        # a footprint of several pieces blocks when any piece does
        for col, owner in enumerate(owners):
            out[:, :, owner] |= hit[:, :, col]
    idx = np.arange(min(nq, len(footprints)))
    out[idx, :, idx] = False
    return out
