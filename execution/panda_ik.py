"""Closed-form inverse kinematics of the Franka Panda, with the seventh joint as the free parameter.

Why closed form: an iterative solver from random seeds finds one answer per seed, near the seed,
and costs a few milliseconds each; the geometry of the Panda gives every answer for a given
q7 in microseconds, so a sweep over q7 lists all the arm's branches at once and the caller
picks the one it wants (nearest to where the arm is, free of collisions).

The arm in the modified Denavit-Hartenberg convention (Craig): T(i-1, i) = Rx(alpha) Tx(a)
Rz(q_i) Tz(d), with the flange 0.107 m along joint 7's axis. With q7 fixed, frame 6 follows from
the flange pose. Joints 5 and 6 meet at the wrist point O6; the shoulder joints 1-3 meet at O2.
The points O2, O4, O6 and joint 5's axis lie in one plane (normal to joint 4's axis), and |O2 O4|
is fixed: these two conditions give a quadratic in the wrist angles (q6, q5), after which q4
follows from where O2 lies in frame 4 and q1..q3 are the ZYZ angles of the shoulder's rotation.
Up to eight answers per q7; each is checked by forward kinematics.

Everything here is in the arm's base frame (panda_link0) and about the flange (panda_link8).
"""

from __future__ import annotations

import numpy as np

# (a_{i-1}, d_i, alpha_{i-1}) of joints 1..7, then the flange
DH = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
)
FLANGE_D = 0.107
SHOULDER = np.array([0.0, 0.0, 0.333])  # O2: joints 1, 2 and 3 meet here
UPPER = (0.316, 0.0825)  # O2 to O4: along joint 3's axis, then across to joint 4
FORE = (0.384, 0.0825)  # O4 to the wrist point O6
HAND = 0.088  # O6 to joint 7's axis


