"""The data model: :class:`Recording` in, :class:`Trajectory` out.

Both are frozen dataclasses over numpy arrays ("immutable by convention": the arrays
are made read-only on construction, use :func:`dataclasses.replace` to derive a
changed copy).

Conventions (SI inside, converted at the edges by the readers):

* time in seconds, monotonically increasing per stream;
* gyro in rad/s, accelerometer as *specific force* in m/s² in the sensor's own body
  frame (level and at rest with the z axis down it reads about ``(0, 0, -9.81)``);
* magnetometer in the unit named by :attr:`ImuStream.mag_unit` (only directions and
  relative norms are used, so no conversion is forced on it);
* navigation frame NED (x north, y east, z down), metres, origin at the first
  sample of an estimate;
* quaternions ordered ``(w, x, y, z)``, Hamilton convention, rotating body-frame
  vectors into the navigation frame: ``v_nav = q ⊗ v_body ⊗ q*``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from footnav.errors import DataError

PLACEMENTS = (
    "right_foot",
    "left_foot",
    "foot",
    "right_shin",
    "left_shin",
    "lower_back",
    "chest",
    "unknown",
)

MAG_UNITS = ("gauss", "tesla", "microtesla", "milligauss", "normalized", "counts")
#: how far a stored mounting quaternion's norm may be from 1 (rounding in a file)
MOUNTING_NORM_TOLERANCE = 1e-3
#: m: the largest lever arm of a unit from the primary (units worn on one body)
MAX_LEVER_ARM_M = 5.0

#: what a gyro/accelerometer sample is: ``"point"`` the value at its stamp (most
#: loggers' rate and acceleration outputs), ``"interval"`` the mean over the
#: sample's own interval ``(t_{k-1}, t_k]`` (``Δθ / Δt``, ``Δv / Δt`` of an IMU that
#: integrates internally; the first sample's interval precedes ``t_0``)
SAMPLINGS = ("point", "interval")


def intervals(flags: np.ndarray) -> np.ndarray:
    """(K, 2) int array of [start, stop) sample indices of the True runs of ``flags``."""
    s = np.asarray(flags, dtype=bool).astype(np.int8)
    edges = np.diff(np.concatenate([[0], s, [0]]))
    return np.stack([np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)], axis=1)


def step_events_from_flags(flags: np.ndarray) -> np.ndarray:
    """(K, 2) step events (start, end) of the True runs of ``flags``, ``end`` the
    run's last sample (inclusive, so every index is a valid sample index)."""
    iv = intervals(flags)
    iv[:, 1] -= 1
    return iv


def _frozen_array(value: Any, dtype: Any = float) -> np.ndarray:
    """A read-only C-contiguous copy: the one array layout at the data-model
    boundary whatever a reader produced (Fortran-order CSV/.mat columns, float32,
    ints), so numba kernels see one array type and compile once."""
    arr = np.array(value, dtype=dtype, copy=True, order="C")
    arr.setflags(write=False)
    return arr


def _optional_array(value: Any, dtype: Any = float) -> np.ndarray | None:
    return None if value is None else _frozen_array(value, dtype)


def _check_shape(name: str, arr: np.ndarray, shape: tuple[int | None, ...], where: str) -> None:
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "×".join("N" if s is None else str(s) for s in shape)
        raise DataError(f"{where + ': ' if where else ''}{name} has shape {arr.shape}, expected {want}")


@dataclass(frozen=True)
class SourceInfo:
    """Where a recording came from.

    Attributes
    ----------
    path: the file (or files, joined by ``;``) it was read from.
    format: the reader's format name (``pyshoe-mat``, ``sensorconnect-csv``, ...).
    licence: licence note of the data, e.g. ``"MIT"``; empty when none is stated.
    attribution: who recorded/published it.
    """

    path: str = ""
    format: str = ""
    licence: str = ""
    attribution: str = ""


