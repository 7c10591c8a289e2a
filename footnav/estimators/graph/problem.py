"""The smoother's factor graph for one walk, as one typed object (:class:`GraphProblem`).

:func:`build_problem` turns the prepared inputs (time-aligned streams, stance
flags, keyframes, gravity, noise) into the initial values and the factors
(:mod:`~footnav.estimators.graph.builder` for the factor primitives):

1. initial states: each unit's stance bias estimate removed from the primary
   stream, ZUPT-reset dead reckoning (:mod:`~footnav.estimators.graph.initialise`),
   turned onto the magnetic headings when they are used;
2. preintegration per unit and keyframe interval; intervals holding a gyro sample
   beyond the trust limit are preintegrated again with the affected axes loosened
   (:mod:`~footnav.estimators.graph.gyro_limit`);
3. factors: IMU, bias chain (or per-keyframe biases), bias priors, gauge, ZUPT and
   no-motion (:mod:`~footnav.estimators.graph.stance`), magnetic heading.

The solvers (:mod:`~footnav.estimators.graph.solve`) and the output
(:mod:`~footnav.estimators.graph.output`) read only the problem.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field

import gtsam
import numpy as np

from footnav.estimators.graph import builder
from footnav.estimators.graph.builder import B, V, X, ImuNoise
from footnav.estimators.graph.constraints import MapFit, Snapped, apply_fit, gauge_noise, map_fit
from footnav.estimators.graph.constraints import add_factors as add_constraint_factors
from footnav.estimators.graph.gyro_limit import loosen_flagged
from footnav.estimators.graph.heading import add_heading_factors, magnetic_headings, rotate_about_vertical
from footnav.estimators.graph.initialise import initial_states
from footnav.estimators.graph.keyframes import Keyframes
from footnav.estimators.graph.stance import StanceModel, stance_model
from footnav.estimators.graph.unit_noise import ArrayCalibration, UnitModel, at_primary_point, calibrate_units, unit_models
from footnav.factors.magnetometer import piece_samples
from footnav.factors.yaw import yaw_free_pose_prior_noise
from footnav.rotations import quat_to_matrix
from footnav.sensors import SENSOR_MODELS, ImuNoiseModel, sensor_model

#: smallest bias change allowed between gait cycles (accel m/s², gyro rad/s), 1 σ
BIAS_STEP_FLOOR = (1e-4, 1e-5)
#: flags of a timestamp gap in ``gap_codes``: a gap (over ``gap_limit``), its motion
#: unknown (:func:`~footnav.preprocessing.gaps.unknown_gaps`), outside stance
GAP, GAP_UNKNOWN, GAP_MOVING = 1, 2, 4


@dataclass
class GraphProblem:
    """A walk's factor graph and what the solvers and the output need beside it.

    Attributes
    ----------
    graph, values: the factors and the initial values (keys ``X(k)``, ``V(k)``,
        ``B(s, b)``, :mod:`~footnav.estimators.graph.builder`).
    keyframes: the keyframe layout (sample indices, stance membership).
    streams: the time-aligned streams, primary first (as preintegrated).
    t: (N,) s from the first sample.
    stance: (N,) bool, the stance flags the keyframes were placed from.
    gravity: m/s².
    bias_of: (K,) bias key index of each keyframe.
    stance_model: ZUPT sigmas and no-motion pairs.
    zupt_factor: keyframe position → index of its ZUPT factor in ``graph``.
    R_bs: per stream, mounting rotation (body ← sensor). No lever arm: the body
        reference point is the primary sensor (:func:`at_primary_point`).
    units: per stream, the bias and noise model used.
    calibration: the array's relative scale / misalignment corrections (None: single
        stream or off); ``streams`` are the corrected members.
    loosened_intervals: IMU factors loosened beyond the gyro trust limit.
    heading_factors: magnetic heading factors added.
    """

    graph: gtsam.NonlinearFactorGraph
    values: gtsam.Values
    keyframes: Keyframes
    streams: list
    t: np.ndarray
    stance: np.ndarray
    gravity: float
    bias_of: np.ndarray
    stance_model: StanceModel
    zupt_factor: dict[int, int]
    R_bs: list[np.ndarray]
    units: list[UnitModel] = field(default_factory=list)
    calibration: ArrayCalibration | None = None
    loosened_intervals: int = 0
    heading_factors: int = 0
    constraints: "ConstraintFactors | None" = None
    map_frame: bool = False

    @property
    def n_bias(self) -> int:
        return int(self.bias_of[-1]) + 1


def resolve_sensor_model(name: str, recording) -> ImuNoiseModel:
    """The sensor model ``name``; ``"auto"``: the recording's ``sensor_model``
    metadata when it is a known model, else ``"generic-mems"``."""
    if name == "auto":
        name = str(recording.metadata.get("sensor_model", "generic-mems"))
        if name not in SENSOR_MODELS:
            name = "generic-mems"
    return sensor_model(name)


def imu_noise(cfg, model: ImuNoiseModel, rate_hz: float | None = None) -> ImuNoise:
    """The factors' noise from the smoother's settings ``cfg`` and the sensor
    model: white-noise densities never below the sensor's own, bias priors and
    random walks scaled from the sensor's. With ``cfg.accel_noise_rate_hz`` and the
    stream's ``rate_hz``, the accelerometer's model-error density is
    ``accel_noise × (accel_noise_rate_hz / rate_hz)^1.5``: holding a point sample
    over its interval misses about ``½ j Δt²`` of velocity per step (``j`` the
    jerk), a white density of ``½ j Δt^1.5``."""
    accel = cfg.accel_noise
    ref = getattr(cfg, "accel_noise_rate_hz", None)
    if ref is not None and rate_hz:
        accel = accel * (float(ref) / float(rate_hz)) ** 1.5
    return ImuNoise(
        gyro_density=max(cfg.gyro_noise, model.gyro_arw),
        accel_density=max(accel, model.accel_vrw),
        gyro_bias_rw=model.gyro_bias_rw * cfg.bias_rw_scale,
        accel_bias_rw=model.accel_bias_rw * cfg.bias_rw_scale,
        gyro_bias_sigma=model.gyro_bias_sigma * cfg.bias_prior_scale,
        accel_bias_sigma=model.accel_bias_sigma * cfg.bias_prior_scale,
        integration_sigma=cfg.integration_sigma,
    )


def bias_index(kfs: Keyframes, bias_chain: str) -> np.ndarray:
    """(K,) bias key index of each keyframe: the keyframe itself
    (``bias_chain="keyframe"``), or its gait cycle (cycles start at stance starts)."""
    if bias_chain == "keyframe":
        return np.arange(kfs.n)
    starts = kfs.stances[:, 0]
    return np.searchsorted(starts, kfs.index, side="right").astype(np.int64)


def _loosened_interval(axis_scale, i, *, noise, gravity, body_P_sensor, combined, backend, t, stream, idx):
    """Interval ``i``'s measurement preintegrated again from its own samples with the
    gyro density multiplied per axis by ``axis_scale``."""
    p = builder.preintegration_params(noise, gravity, body_P_sensor, combined, gyro_axis_scale=axis_scale)
    a, b = int(idx[i]), int(idx[i + 1]) + 1  # this interval's samples only
    return builder.preintegrate(p, backend, t[a:b], stream.gyro[a:b], stream.accel[a:b], [0, b - a - 1],
                                combined=combined)[0]


@dataclass
class ConstraintFactors:
    """The constraints of a problem: ``snapped`` (:class:`~footnav.estimators.graph.constraints.Snapped`),
    ``fit`` (how the initial path was put into the map frame), ``factor_index``
    (graph index of each constraint's factor, in ``snapped`` order), ``R_init``."""

    snapped: Snapped
    fit: MapFit
    factor_index: list[int]
    R_init: np.ndarray | None = None  # (K,3,3) initial attitudes the revisit factors were made with


def build_problem(cfg, streams, t, stance, kfs: Keyframes, g: float, noise: ImuNoise, timing: dict,
                  trust_masks=None, trust_scale: float = 50.0, snapped: Snapped | None = None,
                  border=None, calibration: ArrayCalibration | None = None, initial=None,
                  gap_codes=None) -> GraphProblem:
    """The factor graph of one walk. ``cfg`` carries the model settings (a
    :class:`~footnav.estimators.graph.GraphSmoother`); ``trust_masks``: per stream
    an (N, 3) bool mask of gyro samples beyond the trust limit (or None), whose
    intervals get the gyro density × ``trust_scale`` on the flagged axes (an
    array's joint flags: :func:`~footnav.estimators.graph.array.joint_masks`);
    ``timing`` receives the seconds spent in ``initialise``, ``preintegration``
    and ``build``. ``calibration``: the array's relative calibration, already
    applied to ``streams`` (None: with ``cfg.array_calibration`` an array is
    calibrated here, :func:`~footnav.estimators.graph.unit_noise.calibrate_units`).

    ``snapped``: constraints tied to keyframes
    (:mod:`~footnav.estimators.graph.constraints`): the initial path is fitted to
    the anchors and the gauge frees what they fix. ``border``: a window's start
    (:class:`~footnav.estimators.graph.windows.Border`): the initial path is moved
    onto the previous window's solved state there, and priors from that state
    replace the gauge and the first bias prior. ``initial``: keyframe body states
    ``(R_nb (K, 3, 3), p_b (K, 3) m, v_b (K, 3) m/s)`` to start from in place of
    the dead-reckoned path (a solved walk, e.g. the lap-by-lap windows').
    ``gap_codes``: (N,) int8, the interval ending at the sample is a timestamp gap
    (:data:`GAP`, with :data:`GAP_UNKNOWN` and :data:`GAP_MOVING`), bounded by
    keyframes: the sample before it is replaced (:func:`_gap_samples`) and, outside
    stance, its IMU factors get the densities of ``cfg.gap_accel_sigma`` and
    ``cfg.gap_rate_sigma`` (:func:`_bridge_gaps`)."""
    t0 = time.perf_counter()
    R_bs = [quat_to_matrix(s.mounting) for s in streams]
    idx = kfs.index
    if calibration is None and len(streams) > 1 and getattr(cfg, "array_calibration", False):
        streams, calibration = calibrate_units(streams)
    # the body reference point is the primary sensor (at_primary_point): no lever
    # arm reaches GTSAM's body_P_sensor, whose correction drops α × r
    streams = at_primary_point(streams)
    prim = streams[0]
    units = unit_models(streams, stance, g, noise, cfg.per_unit_noise, cfg.bias_init,
                        array_noise=getattr(cfg, "array_noise", "stance"), calibration=calibration)
    gap_k = _gap_starts(gap_codes, idx)
    if len(gap_k):
        code = np.asarray(gap_codes)[idx[gap_k + 1]]
        unknown = (code & GAP_UNKNOWN) > 0
        raw = streams  # attitudes do not depend on a swing sample's specific force: R_nb first
        streams = _gap_samples(raw, units, R_bs, idx[gap_k], unknown)
        prim = streams[0]
    prim_c = dataclasses.replace(prim, gyro=prim.gyro - units[0].bias[3:], accel=prim.accel - units[0].bias[:3])
    if initial is None:
        R_nb, p_b, v_b = initial_states(prim_c, t, stance, g, R_bs[0], cfg.initial_yaw, idx)
    else:
        R_nb, p_b, v_b = (np.array(a, float) for a in initial)
    if len(gap_k):
        streams = _gap_samples(raw, units, R_bs, idx[gap_k], unknown, R_nb[gap_k], g)
        prim = streams[0]
        if initial is None:
            prim_c = dataclasses.replace(prim, gyro=prim.gyro - units[0].bias[3:], accel=prim.accel - units[0].bias[:3])
            R_nb, p_b, v_b = initial_states(prim_c, t, stance, g, R_bs[0], cfg.initial_yaw, idx)
    headings = None
    if cfg.use_magnetometer:
        piece = piece_samples(cfg.mag_piece_s, float(np.median(np.diff(t))))
        headings = magnetic_headings(prim, kfs, R_nb, cfg.declination, cfg.mag_sigma, cfg.mag_gate, piece)
    if headings is not None:
        R_nb, p_b, v_b = rotate_about_vertical(headings[1], R_nb, p_b, v_b)
    fit = MapFit()
    if snapped is not None and snapped.anchors and border is None:
        fit = map_fit(snapped, p_b)
        R_nb, p_b, v_b = apply_fit(fit, R_nb, p_b, v_b)
    if border is not None:
        R_nb, p_b, v_b = border.move_onto(R_nb, p_b, v_b)
    timing["initialise"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    combined = cfg.bias_chain == "keyframe"
    masks = list(trust_masks) if trust_masks is not None else [None] * len(streams)
    pims, loosened = _preintegrate_all(streams, t, idx, g, units, R_bs, combined, cfg.backend,
                                       masks, trust_scale)
    moving_k = gap_k[(code & GAP_MOVING) > 0] if len(gap_k) else gap_k
    if len(moving_k):
        _bridge_gaps(pims, moving_k, cfg.gap_accel_sigma, cfg.gap_rate_sigma, streams=streams, t=t, idx=idx,
                     gravity=g, units=units, R_bs=R_bs, R_nb=R_nb, combined=combined, backend=cfg.backend)
    timing["preintegration"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    bias_of = bias_index(kfs, cfg.bias_chain)
    n_bias = int(bias_of[-1]) + 1
    for k in range(kfs.n):
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(R_nb[k]), p_b[k]))
        values.insert(V(k), v_b[k].copy())
    for si in range(len(streams)):
        for b in range(n_bias):
            values.insert(B(si, b), gtsam.imuBias.ConstantBias(units[si].bias[:3], units[si].bias[3:]))
    for si in range(len(streams)):
        _add_imu_and_bias_factors(graph, cfg.backend, combined, si, pims[si], units[si], kfs, bias_of, t,
                                  bias_prior=border is None)
    if border is not None:
        border.add_priors(graph)
    elif fit.in_map_frame:
        graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(gtsam.Rot3(R_nb[0]), p_b[0]),
                                         gauge_noise(R_nb[0], fit, 0.05, 1e-3, 1e-3, free_yaw=headings is not None)))
        graph.add(gtsam.PriorFactorVector(V(0), v_b[0].copy(), gtsam.noiseModel.Isotropic.Sigma(3, 1.0)))
    else:
        _add_gauge(graph, R_nb[0], p_b[0], v_b[0], yaw_free=headings is not None)
    sm = stance_model(kfs, prim.gyro, prim.accel, g, cfg.zupt_sigma, cfg.zupt_lever, cfg.still_gyro, cfg.still_accel,
                      max(1, int(round(0.5 * cfg.stance_dt / max(np.median(np.diff(t)), 1e-6)))))
    zupt_factor = _add_stance_factors(graph, kfs, sm, cfg.zupt_huber, cfg.still_sigma_rot, cfg.still_sigma_pos)
    heading_factors = 0
    if headings is not None:
        heading_factors = add_heading_factors(graph, values, headings[0], headings[2])
    cons = None
    if snapped is not None and snapped.n:
        cons = ConstraintFactors(snapped, fit, add_constraint_factors(graph, snapped, R_nb, getattr(cfg, "constraint_huber", 0.0)),
                                 R_init=R_nb if snapped.revisits else None)
    timing["build"] = time.perf_counter() - t0
    return GraphProblem(graph=graph, values=values, keyframes=kfs, streams=list(streams), t=t, stance=stance,
                        gravity=g, bias_of=bias_of, stance_model=sm, zupt_factor=zupt_factor, R_bs=R_bs,
                        units=units, calibration=calibration, loosened_intervals=loosened, heading_factors=heading_factors,
                        constraints=cons, map_frame=fit.in_map_frame or (border is not None and border.map_frame))


