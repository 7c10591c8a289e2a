"""The factored quaternion algorithm (Yun et al.; Johnson 2016 eqs. 3.2-3.10).

Attitude of a static sensor from one accelerometer and one magnetometer sample,
body → NED, Hamilton, (w, x, y, z).

With ``a = f / |f|`` the normalised specific force (footnav's accelerometer, any
unit: level and at rest it reads ``(0, 0, -1)``, exactly the thesis's convention
of a in g), pitch θ and roll φ are

    sin θ = a_x,              cos θ = sqrt(1 - sin² θ)            (3.7, 3.8)
    sin φ = -a_y / cos θ,     cos φ = -a_z / cos θ                (3.4, 3.5)

Singular case ``cos θ → 0`` (x axis vertical): roll is unobservable from gravity;
it is set to 0 when ``cos θ < SINGULAR_COS`` (the heading then absorbs the rotation
about the vertical, still measured by the magnetometer).

Yaw: the body-frame field ``m`` is rotated into the level frame,
``e = R(q_pitch ⊗ q_roll) m``; with ``(M_x, M_y) = e_xy / |e_xy|`` and the
horizontal reference direction ``(N_x, N_y)`` (the NED-frame field's horizontal
part, normalised)

    [cos ψ, sin ψ]ᵀ = [[M_x, M_y], [-M_y, M_x]] [N_x, N_y]ᵀ            (3.10)

Half-angle quaternions (3.3, 3.6, 3.9) are formed without trigonometric functions,
``cos(α/2) = sqrt((1 + cos α)/2)``, ``sin(α/2) = ±sqrt((1 - cos α)/2)`` (sign of
``sin α``, + when ``sin α = 0``), and composed as in Yun's FQA
``q = q_yaw ⊗ q_pitch ⊗ q_roll`` (``order="yun"``, the ZYX Euler sequence of
:mod:`footnav.rotations`); ``order="printed"`` composes them in the order the thesis
prints (3.2), ``q_roll ⊗ q_pitch ⊗ q_yaw`` — kept only to reproduce that reading;
it is not the attitude the angles describe.

Cross-check: this is the same estimate as ``ahrs.filters.FQA`` fed footnav's
specific force and body-frame field with ``mag_ref`` the NED-frame field
(tests/estimators/test_pns_fqa.py). Its tests build the accelerometer in an
NWU frame as ``+g`` up and negate it; that negated vector is footnav's specific
force, and a reference field whose horizontal part is ``(N_x, N_y)`` in NED gives
the body → NED attitude here.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from footnav.errors import DataError

SINGULAR_COS = 1e-9
ORDERS = {"yun": 0, "printed": 1}


@njit(cache=True)
def _half(c, s):
    """cos and sin of half the angle whose cos and sin are ``c``, ``s``."""
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    ch = np.sqrt(0.5 * (1.0 + c))
    sh = np.sqrt(0.5 * (1.0 - c))
    if s < 0.0:
        sh = -sh
    return ch, sh


@njit(cache=True)
def qmul(p, q, out):
    """Hamilton product p ⊗ q into ``out`` (all length-4 arrays)."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    out[0] = pw * qw - px * qx - py * qy - pz * qz
    out[1] = pw * qx + px * qw + py * qz - pz * qy
    out[2] = pw * qy - px * qz + py * qw + pz * qx
    out[3] = pw * qz + px * qy - py * qx + pz * qw


@njit(cache=True)
def tilt_halves(ax, ay, az):
    """(cos θ/2, sin θ/2, cos φ/2, sin φ/2) of the FQA pitch and roll from one
    specific-force sample; identity halves when ``|f| = 0``."""
    n = np.sqrt(ax * ax + ay * ay + az * az)
    if n == 0.0 or not np.isfinite(n):
        return 1.0, 0.0, 1.0, 0.0
    st = ax / n
    if st > 1.0:
        st = 1.0
    elif st < -1.0:
        st = -1.0
    ct = np.sqrt(1.0 - st * st)
    if ct < SINGULAR_COS:
        sp, cp = 0.0, 1.0
    else:
        sp = -ay / n / ct
        cp = -az / n / ct
        r = np.sqrt(sp * sp + cp * cp)
        sp /= r
        cp /= r
    cth, sth = _half(ct, st)
    cph, sph = _half(cp, sp)
    return cth, sth, cph, sph


@njit(cache=True)
def level_field(cth, sth, cph, sph, mx, my, mz):
    """Horizontal part (e_x, e_y) of the body-frame field rotated into the level
    frame by ``q_pitch ⊗ q_roll``."""
    # q_t = q_pitch ⊗ q_roll = (cθ cφ, cθ sφ, sθ cφ, -sθ sφ) in half angles
    w = cth * cph
    x = cth * sph
    y = sth * cph
    z = -sth * sph
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r01 = 2.0 * (x * y - w * z)
    r02 = 2.0 * (x * z + w * y)
    r10 = 2.0 * (x * y + w * z)
    r11 = 1.0 - 2.0 * (x * x + z * z)
    r12 = 2.0 * (y * z - w * x)
    return r00 * mx + r01 * my + r02 * mz, r10 * mx + r11 * my + r12 * mz


