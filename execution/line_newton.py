"""A straight line's Newton steps, compiled: the Panda's forward kinematics, its geometric
Jacobian at the pinch point and the limit-aware damped step in one numba function.

Why compiled: a plan's straight lines take thousands of these steps (about ten per line where
the closed form cannot hold q7), and each step made from Python is some twenty calls into
Pinocchio and numpy on 6 x 7 arrays, whose per-call cost was most of the 130 µs a waypoint
took. The kinematics here is the modified Denavit-Hartenberg chain the closed-form IK inverts
(`panda_ik`), which agrees with the URDF's to rounding, so a step lands where Pinocchio's would
to about 1e-15 rad. Numba compiles once per machine (`cache=True` keeps the machine code beside
this module); the arithmetic is IEEE double, as numpy's (no fastmath).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from shelfpick.execution import broad_phase, panda_ik
from shelfpick.execution.panda_ik import CHAIN


@numba.njit(cache=True)
def _times(a, b):  # pragma: no cover - compiled
    """a @ b for 4 x 4 rigid transforms, written out: BLAS's call costs more than its arithmetic."""
    out = np.zeros((4, 4))
    for i in range(3):
        for j in range(4):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
        out[i, 3] += a[i, 3]
    out[3, 3] = 1.0
    return out


@numba.njit(cache=True)
def _pinch_frames(q, base, tool, chain):  # pragma: no cover - compiled
    """Each joint's axis and a point on it (world frame), and the pinch point's pose (4 x 4):
    base, the seven links Rx(alpha) Tx(a) Rz(q) Tz(d), the flange (the chain's eighth row, at
    0), then `tool` (pinch in flange)."""
    t = base
    axes = np.empty((7, 3))
    points = np.empty((7, 3))
    link = np.zeros((4, 4))
    link[3, 3] = 1.0
    for i in range(8):
        a, d, ca, sa = chain[i, 0], chain[i, 1], chain[i, 2], chain[i, 3]
        c, s = (math.cos(q[i]), math.sin(q[i])) if i < 7 else (1.0, 0.0)
        link[0, 0], link[0, 1], link[0, 2], link[0, 3] = c, -s, 0.0, a
        link[1, 0], link[1, 1], link[1, 2], link[1, 3] = s * ca, c * ca, -sa, -sa * d
        link[2, 0], link[2, 1], link[2, 2], link[2, 3] = s * sa, c * sa, ca, ca * d
        t = _times(t, link)
        if i < 7:
            for k in range(3):
                axes[i, k] = t[k, 2]
                points[i, k] = t[k, 3]
    return axes, points, _times(t, tool)


@numba.njit(cache=True)
def log3(r):  # pragma: no cover - compiled
    """The rotation vector of rotation matrix r (its axis times its angle)."""
    cos_theta = min(1.0, max(-1.0, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0))
    theta = math.acos(cos_theta)
    skew = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if theta < 1e-4:
        # theta / (2 sin theta) by its series: the quotient itself loses digits near 0
        return skew * (0.5 + theta * theta / 12.0)
    if math.pi - theta > 1e-6:
        return skew * (theta / (2.0 * math.sin(theta)))
    # a half turn: the axis from the symmetric part's largest diagonal, its sign from the skew part
    k = 0
    for i in range(1, 3):
        if r[i, i] > r[k, k]:
            k = i
    axis = np.empty(3)
    axis[k] = math.sqrt(max(0.0, (r[k, k] - cos_theta) / (1.0 - cos_theta)))
    for i in range(3):
        if i != k:
            axis[i] = (r[k, i] + r[i, k]) / (2.0 * (1.0 - cos_theta) * axis[k])
    if axis.dot(skew) < 0.0:
        axis = -axis
    return axis * theta