def _preintegrate_all(streams, t, idx, g, units, R_bs, combined, backend, masks, scale):
    """Per stream, one preintegrated measurement per keyframe interval, and how
    many intervals were loosened over the samples flagged in ``masks``."""
    pims, loosened = [], 0
    for si, s in enumerate(streams):
        bps = None
        if not np.allclose(s.mounting, [1, 0, 0, 0]):
            bps = gtsam.Pose3(gtsam.Rot3(R_bs[si]), np.zeros(3))
        params = builder.preintegration_params(units[si].noise, g, bps, combined)
        pims.append(builder.preintegrate(params, backend, t, s.gyro, s.accel, idx, combined=combined))
        if masks[si] is not None:
            loose = functools.partial(_loosened_interval, noise=units[si].noise, gravity=g, body_P_sensor=bps,
                                      combined=combined, backend=backend, t=t, stream=s, idx=idx)
            loosened += loosen_flagged(pims[-1], masks[si], idx, scale, loose)
    return pims, loosened


def _gap_starts(gap_codes, idx) -> np.ndarray:
    """Keyframe positions ``k`` whose interval ``[idx[k], idx[k+1])`` ends at a gap
    in ``gap_codes`` (its two ends are keyframes, so it is that gap alone)."""
    if gap_codes is None:
        return np.zeros(0, np.int64)
    return np.flatnonzero(np.asarray(gap_codes)[np.asarray(idx, np.int64)[1:]] > 0)