@dataclass(frozen=True)
class ImuStream:
    """One IMU's samples.

    Attributes
    ----------
    name: unique name within the recording (e.g. ``"imu0"``, ``"left"``).
    t: (N,) timestamps in seconds, strictly increasing.
    gyro: (N, 3) angular rate in rad/s, sensor frame.
    accel: (N, 3) specific force in m/s², sensor frame.
    mag: optional (N, 3) magnetic field in :attr:`mag_unit`.
    mag_unit: unit of ``mag`` (one of :data:`MAG_UNITS`).
    placement: where on the body (one of :data:`PLACEMENTS`).
    mounting: quaternion (w, x, y, z) rotating sensor-frame vectors into the body
        (bracket / array reference) frame; identity for a single IMU.
    lever_arm: (3,) position of the sensor in the body frame, metres.
    nominal_rate_hz: the rate the device was configured for, if known.
    sampling: one of :data:`SAMPLINGS` (default ``"point"``, what readers of
        rate/acceleration outputs deliver); estimators integrate accordingly.
    """

    name: str
    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray | None = None
    mag_unit: str = "gauss"
    placement: str = "unknown"
    mounting: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    lever_arm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    nominal_rate_hz: float | None = None
    sampling: str = "point"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "t", _frozen_array(self.t))
        set_(self, "gyro", _frozen_array(self.gyro))
        set_(self, "accel", _frozen_array(self.accel))
        set_(self, "mag", _optional_array(self.mag))
        set_(self, "mounting", _frozen_array(self.mounting))
        set_(self, "lever_arm", _frozen_array(self.lever_arm))
        where = f"stream {self.name!r}"
        _check_shape("t", self.t, (None,), where)
        n = self.t.shape[0]
        _check_shape("gyro", self.gyro, (n, 3), where)
        _check_shape("accel", self.accel, (n, 3), where)
        if self.mag is not None:
            _check_shape("mag", self.mag, (n, 3), where)
        _check_shape("mounting", self.mounting, (4,), where)
        _check_shape("lever_arm", self.lever_arm, (3,), where)
        norm = float(np.linalg.norm(self.mounting)) if np.all(np.isfinite(self.mounting)) else float("nan")
        if not abs(norm - 1.0) <= MOUNTING_NORM_TOLERANCE:
            raise DataError(f"{where}: mounting {self.mounting.tolist()} is not a unit quaternion (w, x, y, z)")
        if norm != 1.0:  # rounding in a file: make it exactly unit
            set_(self, "mounting", _frozen_array(self.mounting / norm))
        if not (np.all(np.isfinite(self.lever_arm)) and np.all(np.abs(self.lever_arm) <= MAX_LEVER_ARM_M)):
            raise DataError(f"{where}: lever_arm {self.lever_arm.tolist()} m is not a finite offset within "
                            f"±{MAX_LEVER_ARM_M:g} m of the primary unit")
        if self.mag_unit not in MAG_UNITS:
            raise DataError(f"{where}: unknown magnetometer unit {self.mag_unit!r}; use one of {MAG_UNITS}")
        if self.placement not in PLACEMENTS:
            raise DataError(f"{where}: unknown placement {self.placement!r}; use one of {PLACEMENTS}")
        if self.sampling not in SAMPLINGS:
            raise DataError(f"{where}: unknown sampling {self.sampling!r}; use one of {SAMPLINGS}")

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.n_samples > 1 else 0.0

    @property
    def measured_rate_hz(self) -> float:
        """Median sample rate derived from the timestamps."""
        if self.n_samples < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def has_mag(self) -> bool:
        return self.mag is not None

    def slice(self, start: int, stop: int) -> "ImuStream":
        """Samples ``start:stop`` as a new stream."""
        return dataclasses.replace(
            self,
            t=self.t[start:stop],
            gyro=self.gyro[start:stop],
            accel=self.accel[start:stop],
            mag=None if self.mag is None else self.mag[start:stop],
        )