@numba.njit(cache=True)
def _damped_step(jac, free, err, damp):  # pragma: no cover - compiled
    """J^T (J J^T + D)^-1 err with the columns of joints not `free` left out of J: the normal
    matrix is symmetric positive definite (D > 0), so a Cholesky solve, written out for 6 x 6."""
    n, m = jac.shape
    a = damp.copy()
    for i in range(n):
        for j in range(i + 1):
            v = 0.0
            for k in range(m):
                if free[k]:
                    v += jac[i, k] * jac[j, k]
            a[i, j] += v
    low = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            v = a[i, j]
            for k in range(j):
                v -= low[i, k] * low[j, k]
            low[i, j] = math.sqrt(v) if i == j else v / low[j, j]
    y = np.empty(n)
    for i in range(n):
        v = err[i]
        for k in range(i):
            v -= low[i, k] * y[k]
        y[i] = v / low[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        v = y[i]
        for k in range(i + 1, n):
            v -= low[k, i] * x[k]
        x[i] = v / low[i, i]
    dq = np.zeros(m)
    for k in range(m):
        if free[k]:
            v = 0.0
            for i in range(n):
                v += jac[i, k] * x[i]
            dq[k] = v
    return dq


@numba.njit(cache=True)
def _bounded_step(q, jac, err, damp, lower, upper):  # pragma: no cover - compiled
    """A damped least-squares step that leaves a joint at its limit out of the solve instead of
    clipping it, so the other joints make up for it (clipping alone stalls the step there)."""
    free = np.ones(len(q), dtype=np.bool_)
    for _ in range(len(q)):
        new = q + _damped_step(jac, free, err, damp)
        over = free & ((new < lower) | (new > upper))
        if not over.any():
            return new
        free &= ~over
        q = np.where(over, np.minimum(np.maximum(new, lower), upper), q)
    return np.minimum(np.maximum(q, lower), upper)


@numba.njit(cache=True)
def _newton(q_prev, goal, rot, base, tool, chain, lower, upper, iterations, tol_p, tol_o, damp):  # pragma: no cover
    q = q_prev.copy()
    jac = np.empty((6, 7))
    err = np.empty(6)
    for k in range(iterations + 1):
        axes, points, pinch = _pinch_frames(q, base, tool, chain)
        dp = goal - pinch[:3, 3]
        dw = log3(rot @ np.ascontiguousarray(pinch[:3, :3].T))
        if math.sqrt(dp.dot(dp)) <= tol_p and math.sqrt(dw.dot(dw)) <= tol_o:
            return True, q
        if k == iterations:
            return False, q
        for i in range(7):
            lever = pinch[:3, 3] - points[i]
            z = axes[i]
            jac[0, i] = z[1] * lever[2] - z[2] * lever[1]
            jac[1, i] = z[2] * lever[0] - z[0] * lever[2]
            jac[2, i] = z[0] * lever[1] - z[1] * lever[0]
            jac[3, i], jac[4, i], jac[5, i] = z[0], z[1], z[2]
        err[:3] = dp
        err[3:] = dw
        q = _bounded_step(q, jac, err, damp, lower, upper)
    return False, q


def _plain(x) -> np.ndarray:
    """x as a writable C-ordered float64 array: numba compiles (some seconds) and caches one
    version per array type, and a read-only array (the kept tool rotations, the damping) is
    another type, which `compile_kernels` would not have compiled ahead."""
    out = np.asarray(x, np.float64)
    if out.flags.writeable and out.flags.c_contiguous:
        return out
    return np.array(out, dtype=np.float64, order="C")


def newton_line_step(
    q_prev: np.ndarray,
    goal: np.ndarray,
    rot: np.ndarray,
    base: np.ndarray,
    tool: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    iterations: int,
    tol_p: float,
    tol_o: float,
    damp: np.ndarray,
) -> np.ndarray | None:
    """The configuration putting the pinch point at `goal` with orientation `rot` (world
    frame), by at most `iterations` damped Newton steps from `q_prev`, or None when they do
    not get within the tolerances. `base`: the arm base's pose in the world; `tool`: the pinch
    point in the flange's frame (4 x 4 each); `damp`: the damping matrix (6 x 6)."""
    ok, q = _newton(
        _plain(q_prev),
        _plain(goal),
        _plain(rot),
        _plain(base),
        _plain(tool),
        CHAIN,
        _plain(lower),
        _plain(upper),
        int(iterations),
        float(tol_p),
        float(tol_o),
        _plain(damp),
    )
    return q if ok else None


def bounded_step(
    q: np.ndarray, jac: np.ndarray, err: np.ndarray, damp: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """One limit-aware damped least-squares step from q for the pose error `err` (6: position,
    rotation vector) with Jacobian `jac` (6 x 7): what the iterative solvers of both motion
    worlds step with."""
    return _bounded_step(_plain(q), _plain(jac), _plain(err), _plain(damp), _plain(lower), _plain(upper))


def pinch_matrix(q: np.ndarray, base: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """The pinch point's pose (4 x 4, world frame) at arm configuration q, by the compiled chain
    the Newton steps use."""
    return _pinch_frames(_plain(q), _plain(base), _plain(tool), CHAIN)[2]


def compile_kernels() -> None:
    """Compiles the planning world's numba kernels, these, the closed-form IK's
    (`panda_ik.compile_kernels`, which says why `make setup` runs it) and the broad phase's, or loads them from the
    on-disk cache: the one call for everything compiled."""
    panda_ik.compile_kernels()
    broad_phase.compile_kernels()
    eye, q = np.eye(4), np.zeros(7)
    limit = np.full(7, np.pi)
    newton_line_step(q, np.zeros(3), np.eye(3), eye, eye, -limit, limit, 1, 1e-6, 1e-5, np.eye(6))
    bounded_step(q, np.ones((6, 7)), np.zeros(6), np.eye(6), -limit, limit)
