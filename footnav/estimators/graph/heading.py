"""Magnetic heading in the smoother: gated per-stance headings as yaw factors.

Each stance whose tilt-compensated field passes the disturbance gate
(:func:`footnav.factors.magnetometer.stream_headings`, true north: magnetic
heading + declination) gives one Huber-robust yaw measurement on its middle
keyframe, as the built-in rank-one ``PriorFactorPose3`` of
:func:`footnav.factors.yaw.make_yaw_prior` (a Python ``CustomFactor`` makes each
Levenberg-Marquardt iteration of a long walk many times dearer, its callback
copying the values: :mod:`footnav.factors.yaw`). The headings are in true north, so the dead-reckoned initial path is
first turned about the vertical onto them
(:func:`footnav.factors.magnetometer.heading_offset`) and the smoother's gauge
prior then leaves the first yaw free: otherwise a fixed first yaw and the
magnetic headings pull against each other (and with headings relative to the
first stance, a rejected first stance shifts the reference).
"""

from __future__ import annotations

import gtsam
import numpy as np

from footnav.errors import ConfigError
from footnav.estimators.graph.builder import X
from footnav.estimators.graph.keyframes import Keyframes
from footnav.factors.magnetometer import HeadingMeasurements, heading_offset, split_intervals, stream_headings
from footnav.factors.yaw import make_yaw_prior


def stance_middle_keyframes(kfs: Keyframes) -> np.ndarray:
    """(S,) keyframe position of the middle keyframe of each stance, -1 for none."""
    out = np.full(len(kfs.stances), -1, dtype=np.int64)
    pos = np.flatnonzero(kfs.in_stance)
    if len(pos):
        sid = kfs.stance_id[pos]  # ascending: keyframes and stances are sorted
        ids = np.arange(len(kfs.stances))
        first = np.searchsorted(sid, ids, side="left")
        last = np.searchsorted(sid, ids, side="right")
        has = last > first
        out[has] = pos[first[has] + (last[has] - first[has]) // 2]
    return out


def piece_keyframes(kfs: Keyframes, pieces: np.ndarray) -> np.ndarray:
    """(M,) keyframe position of the stance keyframe nearest the middle sample of
    each piece [start, stop) of a stance, -1 when none lies inside the piece."""
    pos = np.flatnonzero(kfs.in_stance)
    out = np.full(len(pieces), -1, dtype=np.int64)
    if len(pos) == 0 or len(pieces) == 0:
        return out
    at = np.asarray(kfs.index, np.int64)[pos]
    mid = (pieces[:, 0] + pieces[:, 1] - 1) // 2
    right = np.minimum(np.searchsorted(at, mid), len(at) - 1)
    left = np.maximum(right - 1, 0)
    j = np.where(np.abs(at[left] - mid) <= np.abs(at[right] - mid), left, right)
    inside = (at[j] >= pieces[:, 0]) & (at[j] < pieces[:, 1])
    out[inside] = pos[j[inside]]
    return out


def magnetic_headings(prim, kfs: Keyframes, R_nb: np.ndarray, declination: float, sigma: float, gate=None,
                      piece: int | None = None):
    """``(measurements, offset, keyframes)``: the gated true-north headings of stream
    ``prim`` over its stances (or, with ``piece`` samples, over consecutive pieces of
    them: :func:`~footnav.factors.magnetometer.split_intervals`), the rotation about
    the vertical (rad) taking the initial yaws (keyframe body attitudes ``R_nb``)
    onto them, and the keyframe each measurement acts on (-1: none); ``None``
    when none passes the gate (``gate``: a
    :class:`~footnav.factors.magnetometer.MagneticGate`, None its defaults).
    :class:`ConfigError` when the stream has no magnetometer."""
    if not prim.has_mag:
        raise ConfigError(f"graph: use_magnetometer is set but stream {prim.name!r} has no magnetometer")
    iv = split_intervals(kfs.stances, piece)
    hm = stream_headings(prim, iv, reference="north", declination_rad=declination, sigma_rad=sigma, gate=gate)
    kf = stance_middle_keyframes(kfs) if piece is None else piece_keyframes(kfs, iv)
    yaw = np.full(len(iv), np.nan)
    ok = kf >= 0
    yaw[ok] = np.arctan2(R_nb[kf[ok], 1, 0], R_nb[kf[ok], 0, 0])
    offset = heading_offset(hm, yaw)
    if not np.isfinite(offset):
        return None
    return hm, offset, kf


def add_heading_factors(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, hm: HeadingMeasurements,
                        keyframes: np.ndarray) -> int:
    """Add a yaw prior (tilt reference: the keyframe's value in ``values``) at the
    keyframe of each accepted measurement (``keyframes``, -1: none); returns how
    many were added."""
    n = 0
    for i in np.flatnonzero(hm.accepted & (keyframes >= 0)):
        k = int(keyframes[i])
        graph.add(make_yaw_prior(X(k), float(hm.heading[i]), float(hm.sigma[i]), values.atPose3(X(k)), robust="huber"))
        n += 1
    return n


def rotate_about_vertical(angle: float, R_nb: np.ndarray, p_b: np.ndarray, v_b: np.ndarray):
    """Keyframe states turned by ``angle`` (rad) about the NED z axis through the
    first position."""
    c, s = np.cos(angle), np.sin(angle)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ R_nb, (p_b - p_b[0]) @ Rz.T + p_b[0], v_b @ Rz.T
