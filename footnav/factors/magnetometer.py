"""Per-stance magnetic heading: tilt compensation and disturbance gating.

Inputs follow footnav's conventions: ``accel`` is specific force in the body frame,
m/s² (level at rest with z down it reads ``(0, 0, −g)``); ``mag`` is the field in
the same body frame in any unit (only its direction and relative norm are used).
Both are averaged over each stance ``[start, stop)``.

Math
----
At rest ``f_b = Rᵀ (0, 0, −g)`` with ``R = Rz(ψ) Ry(θ) Rx(φ)`` (body→NED, ZYX), so::

    φ = atan2(−f_y, −f_z),   θ = atan2(f_x, √(f_y² + f_z²))

(as :func:`footnav.rotations.level_attitude`). Levelling the mean field,
``m_l = Ry(θ) Rx(φ) m_b = Rz(−ψ) m_n``. The earth field in NED is
``m_n = B (cos I cos D, cos I sin D, sin I)`` (dip I, declination D), so the
horizontal part of ``m_l`` points at azimuth ``D − ψ`` and::

    ψ_mag = −atan2(m_l,y, m_l,x)          (yaw relative to magnetic north)
    dip   =  atan2(m_l,z, √(m_l,x² + m_l,y²))

Gating: indoor fields are distorted by steel and electronics, which changes the
field norm and the dip as well as the direction. Each stance's norm and dip are
compared with the walk's robust reference (the median over the stances that are
real rests: mean specific-force norm within ``accel_tol`` of its median, at least
``min_samples`` long); a stance is accepted when it is such a rest,
``|‖m‖/median − 1| ≤ norm_tol``, ``|dip − median dip| ≤ dip_tol`` and the
within-stance heading spread is ``≤ spread_tol`` (a moving foot or a changing
field). The heading σ is the base σ combined with that spread.

Reference heading (``reference``):

* ``"first"`` — headings relative to the first *accepted* stance, which gets 0:
  consistent with an estimator that starts at yaw 0 (unknown true north);
* ``"north"`` — true heading, ``ψ_mag + declination_rad``;
* a number — the first accepted stance gets that heading, the rest follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from footnav.base import Algorithm
from footnav.errors import ConfigError, DataError
from footnav.rotations import quat_to_matrix, wrap_angle

DEG = math.pi / 180.0


@dataclass
class MagneticGate(Algorithm):
    """Which stances' magnetic headings to trust (thresholds vs a reference field).

    reference: the field the stances are held to: ``"median"`` (default: the
        median norm and dip over the walk's rest stances, the walk's typical field)
        or ``"first"`` (the first rest stance's, the field where the walk starts:
        the EKF's per-sample rule, which on llio-own's indoor walks is the one
        whose headings help, docs/results/llio-magnetometer.md).
    norm_tol: allowed relative deviation of the field norm from the reference.
    dip_tol_rad: allowed deviation of the dip angle from the reference dip, rad.
    spread_tol_rad: allowed within-stance circular std of the heading, rad.
    accel_tol: allowed relative deviation of the stance-mean specific-force norm
        from its median over stances (a "stance" detected in a swing, where the
        mean specific force is not gravity, gives a wrong tilt and so a wrong heading).
    min_samples: stances shorter than this are rejected.
    """

    reference: str = "median"
    norm_tol: float = 0.10
    dip_tol_rad: float = 8.0 * DEG
    spread_tol_rad: float = 3.0 * DEG
    accel_tol: float = 0.03
    min_samples: int = 3

    def __post_init__(self) -> None:
        for name in ("norm_tol", "dip_tol_rad", "spread_tol_rad", "accel_tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ConfigError(f"MagneticGate.{name} must be a positive number, got {v!r}")
        if int(self.min_samples) < 1:
            raise ConfigError(f"MagneticGate.min_samples must be ≥ 1, got {self.min_samples!r}")
        if self.reference not in ("median", "first"):
            raise ConfigError(f"MagneticGate.reference must be 'median' or 'first', got {self.reference!r}")


@dataclass(frozen=True)
class HeadingMeasurements:
    """Per-stance magnetic headings (arrays of length K, one per stance).

    intervals: (K, 2) [start, stop) sample indices of the stances.
    heading: (K,) rad, yaw in the frame chosen by ``reference`` (wrapped to (−π, π]).
    magnetic_heading: (K,) rad, yaw relative to magnetic north.
    sigma: (K,) rad, 1-σ of ``heading``.
    accepted: (K,) bool, passed the disturbance gate.
    field_norm: (K,) mean-field norm, in the magnetometer's unit.
    dip: (K,) rad, dip angle of the levelled field (positive down).
    spread: (K,) rad, within-stance circular std of the heading.
    reference_heading: the magnetic heading that maps to ``reference_value``
        (``heading = wrap(magnetic_heading − reference_heading + reference_value)``).
    reference_value: heading assigned to the reference (0 for ``"first"``).
    """

    intervals: np.ndarray
    heading: np.ndarray
    magnetic_heading: np.ndarray
    sigma: np.ndarray
    accepted: np.ndarray
    field_norm: np.ndarray
    dip: np.ndarray
    spread: np.ndarray
    reference_heading: float
    reference_value: float

    def __len__(self) -> int:
        return int(self.heading.shape[0])

    @property
    def n_accepted(self) -> int:
        return int(np.count_nonzero(self.accepted))


def interval_means(x: np.ndarray, iv: np.ndarray) -> np.ndarray:
    """(K, ...) mean of ``x`` (N, ...) over each [start, stop) interval of ``iv`` (K, 2)."""
    csum = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    return (csum[iv[:, 1]] - csum[iv[:, 0]]) / (iv[:, 1] - iv[:, 0]).reshape((-1,) + (1,) * (x.ndim - 1))


def level_field(accel: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """Rotate body-frame fields ``mag`` (…, 3) into the yaw-only (levelled) frame
    using roll and pitch from the specific force ``accel`` (…, 3)."""
    f = np.asarray(accel, float)
    m = np.asarray(mag, float)
    roll = np.arctan2(-f[..., 1], -f[..., 2])
    pitch = np.arctan2(f[..., 0], np.hypot(f[..., 1], f[..., 2]))
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    # Rx(φ) m
    y1 = cr * m[..., 1] - sr * m[..., 2]
    z1 = sr * m[..., 1] + cr * m[..., 2]
    # Ry(θ) (…)
    x2 = cp * m[..., 0] + sp * z1
    z2 = -sp * m[..., 0] + cp * z1
    return np.stack([x2, y1, z2], axis=-1)


def tilt_compensated_heading(accel: np.ndarray, mag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ψ_mag, dip) in rad for body-frame specific force and field (…, 3) each."""
    ml = level_field(accel, mag)
    psi = -np.arctan2(ml[..., 1], ml[..., 0])
    dip = np.arctan2(ml[..., 2], np.hypot(ml[..., 0], ml[..., 1]))
    return psi, dip