def _gap_samples(streams, units, R_bs, sample, unknown, R_nb=None, gravity: float = 0.0) -> list:
    """``streams`` with each stream's samples ``sample`` (the last before a gap)
    replaced by what the foot most likely did over the gap:

    - a gap whose motion the samples bounding it tell (``unknown`` False): their
      mean, held over it (the trapezoid rule, the EKF's integration of a gap);
    - an unknown one (:func:`~footnav.preprocessing.gaps.unknown_gaps`): neutral,
      no rotation and, with ``R_nb`` (body attitudes there), the specific force
      that cancels gravity, each unit's bias added, so the foot keeps its attitude
      and velocity. Over a second of unseen walking the foot's mean rate is near
      zero; holding a swing's rate instead invents a turn of several radians, which
      the solver can meet by flipping the heading of the rest of the walk.

    On gapped pyshoe-vicon trials the mean beat the neutral sample on the gaps of
    a tenth to a third of a second and the neutral one was the better over joined
    gaps (``benchmarks/graph_gaps.py`` has the cases)."""
    sample = np.asarray(sample, np.int64)
    unknown = np.asarray(unknown, bool)
    out = []
    for si, s in enumerate(streams):
        gyro, accel = s.gyro.copy(), s.accel.copy()
        told, blind = sample[~unknown], sample[unknown]
        gyro[told] = 0.5 * (s.gyro[told] + s.gyro[told + 1])
        accel[told] = 0.5 * (s.accel[told] + s.accel[told + 1])
        gyro[blind] = units[si].bias[3:]
        if R_nb is not None and len(blind):
            f_b = np.einsum("kji,j->ki", R_nb[unknown], np.array([0.0, 0.0, -gravity]))  # R_nbᵀ (−g_n)
            accel[blind] = f_b @ R_bs[si] + units[si].bias[:3]  # R_bsᵀ f_b, row-wise
        out.append(dataclasses.replace(s, gyro=gyro, accel=accel))
    return out


