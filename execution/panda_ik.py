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

Why compiled (numba, IEEE arithmetic, no fastmath): the arrays are small (a q7 sweep is 120
pairs, a line a few dozen waypoints), so vectorised numpy spent nearly all of a call's 1.2 ms
in per-call overhead; one loop per pair computes the same formulas, in the same order, in
microseconds. The machine code is cached beside this module (`cache=True`), so it is compiled
once per machine, not per process (docs/planning-world.md, "Compiled closed-form IK").
"""

from __future__ import annotations

import math

import numba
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


# the chain's constant parts, joints 1..7 then the flange (a fixed joint at 0)
_A = np.array([a for a, _, _ in DH] + [0.0])
_D = np.array([d for _, d, _ in DH] + [FLANGE_D])
_CA = np.array([np.cos(alpha) for _, _, alpha in DH] + [1.0])
_SA = np.array([np.sin(alpha) for _, _, alpha in DH] + [0.0])
# the same, one row (a, d, cos alpha, sin alpha) per link, joints 1..7 then the flange: a link
# passed as its row, not its index, keeps `_link` one compiled function (numba compiles one per
# literal integer argument); the line's Newton steps (`line_newton`) walk the same rows
CHAIN = np.stack((_A, _D, _CA, _SA), axis=1)
_L24 = UPPER[0] ** 2 + UPPER[1] ** 2
_L46 = FORE[0] ** 2 + FORE[1] ** 2
_Q4_OFFSET = float(np.arctan2(-UPPER[0], -UPPER[1]))  # where O2 lies in frame 4 at q4 = 0
# the four (t root, q6 branch) answers: the root's sign, and whether q6 is pi - arcsin
_ROOT_SIGN = (1.0, 1.0, -1.0, -1.0)
_MIRRORED = (False, True, False, True)
_WRAP_SLACK = 1e-12  # how far above a joint's upper limit an angle may round and still count as at it
# branches per pair: (t root, q6 branch) times the shoulder's two signs
BRANCHES = 8


@numba.njit(cache=True)
def _link(link: np.ndarray, q: float, out: np.ndarray) -> None:
    """The transform Rx(alpha) Tx(a) Rz(q) Tz(d) of the link (a row of `CHAIN`) into out (4, 4)."""
    c, s = math.cos(q), math.sin(q)
    a, d, ca, sa = link[0], link[1], link[2], link[3]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = c, -s, 0.0, a
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = s * ca, c * ca, -sa, -sa * d
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = s * sa, c * sa, ca, ca * d
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@numba.njit(cache=True)
def _mul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@numba.njit(cache=True)
def _inv(t: np.ndarray, out: np.ndarray) -> None:
    """The inverse of a rigid transform into out: R^T, -R^T o."""
    for i in range(3):
        acc = 0.0
        for j in range(3):
            out[i, j] = t[j, i]
            acc += t[j, i] * t[j, 3]
        out[i, 3] = -acc
        out[3, i] = 0.0
    out[3, 3] = 1.0


@numba.njit(cache=True)
def _fk(q: np.ndarray, links: np.ndarray, out: np.ndarray) -> None:
    """The flange pose of configuration q (7,) into out (4, 4): the eight links multiplied
    pairwise, ((01)(23))((45)(67)), as the vectorised version before grouped them (links is
    scratch, (12, 4, 4))."""
    for j in range(7):
        _link(CHAIN[j], q[j], links[j])
    _link(CHAIN[7], 0.0, links[7])
    for j in range(4):
        _mul(links[2 * j], links[2 * j + 1], links[8 + j])
    _mul(links[8], links[9], links[0])
    _mul(links[10], links[11], links[1])
    _mul(links[0], links[1], out)


@numba.njit(cache=True)
def _fk_many(qs: np.ndarray) -> np.ndarray:
    out = np.empty((len(qs), 4, 4))
    links = np.empty((12, 4, 4))
    for m in range(len(qs)):
        _fk(qs[m], links, out[m])
    return out


def flange_fk(q: np.ndarray) -> np.ndarray:
    """Flange poses (m, 4, 4) of configurations q (m, 7), or (4, 4) of one configuration (7,)."""
    q = np.asarray(q, float)
    out = _fk_many(np.array(np.atleast_2d(q), dtype=np.float64, order="C"))
    return out[0] if q.ndim == 1 else out


@numba.njit(cache=True)
def _wrap(q: float, lo: float, hi: float) -> float:
    """The angle's representative in [lo, lo + 2 pi), NaN where that lies above hi."""
    w = lo + (q - lo) % (2 * math.pi)
    if w <= hi + _WRAP_SLACK:
        return min(w, hi)
    return math.nan