def stance_headings(
    accel: np.ndarray,
    mag: np.ndarray,
    stance_intervals: np.ndarray,
    reference: str | float = "first",
    declination_rad: float = 0.0,
    gate: MagneticGate | None = None,
    sigma_rad: float = 5.0 * DEG,
) -> HeadingMeasurements:
    """Tilt-compensated heading of each stance from mean accel and mean field.

    Parameters
    ----------
    accel, mag: (N, 3) body-frame specific force (m/s²) and magnetic field.
    stance_intervals: (K, 2) [start, stop) sample indices (``footnav.data.model.intervals``).
    reference: ``"first"``, ``"north"`` or a heading in rad (module docstring).
    declination_rad: magnetic declination (east positive), used with ``"north"``.
    gate: :class:`MagneticGate` (defaults when None).
    sigma_rad: base 1-σ of an accepted heading, rad.
    """
    gate = MagneticGate() if gate is None else gate
    accel = np.asarray(accel, float)
    mag = np.asarray(mag, float)
    if accel.ndim != 2 or accel.shape[1] != 3 or mag.shape != accel.shape:
        raise DataError(f"stance_headings needs N×3 accel and mag of equal shape, got {accel.shape} and {mag.shape}")
    iv = np.asarray(stance_intervals, dtype=np.int64).reshape(-1, 2)
    n = accel.shape[0]
    if len(iv) and (iv.min() < 0 or iv.max() > n or np.any(iv[:, 1] <= iv[:, 0])):
        raise DataError(f"stance intervals must be non-empty [start, stop) ranges within 0..{n}")
    if not (math.isfinite(sigma_rad) and sigma_rad > 0):
        raise ConfigError(f"heading sigma must be positive, got {sigma_rad!r}")
    k = len(iv)
    if k == 0:
        e = np.zeros(0)
        return HeadingMeasurements(iv, e, e, e, np.zeros(0, bool), e, e, e, float("nan"), 0.0)

    f_mean = interval_means(accel, iv)
    m_mean = interval_means(mag, iv)
    psi_mag, dip = tilt_compensated_heading(f_mean, m_mean)
    norm = np.linalg.norm(m_mean, axis=1)

    # Within-stance spread: per-sample heading with the stance's mean tilt (the
    # per-sample accel is noisy), circular std from the mean resultant length.
    lengths = iv[:, 1] - iv[:, 0]
    owner = np.repeat(np.arange(k), lengths)
    idx = _ranges(iv)
    psi_s, _ = tilt_compensated_heading(f_mean[owner], mag[idx])
    c = np.bincount(owner, np.cos(psi_s), minlength=k) / lengths
    s = np.bincount(owner, np.sin(psi_s), minlength=k) / lengths
    r = np.clip(np.hypot(c, s), 1e-12, 1.0)
    spread = np.sqrt(-2.0 * np.log(r))

    f_norm = np.linalg.norm(f_mean, axis=1)
    finite = np.isfinite(psi_mag) & np.isfinite(dip) & np.isfinite(norm) & np.isfinite(spread) & (norm > 0)
    f_ref = float(np.median(f_norm[finite])) if np.any(finite) else float("nan")
    with np.errstate(invalid="ignore"):
        # stances that are real rests: the field references are taken over these only
        rest = finite & (np.abs(f_norm / f_ref - 1.0) <= gate.accel_tol) & (lengths >= int(gate.min_samples))
    if np.any(rest) and gate.reference == "first":
        first = int(np.flatnonzero(rest)[0])
        norm_ref, dip_ref = float(norm[first]), float(dip[first])
    elif np.any(rest):
        norm_ref = float(np.median(norm[rest]))
        dip_ref = float(np.median(dip[rest]))
    else:
        norm_ref, dip_ref = float("nan"), float("nan")
    with np.errstate(invalid="ignore"):
        accepted = (
            rest
            & (np.abs(norm / norm_ref - 1.0) <= gate.norm_tol)
            & (np.abs(dip - dip_ref) <= gate.dip_tol_rad)
            & (spread <= gate.spread_tol_rad)
        )

    if isinstance(reference, str):
        if reference == "first":
            ref_psi = float(psi_mag[np.argmax(accepted)]) if accepted.any() else float("nan")
            ref_val = 0.0
        elif reference == "north":
            ref_psi, ref_val = 0.0, float(declination_rad)
        else:
            raise ConfigError(f"heading reference must be 'first', 'north' or a number, got {reference!r}")
    else:
        try:
            ref_val = float(reference)
        except (TypeError, ValueError):
            raise ConfigError(f"heading reference must be 'first', 'north' or a number, got {reference!r}") from None
        ref_psi = float(psi_mag[np.argmax(accepted)]) if accepted.any() else float("nan")
    heading = wrap_angle(psi_mag - ref_psi + ref_val) if math.isfinite(ref_psi) else np.full(k, np.nan)
    sigma = np.hypot(sigma_rad, np.where(np.isfinite(spread), spread, np.inf))
    return HeadingMeasurements(
        intervals=iv,
        heading=heading,
        magnetic_heading=psi_mag,
        sigma=sigma,
        accepted=accepted,
        field_norm=norm,
        dip=dip,
        spread=spread,
        reference_heading=ref_psi,
        reference_value=ref_val,
    )