def _bridge_gaps(pims, starts, accel_sigma, rate_sigma, *, streams, t, idx, gravity, units, R_bs, R_nb, combined,
                 backend) -> None:
    """Replace, in place, each stream's measurement over the keyframe intervals
    ``starts`` (each one gap outside stance, its sample replaced by
    :func:`_gap_samples`) by one with densities that let the foot do what
    it can unseen: velocity variance raised by ``(accel_sigma Δt)²`` and tilt
    variance by ``(rate_sigma Δt)²`` (m/s², rad/s; Δt the interval on the
    integration clock; ``R_nb`` the body attitudes at the intervals' starts, whose
    vertical sets the tilt axes), the EKF's inflation over a gap outside stance. A
    white density ``d`` over one sample of ``Δt`` adds ``d² Δt``, so the density
    becomes ``√(d₀² + σ² Δt)``. Heading keeps the sensor's density: nothing after
    the gap observes it, and freedom there is spent on misfit elsewhere (a turn of
    the rest of the walk); gravity at the next stance observes tilt."""
    idx = np.asarray(idx, np.int64)
    for si, s in enumerate(streams):
        bps = None if np.allclose(s.mounting, [1, 0, 0, 0]) else gtsam.Pose3(gtsam.Rot3(R_bs[si]), np.zeros(3))
        base = units[si].noise
        for k in map(int, starts):
            dt = float(t[idx[k + 1]] - t[idx[k]])
            nz = dataclasses.replace(base, accel_density=float(np.hypot(base.accel_density, accel_sigma * np.sqrt(dt))))
            p = builder.preintegration_params(nz, gravity, bps, combined)
            R = R_nb[k] @ R_bs[si]  # nav <- sensor at the gap: tilt about the level axes, heading about down
            tilt = base.gyro_density**2 + rate_sigma**2 * dt
            p.setGyroscopeCovariance(R.T @ np.diag([tilt, tilt, base.gyro_density**2]) @ R)
            a, b = int(idx[k]), int(idx[k + 1]) + 1
            pims[si][k] = builder.preintegrate(p, backend, t[a:b], s.gyro[a:b], s.accel[a:b], [0, b - a - 1],
                                               combined=combined)[0]