@numba.njit(cache=True)
def _solve_pair(target: np.ndarray, q7: float, scratch: np.ndarray, out: np.ndarray) -> None:
    """The eight candidate configurations of one (flange pose, q7) pair into out (8, 7), NaN
    where a branch has no answer; not yet wrapped into the limits nor checked (scratch is
    (8, 4, 4))."""
    link, inv, t07, t06, t46, t04 = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5]
    _link(CHAIN[7], 0.0, link)
    _inv(link, inv)
    _mul(target, inv, t07)
    _link(CHAIN[6], q7, link)
    _inv(link, inv)
    _mul(t07, inv, t06)
    # O2 seen from O6, in frame 6
    p0 = p1 = p2 = 0.0
    for j in range(3):
        v = SHOULDER[j] - t06[j, 3]
        p0 += t06[j, 0] * v
        p1 += t06[j, 1] * v
        p2 += t06[j, 2] * v
    pp = p0 * p0 + p1 * p1 + p2 * p2
    k = (_L46 + pp - _L24) / 2
    # L46^2 t^2 + 2 d5 K t + K^2 - a5^2 |p|^2 = 0, t = O2's coordinate along joint 5's axis
    d5, a5 = FORE
    disc = (2 * d5 * k) ** 2 - 4 * _L46 * (k**2 - a5**2 * pp)
    root = math.sqrt(disc) if disc >= 0 else math.nan
    r = math.hypot(p0, p1)
    phi = math.atan2(p1, p0)
    for b in range(4):
        t = (-2 * d5 * k + _ROOT_SIGN[b] * root) / (2 * _L46)
        ratio = t / (r if r > 0 else 1.0) if abs(t) <= r else math.nan
        if math.isnan(ratio):  # no answer on this (root, branch): both shoulder signs NaN
            out[2 * b, :] = math.nan
            out[2 * b + 1, :] = math.nan
            continue
        base = math.asin(ratio)
        q6 = ((math.pi - base) if _MIRRORED[b] else base) - phi
        c6, s6 = math.cos(q6), math.sin(q6)
        px = c6 * p0 - s6 * p1
        sigma = 1.0 if k + d5 * t >= 0 else -1.0
        q5 = math.atan2(sigma * p2, sigma * px)
        _link(CHAIN[4], q5, link)
        _link(CHAIN[5], q6, scratch[6])
        _mul(link, scratch[6], t46)
        _inv(t46, inv)
        _mul(t06, inv, t04)
        u0 = u1 = 0.0
        for j in range(3):
            v = SHOULDER[j] - t04[j, 3]
            u0 += t04[j, 0] * v
            u1 += t04[j, 1] * v
        q4 = _Q4_OFFSET - math.atan2(u1, u0)
        # R03 = R04 Rz(-q4) Rx(-pi/2) = Rz(q1) Ry(q2) Rz(q3)
        r34 = scratch[7]
        _link(CHAIN[3], q4, r34)
        r02 = r12 = r20 = r21 = r22 = 0.0
        for c in range(3):
            r02 += t04[0, c] * r34[2, c]
            r12 += t04[1, c] * r34[2, c]
            r20 += t04[2, c] * r34[0, c]
            r21 += t04[2, c] * r34[1, c]
            r22 += t04[2, c] * r34[2, c]
        sb = math.hypot(r02, r12)
        for side in range(2):
            sign_b = 1.0 if side == 0 else -1.0
            row = out[2 * b + side]
            row[0] = math.atan2(sign_b * r12, sign_b * r02)
            row[1] = math.atan2(sign_b * sb, r22)
            row[2] = math.atan2(sign_b * r21, -sign_b * r20)
            row[3], row[4], row[5], row[6] = q4, q5, q6, q7


@numba.njit(cache=True)
def _ik_rows(
    targets: np.ndarray, q7: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = len(q7)
    cand = np.empty((BRANCHES, n, 7))
    good = np.zeros((BRANCHES, n), dtype=np.bool_)
    scratch = np.empty((8, 4, 4))
    links = np.empty((12, 4, 4))
    pose = np.empty((4, 4))
    rows = np.empty((BRANCHES, 7))
    for i in range(n):
        q7i = _wrap(q7[i], lower[6], upper[6])
        if math.isnan(q7i):
            continue
        _solve_pair(targets[i], q7i, scratch, rows)
        for b in range(BRANCHES):
            ok = True
            for j in range(7):
                cand[b, i, j] = _wrap(rows[b, j], lower[j], upper[j])
                ok = ok and not math.isnan(cand[b, i, j])
            if not ok:
                continue
            _fk(cand[b, i], links, pose)
            within = True  # every entry within tol (a NaN is not)
            for x in range(4):
                for y in range(4):
                    within = within and abs(pose[x, y] - targets[i, x, y]) <= tol
            good[b, i] = within
    count = 0
    for b in range(BRANCHES):
        for i in range(n):
            count += good[b, i]
    sols = np.empty((count, 7))
    which = np.empty(count, dtype=np.int64)
    branch = np.empty(count, dtype=np.int64)
    m = 0
    for b in range(BRANCHES):
        for i in range(n):
            if good[b, i]:
                sols[m] = cand[b, i]
                which[m], branch[m] = i, b
                m += 1
    return sols, which, branch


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
    a branch, so two calls' answers merge into the one call's order over both (`PlanningWorld.ik`).

    Every argument is copied to a writable C-ordered float array first: the compiled kernel is
    then one specialisation, compiled once (a broadcast or read-only array would be another)."""
    q7 = np.array(q7, dtype=np.float64, ndmin=1)
    targets = np.array(np.broadcast_to(targets, (len(q7), 4, 4)), dtype=np.float64, order="C")
    lower = np.array(lower, dtype=np.float64)
    upper = np.array(upper, dtype=np.float64)
    return _ik_rows(targets, q7, lower, upper, float(tol))


def compile_kernels() -> None:
    """Compiles the kernels now, or loads them from the on-disk cache, instead of at the first
    IK call: `make setup` runs it, so a fresh clone's first plan and its test processes load
    the machine code instead of each compiling it (about 10 s; docs/planning-world.md)."""
    flange_ik_rows(np.eye(4)[None], np.zeros(1), np.full(7, -np.pi), np.full(7, np.pi))
    flange_fk(np.zeros(7))