def _link(a: float, d: float, alpha: float, q: np.ndarray) -> np.ndarray:
    """(m, 4, 4) transforms Rx(alpha) Tx(a) Rz(q) Tz(d) for the angles q (m,)."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    c, s = np.cos(q), np.sin(q)
    t = np.zeros((len(q), 4, 4))
    t[:, 0, 0], t[:, 0, 1], t[:, 0, 3] = c, -s, a
    t[:, 1, 0], t[:, 1, 1], t[:, 1, 2], t[:, 1, 3] = s * ca, c * ca, -sa, -sa * d
    t[:, 2, 0], t[:, 2, 1], t[:, 2, 2], t[:, 2, 3] = s * sa, c * sa, ca, ca * d
    t[:, 3, 3] = 1.0
    return t


# the chain's constant parts, joints 1..7 then the flange (a fixed joint at 0)
_A = np.array([a for a, _, _ in DH] + [0.0])
_D = np.array([d for _, d, _ in DH] + [FLANGE_D])
_CA = np.array([np.cos(alpha) for _, _, alpha in DH] + [1.0])
_SA = np.array([np.sin(alpha) for _, _, alpha in DH] + [0.0])


def flange_fk(q: np.ndarray) -> np.ndarray:
    """Flange poses (m, 4, 4) of configurations q (m, 7), or (4, 4) of one configuration (7,).

    All eight links of all configurations are built at once and multiplied pairwise (three
    batched products instead of eight): the same chain as `_link` joint by joint, the
    products grouped differently (a rounding apart, far below the checks' 1e-9)."""
    q = np.asarray(q, float)
    one = q.ndim == 1
    qs = np.atleast_2d(q)
    angles = np.concatenate((qs, np.zeros((len(qs), 1))), axis=1)
    c, s = np.cos(angles), np.sin(angles)
    t = np.zeros((len(qs), 8, 4, 4))
    t[..., 0, 0], t[..., 0, 1], t[..., 0, 3] = c, -s, _A
    t[..., 1, 0], t[..., 1, 1], t[..., 1, 2], t[..., 1, 3] = s * _CA, c * _CA, -_SA, -_SA * _D
    t[..., 2, 0], t[..., 2, 1], t[..., 2, 2], t[..., 2, 3] = s * _SA, c * _SA, _CA, _CA * _D
    t[..., 3, 3] = 1.0
    while t.shape[1] > 1:
        t = t[:, 0::2] @ t[:, 1::2]
    t = t[:, 0]
    return t[0] if one else t


def _wrap(q: np.ndarray, lo, hi) -> np.ndarray:
    """The angle's representative in [lo, lo + 2 pi), NaN where that lies above hi (lo and hi
    scalars, or one per column of q)."""
    w = lo + np.mod(q - lo, 2 * np.pi)
    return np.where(w <= hi + 1e-12, np.minimum(w, hi), np.nan)


def _inv(t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    rt = np.swapaxes(t[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


# joint 7's frame from the flange's (a fixed offset along the axis)
_FLANGE_INV = _inv(_link(0.0, FLANGE_D, 0.0, np.zeros(1)))[0]


def flange_ik(
    target: np.ndarray, q7: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = 1e-9
) -> np.ndarray:
    """Every configuration (k, 7) within the joint limits whose flange is at `target` (4x4, base
    frame) with q7 one of the given values, checked by forward kinematics to `tol` (metres, and
    the rotation matrix's entries)."""
    q7 = np.atleast_1d(np.asarray(q7, float))
    sols, _ = flange_ik_batch(np.broadcast_to(target, (len(q7), 4, 4)), q7, lower, upper, tol)
    return sols


def flange_ik_batch(
    targets: np.ndarray, q7: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray]:
    """`flange_ik` for pairs (targets[i], q7[i]) at once: the configurations (k, 7) and, for
    each, the index i of the pair it solves (a straight line's waypoints in one call)."""
    sols, which, _ = flange_ik_rows(targets, q7, lower, upper, tol)
    return sols, which


def flange_ik_rows(
    targets: np.ndarray, q7: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`flange_ik_batch`, with each configuration's branch (0-7: t root, q6 branch, shoulder
    sign) beside its pair index. The answers are listed branch by branch, pair by pair within
    a branch, so two calls' answers merge into the one call's order over both (`PlanningWorld.ik`)."""
    q7 = _wrap(np.asarray(q7, float), lower[6], upper[6])
    keep = ~np.isnan(q7)
    q7, targets, index = q7[keep], np.asarray(targets, float)[keep], np.flatnonzero(keep)
    if len(q7) == 0:
        return np.zeros((0, 7)), np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    t07 = targets @ _FLANGE_INV
    t06 = t07 @ _inv(_link(*DH[6], q7))
    r6, o6 = t06[:, :3, :3], t06[:, :3, 3]
    p = np.einsum("mji,mj->mi", r6, SHOULDER - o6)  # O2 seen from O6, in frame 6
    l24 = UPPER[0] ** 2 + UPPER[1] ** 2
    l46 = FORE[0] ** 2 + FORE[1] ** 2
    pp = np.einsum("mi,mi->m", p, p)
    k = (l46 + pp - l24) / 2
    # L46^2 t^2 + 2 d5 K t + K^2 - a5^2 |p|^2 = 0, t = O2's coordinate along joint 5's axis
    d5, a5 = FORE
    disc = (2 * d5 * k) ** 2 - 4 * l46 * (k**2 - a5**2 * pp)
    root = np.sqrt(np.where(disc >= 0, disc, np.nan))
    r = np.hypot(p[:, 0], p[:, 1])
    phi = np.arctan2(p[:, 1], p[:, 0])
    # the four (t root, q6 branch) answers side by side, (4, m) rows flattened: one numpy call per
    # step for all of them (the arrays are small; calls, not arithmetic, are what cost)
    t = np.stack([(-2 * d5 * k + sign_t * root) / (2 * l46) for sign_t in (1.0, 1.0, -1.0, -1.0)])
    ratio = np.where(np.abs(t) <= r, t / np.where(r > 0, r, 1.0), np.nan)
    base = np.arcsin(ratio)
    q6 = (np.stack([base[0], np.pi - base[1], base[2], np.pi - base[3]]) - phi).ravel()
    t, p4, k4, t06_4 = t.ravel(), np.tile(p, (4, 1)), np.tile(k, 4), np.tile(t06, (4, 1, 1))
    c6, s6 = np.cos(q6), np.sin(q6)
    px = c6 * p4[:, 0] - s6 * p4[:, 1]
    sigma = np.where(k4 + d5 * t >= 0, 1.0, -1.0)
    q5 = np.arctan2(sigma * p4[:, 2], sigma * px)
    t46 = _link(*DH[4], q5) @ _link(*DH[5], q6)
    t04 = t06_4 @ _inv(t46)
    u = np.einsum("mji,mj->mi", t04[:, :3, :3], SHOULDER - t04[:, :3, 3])
    q4 = np.arctan2(-UPPER[0], -UPPER[1]) - np.arctan2(u[:, 1], u[:, 0])
    # R03 = R04 Rz(-q4) Rx(-pi/2) = Rz(q1) Ry(q2) Rz(q3)
    r34 = _link(*DH[3], q4)[:, :3, :3]
    r03 = t04[:, :3, :3] @ np.swapaxes(r34, 1, 2)
    sb = np.hypot(r03[:, 0, 2], r03[:, 1, 2])
    q7_4 = np.tile(q7, 4)
    sols = []
    for sign_b in (1.0, -1.0):
        q2 = np.arctan2(sign_b * sb, r03[:, 2, 2])
        q1 = np.arctan2(sign_b * r03[:, 1, 2], sign_b * r03[:, 0, 2])
        q3 = np.arctan2(sign_b * r03[:, 2, 1], -sign_b * r03[:, 2, 0])
        sols.append(np.stack([q1, q2, q3, q4, q5, q6, q7_4], axis=1).reshape(4, len(q7), 7))
    # in the order (t root, q6 branch, shoulder sign), each block one row per target
    sols = list(np.stack(sols, axis=1).reshape(8, len(q7), 7))
    cand = np.concatenate(sols)
    which = np.tile(index, len(sols))
    branch = np.repeat(np.arange(len(sols)), len(index))
    cand = _wrap(cand, np.asarray(lower, float), np.asarray(upper, float))  # every joint at once, element by element
    ok = ~np.isnan(cand).any(axis=1)
    cand, which, branch = cand[ok], which[ok], branch[ok]
    if len(cand) == 0:
        return cand, which, branch
    goal = np.asarray(targets)[np.searchsorted(index, which)]
    err = np.abs(flange_fk(cand) - goal).reshape(len(cand), -1).max(axis=1)
    good = err <= tol
    return cand[good], which[good], branch[good]
