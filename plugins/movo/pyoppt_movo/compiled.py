"""The single-state MOVO arm move compiled with numba: what the tree search calls per step.

:meth:`pyoppt_movo.transition.MovoWall.step` runs an arm action through :func:`arm_move` and the
heuristic reads the hand's pose through :func:`pose`. They compute exactly what the plain-Python
reference computes (``MovoWall.step_reference``, :mod:`.collision`, the generated forward
kinematics of :mod:`.robot.kinematics`): the same floating-point operations in the same order,
ported line by line, so the results are equal bit for bit (``tests/test_compiled.py`` compares
them on random states and every action). Only the containers differ: arrays of fixed size for
Python's lists of capsules and crossing times.

The forward kinematics is the generated code of :func:`.robot.kinematics.generate_fk_source`,
written to :mod:`._fk_compiled` by ``python -m pyoppt_movo.robot.make_fk_compiled`` (a test
checks that the file is what the URDF gives today), so that numba can cache it with the
kernels (``cache=True``: compiled once per machine into ``__pycache__``, not in every process).

The random numbers stay in Python: the caller draws the six control-error numbers from its
``random.Random`` in the reference's order and passes them in.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError as e:  # pragma: no cover - numba is a dependency of pyoppt-movo
    raise ImportError(
        "pyoppt_movo needs numba for its compiled single-state model (the tree search's "
        "transition and heuristic); install it with `python -m pip install numba`, or "
        "reinstall the plugin: `python -m pip install -e ./plugins/movo`"
    ) from e

from ._fk_compiled import fk6

_POINT_EPS = 1e-24
_PARALLEL_EPS = 1e-12
_TOUCH = 1e-10
_INF = math.inf

# Indices into the params array (MovoWall builds it from its options and the robot geometry).
(
    P_TOL,
    P_Z0,
    P_Z1,
    P_RAD,
    P_TMINX,
    P_TMINY,
    P_TMINZ,
    P_TMAXX,
    P_TMAXY,
    P_TMAXZ,
    P_NOISE,
    P_PALM_REACH,
    P_PALM_R,
    P_FINGER_OFF,
    P_FX0,
    P_FX1,
    P_FINGER_R,
    P_WALL_Y,
    P_AX0,
    P_AX1,
    P_AY0,
    P_YMAX_UP,
    P_YMAX_DOWN,
    P_R1,
) = range(24)
N_PARAMS = P_R1 + 6  # the six link radii follow


# --------------------------------------------------------------------------- primitives


@njit(cache=True)
def _clamp01(s):
    return 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)


@njit(cache=True)
def _parallel(wx, wy, wz, ux, uy, uz, vx, vy, vz, a, b, c, e, f):
    """collision._parallel: (distance, s, t)."""
    best_d2 = 0.0
    best_s = 0.0
    best_t = 0.0
    first = True
    for k in range(4):
        if k == 0:
            s, t = 0.0, f / e
        elif k == 1:
            s, t = 1.0, (b + f) / e
        elif k == 2:
            s, t = -c / a, 0.0
        else:
            s, t = (b - c) / a, 1.0
        s = _clamp01(s)
        t = _clamp01(t)
        dx = wx + s * ux - t * vx
        dy = wy + s * uy - t * vy
        dz = wz + s * uz - t * vz
        d2 = dx * dx + dy * dy + dz * dz
        if first or d2 < best_d2:
            best_d2, best_s, best_t = d2, s, t
            first = False
    return math.sqrt(best_d2), best_s, best_t


@njit(cache=True)
def capsule_capsule(px, py, pz, ux, uy, uz, r1, qx, qy, qz, vx, vy, vz, r2):
    """collision.capsule_capsule with the points as numbers: p0, p1, r1, q0, q1, r2."""
    ux -= px
    uy -= py
    uz -= pz
    vx -= qx
    vy -= qy
    vz -= qz
    wx = px - qx
    wy = py - qy
    wz = pz - qz
    a = ux * ux + uy * uy + uz * uz
    e = vx * vx + vy * vy + vz * vz
    f = vx * wx + vy * wy + vz * wz
    if a <= _POINT_EPS:
        s = 0.0
        if e <= _POINT_EPS:
            t = 0.0
        else:
            t = _clamp01(f / e)
    else:
        c = ux * wx + uy * wy + uz * wz
        if e <= _POINT_EPS:
            t = 0.0
            s = _clamp01(-c / a)
        else:
            b = ux * vx + uy * vy + uz * vz
            denom = a * e - b * b
            if denom <= _PARALLEL_EPS * a * e:
                return _parallel(wx, wy, wz, ux, uy, uz, vx, vy, vz, a, b, c, e, f)[0] - r1 - r2
            s = _clamp01((b * f - c * e) / denom)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = _clamp01(-c / a)
            elif t > 1.0:
                t = 1.0
                s = _clamp01((b - c) / a)
    dx = wx + s * ux - t * vx
    dy = wy + s * uy - t * vy
    dz = wz + s * uz - t * vz
    return math.sqrt(dx * dx + dy * dy + dz * dz) - r1 - r2


@njit(cache=True)
def _segment_box_distance(ax, ay, az, bx, by, bz, lx, ly, lz, hx, hy, hz):
    """collision.segment_box_distance: (distance, t)."""
    dx = bx - ax
    dy = by - ay
    dz = bz - az
    ex = ax - lx if ax < lx else (ax - hx if ax > hx else 0.0)
    ey = ay - ly if ay < ly else (ay - hy if ay > hy else 0.0)
    ez = az - lz if az < lz else (az - hz if az > hz else 0.0)
    if ex * dx + ey * dy + ez * dz >= 0.0:
        return math.sqrt(ex * ex + ey * ey + ez * ez), 0.0
    ex = bx - lx if bx < lx else (bx - hx if bx > hx else 0.0)
    ey = by - ly if by < ly else (by - hy if by > hy else 0.0)
    ez = bz - lz if bz < lz else (bz - hz if bz > hz else 0.0)
    if ex * dx + ey * dy + ez * dz <= 0.0:
        return math.sqrt(ex * ex + ey * ey + ez * ez), 1.0
    ts = np.empty(7)
    n = 0
    if dx != 0.0:
        t1 = (lx - ax) / dx
        t2 = (hx - ax) / dx
        if 0.0 < t1 < 1.0:
            ts[n] = t1
            n += 1
        if 0.0 < t2 < 1.0:
            ts[n] = t2
            n += 1
    if dy != 0.0:
        t1 = (ly - ay) / dy
        t2 = (hy - ay) / dy
        if 0.0 < t1 < 1.0:
            ts[n] = t1
            n += 1
        if 0.0 < t2 < 1.0:
            ts[n] = t2
            n += 1
    if dz != 0.0:
        t1 = (lz - az) / dz
        t2 = (hz - az) / dz
        if 0.0 < t1 < 1.0:
            ts[n] = t1
            n += 1
        if 0.0 < t2 < 1.0:
            ts[n] = t2
            n += 1
    # insertion sort: the sorted values are the same whatever the method
    for i in range(1, n):
        v = ts[i]
        j = i - 1
        while j >= 0 and ts[j] > v:
            ts[j + 1] = ts[j]
            j -= 1
        ts[j + 1] = v
    ts[n] = 1.0
    n += 1
    ta = 0.0
    t = 1.0
    for k in range(n):
        tb = ts[k]
        tm = 0.5 * (ta + tb)
        ss = 0.0
        cc = 0.0
        v = ax + dx * tm
        if v < lx:
            ss = dx * dx
            cc = dx * (ax - lx)
        elif v > hx:
            ss = dx * dx
            cc = dx * (ax - hx)
        v = ay + dy * tm
        if v < ly:
            ss += dy * dy
            cc += dy * (ay - ly)
        elif v > hy:
            ss += dy * dy
            cc += dy * (ay - hy)
        v = az + dz * tm
        if v < lz:
            ss += dz * dz
            cc += dz * (az - lz)
        elif v > hz:
            ss += dz * dz
            cc += dz * (az - hz)
        if cc + ss * tb >= 0.0:
            if ss > 0.0:
                t = -cc / ss
                if t < ta:
                    t = ta
            else:
                t = tm
            break
        ta = tb
    x = ax + dx * t
    y = ay + dy * t
    z = az + dz * t
    d2 = 0.0
    if x < lx:
        d2 = (lx - x) * (lx - x)
    elif x > hx:
        d2 = (x - hx) * (x - hx)
    if y < ly:
        d2 += (ly - y) * (ly - y)
    elif y > hy:
        d2 += (y - hy) * (y - hy)
    if z < lz:
        d2 += (lz - z) * (lz - z)
    elif z > hz:
        d2 += (z - hz) * (z - hz)
    return math.sqrt(d2), t


@njit(cache=True)
def _segment_box_depth(p0, p1, box_min, box_max):
    """collision._segment_box_depth; points and corners as 3-arrays."""
    ta, tb = 0.0, 1.0
    ra = np.empty(3)
    rb = np.empty(3)
    fa = np.empty(3)
    fb = np.empty(3)
    nr = 0
    nf = 0
    best = -_INF
    for i in range(3):
        a = p0[i]
        d = p1[i] - a
        lo = box_min[i]
        hi = box_max[i]
        if d == 0.0:
            c = lo - a if lo - a > a - hi else a - hi
            if c > best:
                best = c
            continue
        t1 = (lo - a) / d
        t2 = (hi - a) / d
        if d > 0.0:
            ra[nr], rb[nr] = a - hi, d
            fa[nf], fb[nf] = lo - a, -d
        else:
            t1, t2 = t2, t1
            ra[nr], rb[nr] = lo - a, -d
            fa[nf], fb[nf] = a - hi, d
        nr += 1
        nf += 1
        if t1 > ta:
            ta = t1
        if t2 < tb:
            tb = t2
    if ta > tb:
        m = 0.5 * (ta + tb)
        m = 0.0 if 0.0 > m else m  # Python's max(m, 0.0)
        m = 1.0 if 1.0 < m else m  # and min(., 1.0)
        ta = tb = m
    for i in range(nr):
        a1, b1 = ra[i], rb[i]
        for j in range(nf):
            a2, b2 = fa[j], fb[j]
            t = (a2 - a1) / (b1 - b2)
            if t < ta:
                t = ta
            elif t > tb:
                t = tb
            v = a1 + b1 * t
            w = a2 + b2 * t
            if w > v:
                v = w
            if v > best:
                best = v
    return best if best < 0.0 else 0.0


@njit(cache=True)
def capsule_box_gap(p0, p1, r, box_min, box_max):
    """collision.capsule_box_gap; points and corners as 3-arrays."""
    d, _ = _segment_box_distance(
        p0[0],
        p0[1],
        p0[2],
        p1[0],
        p1[1],
        p1[2],
        box_min[0],
        box_min[1],
        box_min[2],
        box_max[0],
        box_max[1],
        box_max[2],
    )
    if d > _TOUCH:
        return d - r
    return _segment_box_depth(p0, p1, box_min, box_max) - r


@njit(cache=True)
def capsule_vertical_cylinder(px, py, pz, p1x, p1y, p1z, r, cx, cy, z0, z1, rc):
    """collision.capsule_vertical_cylinder: (gap, x, y, z)."""
    ux = p1x - px
    uy = p1y - py
    uz = p1z - pz
    hz = z1 - z0
    wx = px - cx
    wy = py - cy
    wz = pz - z0
    a = ux * ux + uy * uy + uz * uz
    e = hz * hz
    f = hz * wz
    if a <= _POINT_EPS:
        s = 0.0
        t = _clamp01(f / e)
    else:
        c = ux * wx + uy * wy + uz * wz
        b = uz * hz
        denom = a * e - b * b
        if denom > _PARALLEL_EPS * a * e:
            s = _clamp01((b * f - c * e) / denom)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = _clamp01(-c / a)
            elif t > 1.0:
                t = 1.0
                s = _clamp01((b - c) / a)
        else:
            _, s, t = _parallel(wx, wy, wz, ux, uy, uz, 0.0, 0.0, hz, a, b, c, e, f)
    x = px + s * ux
    y = py + s * uy
    z = pz + s * uz
    ddx = x - cx
    ddy = y - cy
    ddz = z - z0 - t * hz
    gap = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz) - rc
    if t == 0.0 or t == 1.0:
        zm = 0.5 * (z0 + z1)
        qa = pz - zm
        qb = p1z - zm
        if qa * qb > 0.0:
            qa = abs(qa)
            qb = abs(qb)
            slab = qa if qa < qb else qb
            slab -= 0.5 * hz
            if slab > gap:
                gap = slab
    return gap - r, x, y, z


# --------------------------------------------------------------------------- the arm


@njit(cache=True)
def capsules(frames, rot, prm):
    """scene.arm_capsules (without the fixed link 0): a (9, 7) array of p0, p1, radius."""
    caps = np.empty((9, 7))
    for k in range(1, 7):
        a = frames[k]
        b = frames[k + 1]
        row = caps[k - 1]
        row[0], row[1], row[2] = a[0], a[1], a[2]
        row[3], row[4], row[5] = b[0], b[1], b[2]
        row[6] = prm[P_R1 + k - 1]
    ax0, ax1, ax2 = rot[0][0], rot[1][0], rot[2][0]
    cl0, cl1, cl2 = rot[0][1], rot[1][1], rot[2][1]
    w = frames[7]
    reach = prm[P_PALM_REACH]
    row = caps[6]
    row[0], row[1], row[2] = w[0], w[1], w[2]
    row[3] = w[0] + reach * ax0
    row[4] = w[1] + reach * ax1
    row[5] = w[2] + reach * ax2
    row[6] = prm[P_PALM_R]
    e = frames[8]
    fx0, fx1 = prm[P_FX0], prm[P_FX1]
    for m in range(2):
        o = (-1.0 if m == 0 else 1.0) * prm[P_FINGER_OFF]
        b0 = e[0] + o * cl0
        b1 = e[1] + o * cl1
        b2 = e[2] + o * cl2
        row = caps[7 + m]
        row[0] = b0 + fx0 * ax0
        row[1] = b1 + fx0 * ax1
        row[2] = b2 + fx0 * ax2
        row[3] = b0 + fx1 * ax0
        row[4] = b1 + fx1 * ax1
        row[5] = b2 + fx1 * ax2
        row[6] = prm[P_FINGER_R]
    return caps


@njit(cache=True)
def _aabb(c, out):
    """collision.segment_aabb of the capsule row ``c`` into ``out``."""
    x0, y0, z0, x1, y1, z1, r = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    if x0 > x1:
        x0, x1 = x1, x0
    if y0 > y1:
        y0, y1 = y1, y0
    if z0 > z1:
        z0, z1 = z1, z0
    out[0], out[1], out[2] = x0 - r, y0 - r, z0 - r
    out[3], out[4], out[5] = x1 + r, y1 + r, z1 + r


@njit(cache=True)
def _overlap(a, b):
    return (
        a[0] <= b[3]
        and b[0] <= a[3]
        and a[1] <= b[4]
        and b[1] <= a[4]
        and a[2] <= b[5]
        and (b[2] <= a[5])
    )


@njit(cache=True)
def hits(caps, wall, prm, left, left_boxes, left_whole):
    """MovoWall._hits: (table, left arm)."""
    tol = prm[P_TOL]
    tmin = prm[P_TMINX : P_TMINZ + 1]
    tmax = prm[P_TMAXX : P_TMAXZ + 1]
    top = tmax[2]
    table = False
    leftarm = False
    box = np.empty(6)
    whole = left_whole[wall]
    for i in range(caps.shape[0]):
        c = caps[i]
        r = c[6]
        if (
            not table
            and (c[2] < top + r or c[5] < top + r)
            and capsule_box_gap(c[0:3], c[3:6], r, tmin, tmax) < tol
        ):
            table = True
        if not leftarm:
            _aabb(c, box)
            if _overlap(box, whole):
                for j in range(left.shape[1]):
                    q = left[wall, j]
                    if (
                        _overlap(box, left_boxes[wall, j])
                        and capsule_capsule(
                            c[0],
                            c[1],
                            c[2],
                            c[3],
                            c[4],
                            c[5],
                            r,
                            q[0],
                            q[1],
                            q[2],
                            q[3],
                            q[4],
                            q[5],
                            q[6],
                        )
                        < tol
                    ):
                        leftarm = True
                        break
        if table and leftarm:
            break
    return table, leftarm


@njit(cache=True)
def _fk_caps(q, prm):
    frames, rot = fk6((q[0], q[1], q[2], q[3], q[4], q[5]))
    return frames, rot, capsules(frames, rot, prm)


@njit(cache=True)
def push(caps_prev, have_prev, q_prev, caps, ox, oy, prm):
    """MovoWall._push: (x, y, pushed, previous capsules, whether they are computed)."""
    z0, z1, rad, tol = prm[P_Z0], prm[P_Z1], prm[P_RAD], prm[P_TOL]
    best = -1
    best_gap = 0.0
    bx = by = bz = 0.0
    for i in range(caps.shape[0]):
        c = caps[i]
        r = c[6]
        reach = r + rad
        if (
            min(c[0], c[3]) - reach > ox
            or max(c[0], c[3]) + reach < ox
            or min(c[1], c[4]) - reach > oy
            or max(c[1], c[4]) + reach < oy
            or min(c[2], c[5]) - r > z1
            or max(c[2], c[5]) + r < z0
        ):
            continue
        gap, x, y, z = capsule_vertical_cylinder(
            c[0], c[1], c[2], c[3], c[4], c[5], r, ox, oy, z0, z1, rad
        )
        if gap < tol and (best < 0 or gap < best_gap):
            best, best_gap, bx, by, bz = i, gap, x, y, z
    if best < 0:
        return ox, oy, False, caps_prev, have_prev
    if not have_prev:
        _, _, caps_prev = _fk_caps(q_prev, prm)
        have_prev = True
    p = caps[best]
    q = caps_prev[best]
    # A part already in contact one substep ago that did not go deeper does not sweep into
    # the object (MovoWall._push)
    was, _, _, _ = capsule_vertical_cylinder(
        q[0], q[1], q[2], q[3], q[4], q[5], q[6], ox, oy, z0, z1, rad
    )
    if was < tol and best_gap >= was:
        return ox, oy, False, caps_prev, have_prev
    ux, uy, uz = p[3] - p[0], p[4] - p[1], p[5] - p[2]
    n2 = ux * ux + uy * uy + uz * uz
    t = ((bx - p[0]) * ux + (by - p[1]) * uy + (bz - p[2]) * uz) / n2 if n2 > 0 else 0.0
    return (
        ox + bx - (q[0] + t * (q[3] - q[0])),
        oy + by - (q[1] + t * (q[4] - q[1])),
        True,
        caps_prev,
        have_prev,
    )


@njit(cache=True)
def arm_move(q_in, ox, oy, wall, d, u, lo, hi, n, prm, left, left_boxes, left_whole):
    """The arm branch of MovoWall.step_reference (no boxes on the table), with the wall's
    limit on the object and the working area's test that follow it.

    ``q_in`` the six right-arm joints, ``d`` the action's increments, ``u`` the six uniform
    numbers of the control error (drawn by the caller in the reference's order). Returns
    ``(q (6-tuple), x, y, table hit, left-arm hit, pushed, out of bounds, ee, approach,
    closing, ee z's z)``.
    """
    noise = prm[P_NOISE]
    q = np.empty(6)
    target = np.empty(6)
    for j in range(6):
        q[j] = q_in[j]
        v = q_in[j] + d[j] + (2.0 * u[j] - 1.0) * noise
        v = lo[j] if lo[j] > v else v  # Python's max(v, lo)
        target[j] = hi[j] if hi[j] < v else v  # min(., hi)
    table_hit = left_hit = pushed = False
    prev_q = q
    prev_caps = np.empty((9, 7))
    have_prev = False
    have_frames = False
    frames, rot = fk6((0.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # typed placeholders
    for k in range(1, n + 1):
        f = k / n
        qk = np.empty(6)
        for j in range(6):
            qk[j] = q[j] + f * (target[j] - q[j])
        fr, ro, caps = _fk_caps(qk, prm)
        t_hit, l_hit = hits(caps, wall, prm, left, left_boxes, left_whole)
        if t_hit or l_hit:
            table_hit |= t_hit
            left_hit |= l_hit
            break
        nx, ny, p, prev_caps, have_prev = push(prev_caps, have_prev, prev_q, caps, ox, oy, prm)
        ox, oy = nx, ny
        pushed |= p
        frames, rot, prev_q, prev_caps, have_prev = fr, ro, qk, caps, True
        have_frames = True
    if not have_frames:
        frames, rot = fk6((q[0], q[1], q[2], q[3], q[4], q[5]))
    if wall and oy > prm[P_WALL_Y]:
        oy = prm[P_WALL_Y]
    y_max = prm[P_YMAX_DOWN] if wall else prm[P_YMAX_UP]
    out = not (prm[P_AX0] <= ox <= prm[P_AX1] and prm[P_AY0] <= oy <= y_max)
    e = frames[8]
    return (
        (prev_q[0], prev_q[1], prev_q[2], prev_q[3], prev_q[4], prev_q[5]),
        ox,
        oy,
        table_hit,
        left_hit,
        pushed,
        out,
        (e[0], e[1], e[2]),
        (rot[0][0], rot[1][0], rot[2][0]),
        (rot[0][1], rot[1][1], rot[2][1]),
        rot[2][2],
    )


@njit(cache=True)
def pose(q):
    """The grasp point, approach (ee x) and closing (ee y) axes, and ee z's z component of the
    six right-arm joints ``q`` (a tuple): the parts of ``fk6`` the heuristic and the reward
    read."""
    frames, rot = fk6(q)
    e = frames[8]
    return (
        (e[0], e[1], e[2]),
        (rot[0][0], rot[1][0], rot[2][0]),
        (rot[0][1], rot[1][1], rot[2][1]),
        rot[2][2],
    )


# --------------------------------------------------------------------------- window reach
# Indices into reach_window's win array (MovoMarkovChain builds it from its options).
W_BEHIND, W_AHEAD, W_SIDE, W_Z0, W_Z1, W_TILT, W_MARGIN, W_DELTA, W_SCREEN = range(9)
N_WIN = 9
#: reach_window's path argument where it is not read (tries 0): placeholders of its types
_NO_PATH = (np.zeros(N_PARAMS), np.zeros((2, 1, 7)), np.zeros((2, 1, 6)), np.zeros((2, 6)), 1, 0)


@njit(cache=True)
def _task(q, ox, oy, out):
    """What the grasp window tests, of joints ``q`` and the object at (ox, oy): the object's
    offset along the approach and sideways (the window's table-plane frame, as
    ``transition._window_plane``), the grasp point's height, and the approach and closing axes'
    z components."""
    e, ax, cl, _ = pose((q[0], q[1], q[2], q[3], q[4], q[5]))
    dx, dy = ox - e[0], oy - e[1]
    na = math.hypot(ax[0], ax[1])
    nc = math.hypot(cl[0], cl[1])
    na = na if na != 0.0 else 1.0
    nc = nc if nc != 0.0 else 1.0
    out[0] = (dx * ax[0] + dy * ax[1]) / na
    out[1] = (dx * cl[0] + dy * cl[1]) / nc
    out[2] = e[2]
    out[3] = ax[2]
    out[4] = cl[2]


@njit(cache=True)
def _inside(t, win, m):
    """Whether task values ``t`` are in the grasp window shrunk by ``m`` metres along and
    sideways (``m`` = 0: the transition's window test)."""
    return (
        -win[W_BEHIND] + m <= t[0] <= win[W_AHEAD] - m
        and abs(t[1]) <= win[W_SIDE] - m
        and win[W_Z0] <= t[2] <= win[W_Z1]
        and abs(t[3]) <= win[W_TILT]
        and abs(t[4]) <= win[W_TILT]
    )


@njit(cache=True)
def _clip(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)


@njit(cache=True)
def _lands(q, code, base, n_values, step, ox, oy, win, m, lo, hi, q1, t1):
    """Whether the joint step numbered ``code`` (one digit in base ``n_values`` per joint,
    joint 0 lowest, digit v giving (v - base) * step) lands the object in the window."""
    c = code
    for j in range(6):
        v = q[j] + (c % n_values - base) * step
        c //= n_values
        q1[j] = _clip(v, lo[j], hi[j])
    _task(q1, ox, oy, t1)
    return _inside(t1, win, m)


@njit(cache=True)
def _clean_move(q, ox, oy, d, win, lo, hi, path):
    """One arm action of increments ``d`` from joints ``q``, as the transition moves the arm
    without control error (``path``: the scene, as :func:`arm_move` reads it, and the wall
    flag): its end joints and the object's position, and whether it hit nothing, pushed
    nothing and kept the object in the working area."""
    prm, left, left_boxes, left_whole, n, wall = path
    u = np.full(6, 0.5)  # the control error's uniform numbers at their middle: no error
    r = arm_move(q, ox, oy, wall, d, u, lo, hi, n, prm, left, left_boxes, left_whole)
    q_end, x, y, table_hit, left_hit, pushed, out = r[0], r[1], r[2], r[3], r[4], r[5], r[6]
    return q_end, x, y, not (table_hit or left_hit or pushed or out)


@njit(cache=True)
def _clean_path(q, code, n_values, base, step, ox, oy, win, lo, hi, path, t1):
    """Whether the one action (``n_values`` 2) or the two (3) of joint step ``code`` get the
    object into the window (``win[W_MARGIN]`` inside it) as the transition moves the arm:
    hitting nothing and sweeping no part of the arm into the object on the way. Of the two
    orders in which two actions make a joint's zero step (up then down, or down then up),
    each is tried, the same for every such joint."""
    half = 0.5 * step if n_values == 3 else step
    for order in range(2 if n_values == 3 else 1):
        a = np.empty(6)
        b = np.empty(6)
        c = code
        for j in range(6):
            v = (c % n_values - base) * step
            c //= n_values
            if n_values == 2:
                a[j] = v
            elif v != 0.0:
                a[j] = 0.5 * v
            else:
                a[j] = half if order == 0 else -half
            b[j] = v - a[j]
        q_end, x, y, ok = _clean_move(q, ox, oy, a, win, lo, hi, path)
        if ok and n_values == 3:
            q_end, x, y, ok = _clean_move(q_end, x, y, b, win, lo, hi, path)
        if ok:
            _task(q_end, x, y, t1)
            if _inside(t1, win, win[W_MARGIN]):
                return True
    return False


@njit(cache=True)
def _scratch(q, ox, oy):
    """The task values at ``q`` (:func:`_task`), and the work arrays of :func:`_search`."""
    t = np.empty(5)
    _task(q, ox, oy, t)
    return t, np.empty(6), np.empty(5), np.empty((5, 6))


@njit(cache=True)
def _landing(q, code, n_values, base, step, ox, oy, win, lo, hi, path, t1, tries, left):
    """What a joint step that lands means to :func:`_search`: 1 it counts (``tries`` 0, or
    its actions get there as the transition moves the arm), -1 the search gives up (the
    ``tries``-th that does not), 0 the search goes on; and the tries left."""
    if tries == 0 or _clean_path(q, code, n_values, base, step, ox, oy, win, lo, hi, path, t1):
        return 1, left
    left -= 1
    return (-1 if left == 0 else 0), left


@njit(cache=True)
def _search(q, t, jac, ox, oy, win, lo, hi, n_values, base, step, s, exact, q1, t1, path, tries):
    """Whether any joint step of ``_lands``' numbering puts the object in the window: every one
    tried exactly with ``exact``, else those a first-order model at ``q`` puts within ``s``
    of it (each joint's clipped step contributes on its own, so the model's values add up
    joint by joint). With ``tries`` > 0 a step that lands counts only if its actions get
    there as the transition moves the arm (:func:`_clean_path`); after ``tries`` steps that
    land but do not, the search gives up."""
    n = n_values**6
    left = tries
    if exact:
        for code in range(n):
            if _lands(q, code, base, n_values, step, ox, oy, win, win[W_MARGIN], lo, hi, q1, t1):
                verdict, left = _landing(q, code, n_values, base, step, ox, oy, win, lo, hi,
                                         path, t1, tries, left)  # fmt: skip
                if verdict != 0:
                    return verdict > 0
        return False
    contrib = np.empty((6, n_values, 5))
    for j in range(6):
        for v in range(n_values):
            x = _clip(q[j] + (v - base) * step, lo[j], hi[j])
            for r in range(5):
                contrib[j, v, r] = jac[r, j] * (x - q[j])
    # The window widened by s, and what the joints after each one can still add: a branch of
    # the depth-first walk over the joints whose values cannot reach the window is cut.
    m = win[W_MARGIN]
    box = np.empty((5, 2))
    box[0, 0], box[0, 1] = -win[W_BEHIND] + m - s, win[W_AHEAD] - m + s
    box[1, 0], box[1, 1] = -(win[W_SIDE] - m + s), win[W_SIDE] - m + s
    box[2, 0], box[2, 1] = win[W_Z0] - s, win[W_Z1] + s
    box[3, 0], box[3, 1] = -(win[W_TILT] + s), win[W_TILT] + s
    box[4, 0], box[4, 1] = box[3, 0], box[3, 1]
    rest = np.zeros((7, 5, 2))
    for j in range(5, -1, -1):
        for r in range(5):
            lo_c, hi_c = contrib[j, 0, r], contrib[j, 0, r]
            for v in range(1, n_values):
                lo_c = min(lo_c, contrib[j, v, r])
                hi_c = max(hi_c, contrib[j, v, r])
            rest[j, r, 0] = rest[j + 1, r, 0] + lo_c
            rest[j, r, 1] = rest[j + 1, r, 1] + hi_c
    part = np.empty((7, 5))
    for r in range(5):
        part[0, r] = t[r]
    pick = np.full(6, -1)
    level = 0
    while level >= 0:
        pick[level] += 1
        if pick[level] == n_values:
            pick[level] = -1
            level -= 1
            continue
        ok = True
        for r in range(5):
            x = part[level, r] + contrib[level, pick[level], r]
            part[level + 1, r] = x
            if x + rest[level + 1, r, 1] < box[r, 0] or x + rest[level + 1, r, 0] > box[r, 1]:
                ok = False
        if not ok:
            continue
        if level < 5:
            level += 1
            continue
        code = 0
        for j in range(5, -1, -1):
            code = code * n_values + pick[j]
        if _lands(q, code, base, n_values, step, ox, oy, win, m, lo, hi, q1, t1):
            verdict, left = _landing(q, code, n_values, base, step, ox, oy, win, lo, hi, path,
                                     t1, tries, left)  # fmt: skip
            if verdict != 0:
                return verdict > 0
    return False


@njit(cache=True)
def reach_window(q, ox, oy, win, lo, hi, exact, path, tries):
    """How many arm actions put the object at (ox, oy) into the grasp window of joints ``q``:
    0 (it is in), 1, 2, or 3 for more. Without control noise or collisions; a move must land
    ``win[W_MARGIN]`` inside the window's depth and width, so that the control error and the
    belief's spread leave it a chance.

    One action is a joint step of +-delta on every joint (the 64 actions); two add up to -2
    delta, 0 or +2 delta per joint (729 steps), clipped to the joint limits once. With
    ``exact`` each is tried through the forward kinematics. Without it, a first-order model of
    the window values at ``q`` screens them, and only those it puts within ``win[W_SCREEN]``
    of the window (half that for one action, whose model is four times closer) are tried
    exactly. Exact is the reference the screen is tested against.

    With ``tries`` > 0 a move counts only if its actions get there as the transition moves
    the arm without control error (``path``: :func:`arm_move`'s scene and the wall flag),
    touching nothing on the way; beside the object most moves that land sweep a finger into
    it. At most ``tries`` landing moves are simulated for each count. ``tries`` 0: the window
    test alone, and ``path`` is not read."""
    t, q1, t1, jac = _scratch(q, ox, oy)
    if _inside(t, win, 0.0):
        return 0
    if not exact:
        h = 1e-6
        for j in range(6):
            for k in range(6):
                q1[k] = q[k]
            q1[j] += h
            _task(q1, ox, oy, t1)
            for r in range(5):
                jac[r, j] = (t1[r] - t[r]) / h
    delta, s = win[W_DELTA], win[W_SCREEN]
    if _search(
        q, t, jac, ox, oy, win, lo, hi, 2, 0.5, 2.0 * delta, 0.5 * s, exact, q1, t1, path, tries
    ):
        return 1
    if _search(q, t, jac, ox, oy, win, lo, hi, 3, 1.0, 2.0 * delta, s, exact, q1, t1, path, tries):
        return 2
    return 3


@njit(cache=True)
def actions_to_window(q, ox, oy, win, lo, hi, k_max):
    """The least number of arm actions, up to ``k_max``, that put the object at (ox, oy) into
    the grasp window of joints ``q`` (``win[W_MARGIN]`` inside it), every joint step tried
    through the forward kinematics; ``k_max`` + 1 when none does. Like
    :func:`reach_window` with ``exact``: without control noise or collisions, the joints
    clipped to their limits once. Slow beyond three (7**6 steps at six): a reference for the
    heuristic's count beyond two, not a part of it."""
    t, q1, t1, jac = _scratch(q, ox, oy)
    if _inside(t, win, 0.0):
        return 0
    step = 2.0 * win[W_DELTA]
    for k in range(1, k_max + 1):
        # k actions of +-delta make k + 1 values per joint: (2v - k) delta, v = 0..k
        if _search(q, t, jac, ox, oy, win, lo, hi, k + 1, 0.5 * k, step, 0.0, True, q1, t1,
                   _NO_PATH, 0):  # fmt: skip
            return k
    return k_max + 1