def _add_imu_and_bias_factors(graph, backend, combined, si, pims, unit, kfs, bias_of, t, bias_prior: bool = True) -> None:
    """Stream ``si``'s IMU factors, its bias chain between gait cycles (unless the
    bias is per keyframe, inside the combined factors) and its turn-on bias prior."""
    noise = unit.noise
    if combined:
        for k in range(kfs.n - 1):
            graph.add(builder.imu_factor(backend, k, k + 1, si, pims[k]))
    else:
        n_bias = int(bias_of[-1]) + 1
        for k in range(kfs.n - 1):
            graph.add(builder.imu_factor_shared_bias(backend, k, k + 1, si, int(bias_of[k]), pims[k]))
        starts = np.searchsorted(bias_of, np.arange(n_bias))
        tb = t[kfs.index[starts]]
        rw = np.r_[np.full(3, noise.accel_bias_rw), np.full(3, noise.gyro_bias_rw)]
        floor = np.r_[np.full(3, BIAS_STEP_FLOOR[0]), np.full(3, BIAS_STEP_FLOOR[1])]
        for b in range(n_bias - 1):
            dtb = max(float(tb[b + 1] - tb[b]), 1e-3)
            # floored: a navigation-grade random walk over a short cycle makes the
            # information ~1e12 and the marginals numerically indeterminate
            sig = np.maximum(rw * np.sqrt(dtb), floor)
            graph.add(gtsam.BetweenFactorConstantBias(B(si, b), B(si, b + 1), gtsam.imuBias.ConstantBias(),
                                                      gtsam.noiseModel.Diagonal.Sigmas(sig)))
    if not bias_prior:
        return
    b0 = gtsam.imuBias.ConstantBias(unit.bias[:3], unit.bias[3:])
    graph.add(gtsam.PriorFactorConstantBias(B(si, 0), b0, gtsam.noiseModel.Gaussian.Covariance(unit.bias_cov)))