@njit(cache=True)
def compose(cth, sth, cph, sph, cyh, syh, order, out):
    """``out`` = the FQA quaternion from its half-angle cos/sin pairs (pitch θ,
    roll φ, yaw ψ): ``q_yaw ⊗ q_pitch ⊗ q_roll`` (order 0) or
    ``q_roll ⊗ q_pitch ⊗ q_yaw`` (order 1), written out to avoid temporaries."""
    if order == 0:
        # t = q_pitch ⊗ q_roll = (cθ cφ, cθ sφ, sθ cφ, -sθ sφ)
        w, x, y, z = cth * cph, cth * sph, sth * cph, -sth * sph
        # q_yaw ⊗ t with q_yaw = (c, 0, 0, s)
        out[0] = cyh * w - syh * z
        out[1] = cyh * x - syh * y
        out[2] = cyh * y + syh * x
        out[3] = cyh * z + syh * w
    else:
        # t = q_pitch ⊗ q_yaw = (cθ cψ, sθ sψ, sθ cψ, cθ sψ)
        w, x, y, z = cth * cyh, sth * syh, sth * cyh, cth * syh
        # q_roll ⊗ t with q_roll = (c, s, 0, 0)
        out[0] = cph * w - sph * x
        out[1] = cph * x + sph * w
        out[2] = cph * y - sph * z
        out[3] = cph * z + sph * y


@njit(cache=True)
def fqa_sample(ax, ay, az, mx, my, mz, use_mag, nx, ny, cos_yaw, sin_yaw, order, out):
    """FQA attitude of one sample into ``out``.

    With ``use_mag`` the yaw comes from the field against the reference
    ``(nx, ny)``; otherwise (or when the level-frame field is vertical) the given
    heading ``(cos_yaw, sin_yaw)`` is used (the yaw-free variant passes the
    current estimate's heading)."""
    cth, sth, cph, sph = tilt_halves(ax, ay, az)
    c, s = cos_yaw, sin_yaw
    if use_mag:
        ex, ey = level_field(cth, sth, cph, sph, mx, my, mz)
        r = np.sqrt(ex * ex + ey * ey)
        if r > 0.0 and np.isfinite(r):
            Mx = ex / r
            My = ey / r
            c = Mx * nx + My * ny
            s = -My * nx + Mx * ny
    cyh, syh = _half(c, s)
    compose(cth, sth, cph, sph, cyh, syh, order, out)


@njit(cache=True)
def _fqa_many(accel, mag, use_mag, nx, ny, order):
    n = accel.shape[0]
    out = np.empty((n, 4))
    q = np.empty(4)
    for k in range(n):
        if use_mag:
            fqa_sample(accel[k, 0], accel[k, 1], accel[k, 2], mag[k, 0], mag[k, 1], mag[k, 2],
                       True, nx, ny, 1.0, 0.0, order, q)
        else:
            fqa_sample(accel[k, 0], accel[k, 1], accel[k, 2], 0.0, 0.0, 0.0,
                       False, nx, ny, 1.0, 0.0, order, q)
        out[k] = q
    return out


def normalized_reference(reference) -> tuple[float, float]:
    """(N_x, N_y): the horizontal direction of a NED-frame field given as a 2- or
    3-vector."""
    ref = np.asarray(reference, float).ravel()
    if ref.shape[0] not in (2, 3) or not np.all(np.isfinite(ref)):
        raise DataError(f"magnetic reference must be a finite 2- or 3-vector, got {reference!r}")
    r = float(np.hypot(ref[0], ref[1]))
    if r == 0.0:
        raise DataError("magnetic reference has no horizontal component")
    return float(ref[0] / r), float(ref[1] / r)


def fqa(accel: np.ndarray, mag: np.ndarray | None = None, reference=(1.0, 0.0), order: str = "yun") -> np.ndarray:
    """(N, 4) FQA quaternions (body → NED) from (N, 3) specific force (any unit)
    and an optional (N, 3) body-frame field; ``reference`` is the NED-frame field
    (only its horizontal direction is used). Without ``mag`` the yaw is 0."""
    a = np.ascontiguousarray(np.atleast_2d(np.asarray(accel, float)))
    m = None if mag is None else np.ascontiguousarray(np.atleast_2d(np.asarray(mag, float)))
    if m is not None and m.shape != a.shape:
        raise DataError(f"accel {a.shape} and mag {m.shape} differ in shape")
    nx, ny = normalized_reference(reference)
    out = _fqa_many(a, a if m is None else m, m is not None, nx, ny, ORDERS[order])
    return out


@njit(cache=True)
def level_field_direction(ax, ay, az, mx, my, mz):
    """(N_x, N_y) unit direction of the tilt-compensated field of one (mean)
    sample: the reference that makes this sample's FQA heading zero."""
    cth, sth, cph, sph = tilt_halves(ax, ay, az)
    ex, ey = level_field(cth, sth, cph, sph, mx, my, mz)
    r = np.sqrt(ex * ex + ey * ey)
    if r == 0.0 or not np.isfinite(r):
        return 1.0, 0.0
    return ex / r, ey / r