@dataclass(frozen=True)
class GroundTruth:
    """Whatever truth a recording carries. Every field is optional.

    Positions are in a right-handed, **z-down** frame whose horizontal axes are
    arbitrary (motion capture room, tile grid); metrics align estimates to it by a
    rotation about the vertical plus a translation. Readers convert z-up sources.

    Attributes
    ----------
    position_t: (M,) times of ``position`` in the recording's time base, s.
    position: (M, 3) reference positions, m.
    footprint_indices: (K,) sample indices (of the primary stream) of measured
        footprints.
    footprints: (K, 2) or (K, 3) measured footprint positions, m.
    closed_loop: the walk ends where it started.
    path_length_m: known walked distance.
    zero_velocity: label name → (N,) bool stance labels on the primary stream
        (e.g. ``"vicon"``, ``"shoe_opt"``).
    step_events: (K, 2) int sample-index pairs (start, end) of steps / stances,
        ``end`` inclusive (the last sample of the event; see
        :func:`step_events_from_flags`).
    frame: free-text name of the truth frame (``"vicon"``, ``"tile-grid"``).
    extras: further truth arrays by documented key, e.g. a simulated array's
        per-unit biases ``"true_accel_bias/<stream>"``, ``"true_gyro_bias/<stream>"``
        ((N, 3) on the primary's timestamps, m/s² and rad/s, sensor frame).
    position_valid: optional (M,) bool over ``position``: False where the truth is
        a glitch (held or jumping; see :mod:`footnav.data.validation.truth`), which
        the metrics then skip. ``None``: all valid.
    lap_times: (L,) s, the times the walker passed the lap start point (the first
        is the start of lap 1), for lap constraints (:mod:`footnav.data.constraints`).
    """

    position_t: np.ndarray | None = None
    position: np.ndarray | None = None
    footprint_indices: np.ndarray | None = None
    footprints: np.ndarray | None = None
    closed_loop: bool = False
    path_length_m: float | None = None
    zero_velocity: Mapping[str, np.ndarray] = field(default_factory=dict)
    step_events: np.ndarray | None = None
    frame: str = ""
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)
    position_valid: np.ndarray | None = None
    lap_times: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "extras", {k: _frozen_array(v) for k, v in dict(self.extras).items()})
        set_(self, "lap_times", _optional_array(self.lap_times))
        set_(self, "position_t", _optional_array(self.position_t))
        set_(self, "position", _optional_array(self.position))
        set_(self, "footprint_indices", _optional_array(self.footprint_indices, np.int64))
        set_(self, "footprints", _optional_array(self.footprints))
        set_(self, "step_events", _optional_array(self.step_events, np.int64))
        set_(self, "zero_velocity", {k: _frozen_array(v, bool) for k, v in dict(self.zero_velocity).items()})
        if (self.position is None) != (self.position_t is None):
            raise DataError("truth position and position_t must be given together")
        if self.position is not None:
            _check_shape("truth position", self.position, (self.position_t.shape[0], 3), "")
        if self.position_valid is not None:
            set_(self, "position_valid", _frozen_array(self.position_valid, bool))
            if self.position is None or self.position_valid.shape != (self.position.shape[0],):
                raise DataError("truth position_valid must have one flag per truth position")
        if (self.footprints is None) != (self.footprint_indices is None):
            raise DataError("footprints and footprint_indices must be given together")
        if self.footprints is not None:
            k = self.footprint_indices.shape[0]
            if self.footprints.ndim != 2 or self.footprints.shape[0] != k or self.footprints.shape[1] not in (2, 3):
                raise DataError(f"footprints has shape {self.footprints.shape}, expected {k}×2 or {k}×3")
        if self.step_events is not None and (self.step_events.ndim != 2 or self.step_events.shape[1] != 2):
            raise DataError(f"step_events has shape {self.step_events.shape}, expected K×2")

    @property
    def kinds(self) -> list[str]:
        """Names of the kinds of truth present (for ``footnav info``)."""
        out = []
        if self.position is not None:
            out.append("position")
        if self.footprints is not None:
            out.append("footprints")
        if self.closed_loop:
            out.append("closed_loop")
        if self.path_length_m is not None:
            out.append("path_length")
        if self.zero_velocity:
            out.append("zero_velocity")
        if self.step_events is not None:
            out.append("step_events")
        if self.lap_times is not None:
            out.append("lap_times")
        return out