def _add_gauge(graph, R0, p0, v0, yaw_free: bool) -> None:
    """Gauge on the first pose: tilt loose (gravity observes it), position fixed,
    yaw fixed unless the magnetometer gives the heading; a loose first velocity."""
    if yaw_free:
        gauge_nm = yaw_free_pose_prior_noise(R0, 0.05, 1e-3)
    else:
        gauge_nm = gtsam.noiseModel.Diagonal.Sigmas(np.array([0.05, 0.05, 1e-3, 1e-3, 1e-3, 1e-3]))
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(gtsam.Rot3(R0), p0), gauge_nm))
    graph.add(gtsam.PriorFactorVector(V(0), v0.copy(), gtsam.noiseModel.Isotropic.Sigma(3, 1.0)))


def _add_stance_factors(graph, kfs: Keyframes, sm: StanceModel, huber_k, sigma_rot, sigma_pos) -> dict[int, int]:
    """ZUPT factors on stance keyframes and no-motion factors over still runs;
    returns keyframe position → ZUPT factor index (rejection removes by index)."""
    zero = np.zeros(3)
    zupt_factor = {}
    for k in np.flatnonzero(kfs.in_stance):
        nm = builder.huber(gtsam.noiseModel.Isotropic.Sigma(3, float(sm.zupt_sigma[k])), huber_k)
        zupt_factor[int(k)] = graph.size()
        graph.add(gtsam.PriorFactorVector(V(int(k)), zero, nm))
    still_nm = gtsam.noiseModel.Diagonal.Sigmas(np.r_[np.full(3, sigma_rot), np.full(3, sigma_pos)])
    for a, b in sm.still_pairs:
        graph.add(gtsam.BetweenFactorPose3(X(int(a)), X(int(b)), gtsam.Pose3(), still_nm))
    return zupt_factor


__all__ = ["BIAS_STEP_FLOOR", "GraphProblem", "bias_index", "build_problem", "imu_noise", "resolve_sensor_model"]
