"""The smoother's inputs before the factors (:func:`prepare`): the stance pipeline,
an array on one time base (fused into one virtual IMU or calibrated per unit), the
keyframes, gravity, the noise, and the constraints tied to stance keyframes."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from footnav.arrays.resample import on_primary_time_base
from footnav.data.constraints import Constraints
from footnav.data.model import Recording
from footnav.data.validation.timing import JOIN_GAP_S, bridged_time, find_gaps
from footnav.errors import DataError, EstimationError
from footnav.estimators.graph import array, builder
from footnav.estimators.graph.constraints import snap
from footnav.estimators.graph.keyframes import select_keyframes
from footnav.estimators.graph.problem import GAP, GAP_MOVING, GAP_UNKNOWN, imu_noise, resolve_sensor_model
from footnav.estimators.graph.unit_noise import calibrate_units, spread_floored_noise
from footnav.preprocessing.gaps import unknown_gaps


@dataclass
class Prepared:
    """What :func:`prepare` hands the problem builder (and the windows)."""

    streams: list
    t: np.ndarray  # s from the first sample
    stance: np.ndarray
    kfs: object
    g: float
    noise: object
    snapped: object
    t_abs: np.ndarray  # the recording's own stamps
    masks: list  # per stream, (N, 3) gyro samples beyond the trust limit, or None
    calibration: object = None  # an array's relative calibration, applied to streams
    #: (N,) int8, the interval ending at the sample: 0 no gap, else GAP with the flags
    #: GAP_UNKNOWN (its motion unknown) and GAP_MOVING (outside stance), problem.py
    gap_codes: np.ndarray | None = None


def prepare(est, recording: Recording, constraints: Constraints | None) -> Prepared:
    """Everything before the factors for the smoother ``est`` (its settings; sets
    its ``timing_``, ``ignored_streams_``, ``array_fusion_``, ``snapped_``,
    ``stance_pipeline_``, ``gyro_limit_``, ``keyframes_``, ``gaps_`` (the bridged
    gaps), ``moving_gaps_`` (how many outside stance)): stance pipeline, time base
    and its integration clock over bridged gaps, keyframes, gravity, noise, the
    constraints snapped to stance keyframes."""
    est.timing_ = timing = {}
    t0 = time.perf_counter()
    recording, est.ignored_streams_ = array.colocated(est.stance.desaturate(recording))
    streams = on_primary_time_base(recording)
    est.array_fusion_ = None
    if est.array_mode == "fused" and len(streams) > 1:
        streams, recording, est.array_fusion_ = array.fuse_array(streams, recording)
    prim = streams[0]
    if prim.n_samples < 10:
        raise DataError(f"stream {prim.name!r} has only {prim.n_samples} samples", path=recording.source.path or None)
    # gaps over gap_limit are bridged: those over JOIN_GAP_S last JOIN_GAP_S on the
    # integration clock ``t``; each is an interval of its own, its sample replaced, and
    # outside stance the IMU factor across it is loosened
    gaps = [] if est.gap_limit is None else find_gaps(prim.t, min_dt=est.gap_limit)
    t = bridged_time(prim.t, [g for g in gaps if g.dt > JOIN_GAP_S], JOIN_GAP_S) - prim.t[0]
    pipe = est.stance.prepare(recording, est.sensor).run(prim)
    stance = pipe.stance_
    if not stance.any():
        raise EstimationError(
            f"graph: no stance detected in {recording.name!r} (detector {pipe.detector.name!r}, threshold "
            f"{getattr(pipe.detector, 'threshold', '?')}); the smoother needs zero-velocity periods"
        )
    timing["detection"] = time.perf_counter() - t0
    if est.accel_rotation == "midpoint":
        streams = [dataclasses.replace(s, accel=builder.midpoint_accel(t, s.gyro, s.accel)) for s in streams]
        prim = streams[0]
    g = est.gravity if est.gravity else float(np.median(np.linalg.norm(prim.accel[stance], axis=1)))
    codes = np.zeros(len(t), np.int8)
    if gaps:  # footnav.preprocessing.gaps: the rules the EKF bridges gaps by
        after = np.array([gap.sample for gap in gaps], np.int64)
        unknown = unknown_gaps(prim.gyro, after - 1, t[after] - t[after - 1], [gap.dt > JOIN_GAP_S for gap in gaps])
        outside = ~(stance[after - 1] & stance[after])  # a gap between two stance samples: the foot stood
        codes[after] = GAP | np.where(unknown, GAP_UNKNOWN, 0) | np.where(outside, GAP_MOVING, 0)
    ends = np.flatnonzero(codes)
    kfs = select_keyframes(t, stance, est.stance_dt, est.swing_dt, extra=np.r_[ends - 1, ends])
    if not kfs.in_stance.any():
        raise EstimationError(f"graph: every detected stance in {recording.name!r} is shorter than 3 samples")
    masks, calibration = [pipe.trust_mask_], None
    if est.array_fusion_ is not None:
        masks = [array.fused_trust_mask(est.array_fusion_, pipe.trust_mask, pipe.trust_mask_)]
    elif len(streams) > 1:  # units: calibrated once over the walk, flagged jointly
        if est.array_calibration:
            streams, calibration = calibrate_units(streams)
        masks = array.units_trust_masks(streams, pipe.trust_mask)
    noise = imu_noise(est, resolve_sensor_model(est.sensor, recording), 1.0 / float(np.median(np.diff(t))))
    snapped = None
    if constraints is not None and not constraints.empty:
        snapped = snap(constraints, prim.t[kfs.index], kfs.in_stance, repr(recording.name), stance_id=kfs.stance_id)
        est.snapped_ = snapped
        if est.constrained_bias_prior_scale is not None:
            f = est.constrained_bias_prior_scale / est.bias_prior_scale
            noise = dataclasses.replace(noise, gyro_bias_sigma=noise.gyro_bias_sigma * f,
                                        accel_bias_sigma=noise.accel_bias_sigma * f)
    # an array's members show how large their biases are: the prior is no tighter
    if est.array_fusion_ is not None:
        noise = spread_floored_noise(noise, est.array_fusion_["calibration"], est.array_fusion_["weights"])
    elif calibration is not None:
        noise = spread_floored_noise(noise, calibration)
    est.stance_pipeline_, est.gyro_limit_, est.keyframes_ = pipe, pipe.trust_limit_, kfs
    est.gaps_, est.moving_gaps_ = gaps, int(np.count_nonzero(codes & GAP_MOVING))
    return Prepared(streams, t, stance, kfs, g, noise, snapped, prim.t, masks, calibration, codes)


__all__ = ["Prepared", "prepare"]