@dataclass(frozen=True)
class Recording:
    """One or more IMU streams of the same motion, optional truth and provenance.

    ``streams[0]`` is the primary stream: single-IMU estimators use it, and sample
    indices in :class:`GroundTruth` refer to it. ``metadata`` keeps source-specific
    facts worth carrying (e.g. pyshoe-vicon's ``trial_error``, ``G_shoe_opt``); values
    are JSON-serialisable (numbers, strings, lists, dicts).
    """

    streams: tuple[ImuStream, ...]
    truth: GroundTruth | None = None
    source: SourceInfo = field(default_factory=SourceInfo)
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        streams = tuple(self.streams)
        if not streams:
            raise DataError("a recording needs at least one IMU stream", path=self.source.path or None)
        names = [s.name for s in streams]
        if len(set(names)) != len(names):
            raise DataError(f"stream names must be unique, got {names}", path=self.source.path or None)
        object.__setattr__(self, "streams", streams)
        object.__setattr__(self, "metadata", dict(self.metadata))

    @property
    def primary(self) -> ImuStream:
        return self.streams[0]

    @property
    def name(self) -> str:
        """A short name for reports: the source file's stem, else ``"recording"``."""
        from pathlib import Path

        first = self.source.path.split(";")[0] if self.source.path else ""
        return Path(first).stem if first else "recording"

    def stream(self, name: str) -> ImuStream:
        for s in self.streams:
            if s.name == name:
                return s
        raise DataError(f"no stream named {name!r}; streams are {[s.name for s in self.streams]}")

    def with_streams(self, streams: tuple[ImuStream, ...] | list[ImuStream]) -> "Recording":
        return dataclasses.replace(self, streams=tuple(streams))


@dataclass(frozen=True)
class Trajectory:
    """An estimate: one row per input sample of the primary stream.

    Attributes
    ----------
    t: (N,) s.
    position: (N, 3) NED metres, origin at the first sample.
    velocity: (N, 3) NED m/s.
    attitude: (N, 4) quaternion (w, x, y, z), body → NED.
    stance: (N,) bool, the stance (zero-velocity) flags the estimator used.
    position_cov: optional (N, 3, 3) position covariance, m².
    estimator: estimator name (``"pns"``, ``"ekf"``, ...).
    settings: the estimator's parameters, JSON-serialisable.
    extras: further per-sample or per-sensor arrays, by documented key:
        ``"accel_bias/<stream>"``, ``"gyro_bias/<stream>"`` (N, 3) or (K, 3) with
        ``"bias_t/<stream>"``; ``"..._sigma/<stream>"`` their 1-σ; ``"metric"`` (N,)
        a detector statistic; ``"stance_cov_index"`` (K,) indices of samples whose
        ``position_cov`` is a marginal (smoother); per array member
        ``"unit_weight/<stream>"`` (1,) or (N,) its weight (share of the array's
        information) and ``"noise_scale/<stream>"`` (2,) its (accel, gyro) noise
        multipliers, from the smoother or the fusion that made the input.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray
    stance: np.ndarray
    position_cov: np.ndarray | None = None
    estimator: str = ""
    settings: Mapping[str, Any] = field(default_factory=dict)
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "t", _frozen_array(self.t))
        set_(self, "position", _frozen_array(self.position))
        set_(self, "velocity", _frozen_array(self.velocity))
        set_(self, "attitude", _frozen_array(self.attitude))
        set_(self, "stance", _frozen_array(self.stance, bool))
        set_(self, "position_cov", _optional_array(self.position_cov))
        set_(self, "settings", dict(self.settings))
        set_(self, "extras", {k: _frozen_array(v) for k, v in dict(self.extras).items()})
        n = self.t.shape[0]
        where = f"trajectory {self.estimator!r}"
        _check_shape("t", self.t, (None,), where)
        _check_shape("position", self.position, (n, 3), where)
        _check_shape("velocity", self.velocity, (n, 3), where)
        _check_shape("attitude", self.attitude, (n, 4), where)
        _check_shape("stance", self.stance, (n,), where)
        if self.position_cov is not None:
            _check_shape("position_cov", self.position_cov, (n, 3, 3), where)

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    def stance_intervals(self) -> np.ndarray:
        """(K, 2) int array of [start, stop) sample indices of each stance."""
        return intervals(self.stance)

    def step_positions(self) -> np.ndarray:
        """(K, 3) mean position of each stance: the dots of the thesis's step-plot."""
        iv = self.stance_intervals()
        if len(iv) == 0:
            return np.zeros((0, 3))
        csum = np.concatenate([np.zeros((1, 3)), np.cumsum(self.position, axis=0)])
        return (csum[iv[:, 1]] - csum[iv[:, 0]]) / (iv[:, 1] - iv[:, 0])[:, None]

    def path_length(self) -> float:
        """Horizontal distance travelled along the step positions, m."""
        steps = self.step_positions()
        if len(steps) < 2:
            return float(np.sum(np.linalg.norm(np.diff(self.position[:, :2], axis=0), axis=1)))
        return float(np.sum(np.linalg.norm(np.diff(steps[:, :2], axis=0), axis=1)))