def check_heading_settings(owner: str, gate, piece_s) -> None:
    """The magnetic-heading settings both estimators share: ``gate`` a
    :class:`MagneticGate` and ``piece_s`` None or a positive number of seconds;
    one-line :class:`ConfigError` naming ``owner`` otherwise."""
    if piece_s is not None and not (isinstance(piece_s, (int, float)) and not isinstance(piece_s, bool)
                                    and math.isfinite(piece_s) and piece_s > 0):
        raise ConfigError(f"{owner}: mag_piece_s must be a positive number of seconds or null, got {piece_s!r}")
    if not isinstance(gate, MagneticGate):
        raise ConfigError(f"{owner}: mag_gate must be a MagneticGate, got {type(gate).__name__}")


def piece_samples(piece_s: float | None, period: float) -> int | None:
    """``mag_piece_s`` (s) as a whole number of samples at ``period`` (s), at least
    one; None stays None (one heading per stance)."""
    return None if piece_s is None else max(1, int(round(piece_s / period)))


def split_intervals(iv: np.ndarray, length: int | None) -> np.ndarray:
    """(M, 2) the [start, stop) intervals ``iv`` (K, 2) cut into consecutive pieces
    of ``length`` samples (the last piece of each the remainder); ``iv`` unchanged
    when ``length`` is None. Headings over short pieces of a stance rather than its
    whole: what a filter updating every ``length`` samples of a stance sees."""
    iv = np.asarray(iv, dtype=np.int64).reshape(-1, 2)
    if length is None:
        return iv
    length = int(length)
    if length < 1:
        raise ConfigError(f"heading piece length must be at least 1 sample, got {length}")
    n = -(-(iv[:, 1] - iv[:, 0]) // length)  # pieces per interval
    owner = np.repeat(np.arange(len(iv)), n)
    first = np.repeat(np.cumsum(n) - n, n)
    start = iv[owner, 0] + (np.arange(int(n.sum())) - first) * length
    return np.column_stack([start, np.minimum(start + length, iv[owner, 1])])


def _ranges(iv: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(a, b)`` for each row, vectorised."""
    lengths = iv[:, 1] - iv[:, 0]
    starts = np.repeat(iv[:, 0] - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    return starts + np.arange(int(lengths.sum()))


def stream_headings(stream, stance_intervals: np.ndarray, **kwargs) -> HeadingMeasurements:
    """:func:`stance_headings` for an :class:`~footnav.data.model.ImuStream`: its
    accel and mag are first rotated by the stream's ``mounting`` into the body
    (bracket) frame, so the headings are of the body x axis. Raises
    :class:`DataError` when the stream has no magnetometer."""
    if stream.mag is None:
        raise DataError(f"stream {stream.name!r} has no magnetometer; cannot use magnetic heading")
    Rm = quat_to_matrix(np.asarray(stream.mounting, float))
    accel = stream.accel @ Rm.T
    mag = stream.mag @ Rm.T
    return stance_headings(accel, mag, stance_intervals, **kwargs)


def heading_offset(measurements: HeadingMeasurements, yaw: np.ndarray) -> float:
    """Robust rotation about the vertical (rad) taking an estimate's stance yaws
    ``yaw`` (K,) onto the accepted magnetic headings: the circular median-of-sines
    offset ``wrap(heading − yaw)`` over accepted stances; NaN when none is accepted.
    Rotate a dead-reckoned initial path by it before adding heading factors, so the
    optimiser does not have to turn the whole walk."""
    yaw = np.asarray(yaw, float)
    if yaw.shape != measurements.heading.shape:
        raise DataError(f"heading_offset needs one yaw per stance ({measurements.heading.shape[0]}), got {yaw.shape}")
    ok = measurements.accepted & np.isfinite(yaw)
    if not ok.any():
        return float("nan")
    d = wrap_angle(measurements.heading[ok] - yaw[ok])
    return float(math.atan2(np.median(np.sin(d)), np.median(np.cos(d))))
