"""The stance pipeline: everything between a recording and the stance flags an
estimator trusts, as one component the filter and the smoother share.

Steps, each switched off by ``None``/``0``/``False``:

1. **desaturation** (:class:`~footnav.preprocessing.GyroDesaturation`): restore gyro
   peaks clipped at the sensor's range, on every stream, before anything else;
2. **detection**: a nested :class:`~footnav.detectors.base.ZeroVelocityDetector`;
3. **gap fill** (:func:`fill_missed_stances`): look again, with raised thresholds,
   inside swings much longer than the typical one (missed stances at a run);
4. **merging** (:func:`merge_short_swings`): swings shorter than ``merge_swing``
   seconds between two stances become stance (chatter inside a rolling stance);
5. **trust limit** (:func:`beyond_trust_limit`): a per-sample, per-axis mask of gyro
   samples beyond the rate the device reports faithfully. The graph loosens the
   rotation of the IMU factors over those samples; a filter inflates its gyro
   process noise there by the same ``trust_scale`` (a density multiplier);
6. **rejection** (:class:`StanceRejection`): after an estimate, stance samples whose
   estimated velocity contradicts zero by more than ``sigma`` standard deviations
   lose their zero-velocity update, except the last one of a stance that keeps
   two swings from joining into one far longer than usual (:func:`protect_stances`).
   The smoother applies it between solves on each ZUPT's solved speed over its σ;
   a filter's equivalent is an innovation gate on the ZUPT, ``νᵀ S⁻¹ ν >``
   :meth:`StanceRejection.chi2_gate` (3 degrees of freedom).

Interface for an estimator (the graph smoother uses exactly this)::

    recording = pipeline.desaturate(recording)              # step 1 (all streams)
    pipe = pipeline.prepare(recording, sensor="auto")       # bound copy: detector, trust limit
    pipe.run(recording.primary)                             # steps 2-5
    pipe.stance_            # (N,) bool, the flags to apply zero-velocity updates on
    pipe.trust_mask_        # (N, 3) bool, gyro samples beyond the trust limit, or None
    pipe.trust_limit_       # rad/s or None;  pipe.trust_scale: density multiplier there
    pipe.trust_mask(gyro)   # the same mask for another stream of an array
    pipe.notes_             # one-line remarks for ``footnav run``
    pipe.rejection          # step 6: StanceRejection (sigma, rounds, keep_ratio,
                            # chi2_gate(), select(...)) or None

A filter maps step 6 to its ZUPT innovation gate and step 5 to process-noise
inflation (gyro density × ``trust_scale`` on the flagged axes); whether every
step helps a filter as much as the smoother is what the ablation measures.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from footnav.base import Algorithm, as_parameter_object
from footnav.data.model import ImuStream, Recording, intervals
from footnav.detectors.adaptive import AdaptiveSHOE
from footnav.detectors.base import ZeroVelocityDetector
from footnav.errors import ConfigError
from footnav.preprocessing.saturation import GyroDesaturation, as_desaturation, desaturate_recording
from footnav.sensors import SENSOR_MODELS, ImuNoiseModel, sensor_model

#: walking SHOE threshold of the default detector (the adaptive SHOE's upper
#: bound): with rejection of contradicted stances downstream, a false stance costs
#: less than a stance missed at a run.
DEFAULT_SHOE_THRESHOLD = 1e8


def moving_mean(x: np.ndarray, half: int) -> np.ndarray:
    """(N,) mean of ``x`` over ±``half`` samples, the window clipped at the ends."""
    if half <= 0:
        return x.copy()
    c = np.concatenate([[0.0], np.cumsum(x)])
    n = x.shape[0]
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    return (c[hi] - c[lo]) / (hi - lo)


def still_samples(gyro: np.ndarray, accel: np.ndarray, gravity: float, still_gyro: float, still_accel: float,
                  half: int) -> np.ndarray:
    """(N,) bool: the samples where the foot is still, by the mean over ±``half``
    samples of the gyro norm (below ``still_gyro``, rad/s) and of the specific-force
    norm's departure from ``gravity`` (below ``still_accel``, m/s²). The graph
    smoother's no-motion test and the filter's still-sample ZARU share it."""
    wn = moving_mean(np.linalg.norm(gyro, axis=1), half)
    an = moving_mean(np.abs(np.linalg.norm(accel, axis=1) - gravity), half)
    return (wn < still_gyro) & (an < still_accel)


def inner_swings(stance: np.ndarray) -> np.ndarray:
    """(G, 2) sample intervals of the swings between two stances (not the
    samples before the first stance or after the last)."""
    gaps = intervals(~np.asarray(stance, bool))
    return gaps[(gaps[:, 0] > 0) & (gaps[:, 1] < len(stance))]


def fill_missed_stances(stance: np.ndarray, statistic: np.ndarray, threshold: float, gap_ratio: float,
                        factor: float = 10.0, rounds: int = 2, max_fraction: float = 0.5) -> np.ndarray:
    """Look again, with a ``factor`` × higher threshold, inside every swing longer
    than ``gap_ratio`` × the median swing: at a run the busy, short stances stay
    above a threshold that suits walking, and a missed stance shows as a swing of
    two strides. Repeated ``rounds`` times (×factor each). ``gap_ratio <= 0`` off.

    A swing whose samples would turn to stance for more than ``max_fraction`` of
    its length is left alone: a missed stance at a run is a short dip between two
    bursts, whereas a slow movement (crawling, shuffling, a foot dragged) keeps
    the statistic low throughout, and filling it would call the whole movement a
    stance (docs/results/stance-pipeline.md)."""
    stance = np.asarray(stance, bool).copy()
    if gap_ratio <= 0 or not stance.any():
        return stance
    stat = np.asarray(statistic, float)
    thr = float(threshold)
    for _ in range(rounds):
        thr *= factor
        inner = inner_swings(stance)
        if len(inner) < 3:
            break
        lengths = inner[:, 1] - inner[:, 0]
        long = inner[lengths > gap_ratio * np.median(lengths)]
        if not len(long):
            break
        for s, e in long:
            candidate = stat[s:e] < thr
            if candidate.mean() <= max_fraction:
                stance[s:e] |= candidate
    return stance


def merge_short_swings(stance: np.ndarray, max_gap: int) -> np.ndarray:
    """``stance`` with every swing of fewer than ``max_gap`` samples between two
    stances turned into stance."""
    out = np.asarray(stance, bool).copy()
    if max_gap <= 0:
        return out
    inner = inner_swings(out)
    for a, b in inner[inner[:, 1] - inner[:, 0] < max_gap]:
        out[a:b] = True
    return out


def typical_swing(stances: np.ndarray) -> float:
    """Length-weighted median of the swings between ``stances`` ((S, 2) sample
    intervals), samples: the swing a typical swing *sample* is in, so a few
    fragments of stance chattering inside a slow movement do not make it short."""
    lengths = np.sort(stances[1:, 0] - stances[:-1, 1])
    if not len(lengths):
        return 0.0
    c = np.cumsum(lengths)
    return float(lengths[np.searchsorted(c, c[-1] / 2)])


def supported_stances(stance: np.ndarray, applied: np.ndarray) -> np.ndarray:
    """The stance flags an estimator reports: ``stance`` (N,) bool without the runs
    in which no zero-velocity update was applied (``applied`` (N,) bool, True where
    one was: a filter's accepted ZUPT samples; the graph's stance keyframes whose
    ZUPT factor rejection kept, and its stances too short for a keyframe, where
    nothing was rejected). A flagged stance that lost every update is a dip
    of the detector statistic on a moving foot (step 6 rejected it whole): the
    estimator did not treat it as stance, so it is neither a step nor a footprint.
    The filter and the smoother share this rule so that their step counts and
    footprints mean the same."""
    out = np.asarray(stance, bool).copy()
    applied = np.asarray(applied, bool)
    if applied.shape != out.shape:
        raise ValueError(f"applied has shape {applied.shape}, the stance flags {out.shape}")
    if not out.any():
        return out
    iv = intervals(out)
    c = np.concatenate([[0], np.cumsum(applied, dtype=np.int64)])
    hits = c[iv[:, 1]] - c[iv[:, 0]]  # applied samples inside each run
    for a, b in iv[hits == 0]:
        out[a:b] = False
    return out


def protect_stances(drop, active, normalised_speed, stance_id: np.ndarray, stances: np.ndarray, ratio: float) -> list:
    """The zero-velocity updates ``drop`` minus those that keep a stance alive.

    Rejection drops the updates whose estimated speed is improbable. When it would
    drop *every* remaining update of a stance whose two neighbouring swings would
    then form one swing longer than ``ratio`` × :func:`typical_swing`, the stance is
    real but moving (a run's brief, rolling stance; the first estimate distorted it
    because a stride nearby was poorly constrained): its most consistent update,
    the lowest ``normalised_speed`` (speed over σ, by update), is kept. A false
    stance inside a swing splits that swing, so dropping it leaves a swing of
    ordinary length and it is dropped as before. ``ratio <= 0`` keeps ``drop``.

    ``drop``, ``active``: identifiers of updates (the graph's keyframe positions, a
    filter's sample indices) to drop and still in use; ``stance_id``: indexable by
    identifier, the stance (row of ``stances``) each belongs to, -1 in swing;
    ``stances``: (S, 2) sample intervals.
    """
    if ratio <= 0 or not len(drop) or len(stances) < 3:
        return list(drop)
    limit = ratio * typical_swing(stances)
    dropped = set(drop)
    keep = set()
    for sid in sorted({int(stance_id[k]) for k in drop}):
        if sid <= 0 or sid >= len(stances) - 1:
            continue  # the first and last stances have a swing on one side only
        members = [k for k in active if stance_id[k] == sid]
        if not all(k in dropped for k in members):
            continue
        if stances[sid + 1, 0] - stances[sid - 1, 1] > limit:
            keep.add(min(members, key=lambda k: normalised_speed[k]))
    return [k for k in drop if k not in keep]


@dataclass
class StanceRejection(Algorithm):
    """Rejection of stances the motion contradicts (module docstring, step 6).

    Parameters
    ----------
    sigma: a zero-velocity update whose estimated speed exceeds this many of its
        σ is dropped (4: a 4σ speed is improbable for a foot at rest, while the
        rolling part of a real stance stays below it).
    rounds: the smoother re-solves and re-tests at most this many times.
    keep_ratio: a stance that would lose every update keeps its most consistent
        one when its neighbouring swings would otherwise join into one longer than
        this multiple of the typical swing (:func:`protect_stances`; 0 disables:
        a run's brief stances are real, and a double stride is unconstrained).
    """

    name: ClassVar[str] = "stance-rejection"
    sigma: float = 4.0
    rounds: int = 1
    keep_ratio: float = 2.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise ConfigError(f"{self.name}: sigma must be > 0 (None turns rejection off), got {self.sigma!r}")
        if isinstance(self.rounds, bool) or int(self.rounds) != self.rounds or self.rounds < 1:
            raise ConfigError(f"{self.name}: rounds must be an integer >= 1, got {self.rounds!r}")
        if not self.keep_ratio >= 0:
            raise ConfigError(f"{self.name}: keep_ratio must be >= 0, got {self.keep_ratio!r}")

    def chi2_gate(self) -> float:
        """The equivalent gate on a 3-D innovation's ``νᵀ S⁻¹ ν`` (σ²)."""
        return float(self.sigma) ** 2

    def select(self, normalised_speed, active, stance_id: np.ndarray, stances: np.ndarray) -> list:
        """The updates in ``active`` to drop: speed over σ (``normalised_speed``,
        by identifier) above ``sigma``, minus those that keep a stance alive."""
        drop = [k for k in active if normalised_speed[k] > self.sigma]
        return protect_stances(drop, active, normalised_speed, stance_id, stances, self.keep_ratio)


def _default_detector() -> ZeroVelocityDetector:
    return AdaptiveSHOE(threshold=DEFAULT_SHOE_THRESHOLD)


def resolve_trust_limit(limit, recording: Recording | None, sensor="auto") -> float | None:
    """The gyro trust limit in rad/s (None: none). ``limit`` ``"auto"`` takes the
    sensor model's: ``sensor`` (a name or an :class:`~footnav.sensors.ImuNoiseModel`)
    or, when ``"auto"``/None, the recording's ``sensor_model`` metadata if it is a
    known model, else the generic MEMS model (no limit)."""
    if limit != "auto":
        return limit
    if isinstance(sensor, ImuNoiseModel):
        return sensor.gyro_trust_limit
    name = sensor if sensor not in (None, "auto") else None
    if name is None:
        meta = recording.metadata if recording is not None else {}
        name = str(meta.get("sensor_model", "generic-mems"))
        if name not in SENSOR_MODELS:
            name = "generic-mems"
    return sensor_model(name).gyro_trust_limit


def as_detector(value, owner: str) -> ZeroVelocityDetector:
    """A detector setting: a detector, or a dict with its registry ``"name"`` and
    settings (what :meth:`~footnav.base.Algorithm.get_params` writes)."""
    if isinstance(value, ZeroVelocityDetector):
        return value
    if isinstance(value, dict) and "name" in value:
        from footnav.detectors import make_detector

        params = {k: v for k, v in value.items() if k != "name"}
        return make_detector(str(value["name"]), **params)
    raise ConfigError(f"{owner}: detector must be a zero-velocity detector or a dict with its 'name', got {value!r}")


@dataclass
class StancePipeline(Algorithm):
    """Stance flags, trust-limit mask and rejection rule for an estimator (module docstring).

    Parameters
    ----------
    detector: the zero-velocity detector (default: adaptive SHOE with the walking
        threshold 1e8 as its upper bound, lowered for gentle motion).
    desaturation: :class:`~footnav.preprocessing.GyroDesaturation` (``true`` or a dict of
        its settings) or None (default: off, a restored peak is an extrapolation).
    gap_fill: re-detect inside swings longer than this multiple of the median swing
        (3.5: a missed stance at a run doubles a swing, ordinary variation does not
        reach 3.5×); 0 off. Skipped when the detector lowered its threshold for
        gentle motion (no run there) or has no threshold or statistic.
    merge_swing: s; swings shorter than this between two stances become stance
        (0, default: off; a step's swing takes far longer than 0.15 s).
    rejection: :class:`StanceRejection` (default; ``true``/dict/None) or None (off).
    trust_limit: rad/s, ``"auto"`` (default: the sensor model's, none for an unknown
        sensor: one limit for every sensor did not hold across datasets,
        docs/results/graph-defaults.md) or None (off).
    trust_scale: gyro noise-density multiplier over samples beyond the limit (50:
        loose enough that the next stance's tilt decides the rotation lost there).

    Results (after :meth:`run`): ``stance_`` ((N,) bool), ``statistic_`` (the
    detector statistic if gap fill computed it, else None), ``threshold_`` (the
    detector's applied threshold or None), ``trust_limit_`` (rad/s or None),
    ``trust_mask_`` ((N, 3) bool or None), ``filled_`` / ``merged_`` (samples turned
    to stance by gap fill / merging), ``notes_`` (list of str).
    """

    name: ClassVar[str] = "stance-pipeline"
    detector: ZeroVelocityDetector = field(default_factory=_default_detector)
    desaturation: GyroDesaturation | None = None
    gap_fill: float = 3.5
    merge_swing: float = 0.0
    rejection: StanceRejection | None = field(default_factory=StanceRejection)
    trust_limit: float | str | None = "auto"
    trust_scale: float = 50.0

    def __post_init__(self) -> None:
        self.detector = as_detector(self.detector, self.name)
        self.desaturation = as_desaturation(self.desaturation, self.name)
        self.rejection = as_parameter_object(self.rejection, StanceRejection, self.name, "rejection")
        for key in ("gap_fill", "merge_swing"):
            value = getattr(self, key)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and value >= 0):
                raise ConfigError(f"{self.name}: {key} must be a number >= 0 (0 turns it off), got {value!r}")
        limit = self.trust_limit
        if not (limit in (None, "auto") or (isinstance(limit, (int, float)) and not isinstance(limit, bool) and limit > 0)):
            raise ConfigError(f"{self.name}: trust_limit must be 'auto', None or a rate > 0 rad/s, got {limit!r}")
        if isinstance(self.trust_scale, bool) or not self.trust_scale >= 1:
            raise ConfigError(f"{self.name}: trust_scale must be >= 1, got {self.trust_scale!r}")

    def desaturate(self, recording: Recording) -> Recording:
        """``recording`` with clipped gyro peaks restored on every stream (step 1),
        or unchanged when ``desaturation`` is None."""
        return desaturate_recording(recording, self.desaturation)

    def prepare(self, recording: Recording, sensor="auto") -> "StancePipeline":
        """A copy bound to ``recording``: its detector prepared (labels bound) and the
        trust limit resolved for ``sensor`` (:func:`resolve_trust_limit`)."""
        bound = copy.copy(self)
        bound.detector = self.detector.prepare(recording)
        bound.trust_limit_ = resolve_trust_limit(self.trust_limit, recording, sensor)
        return bound

    def trust_mask(self, gyro: np.ndarray) -> np.ndarray | None:
        """(N, 3) bool: gyro samples (rad/s) beyond the trust limit, per axis; None
        without a limit. Needs :meth:`prepare` when ``trust_limit`` is ``"auto"``."""
        limit = getattr(self, "trust_limit_", None if self.trust_limit == "auto" else self.trust_limit)
        return None if limit is None else np.abs(np.asarray(gyro, float)) > limit

    def run(self, stream: ImuStream) -> "StancePipeline":
        """Detection, gap fill, merging and the trust mask on ``stream`` (steps 2-5)."""
        det = self.detector
        stance = np.asarray(det.detect(stream), bool)
        threshold = det.applied_threshold(stream)
        self.statistic_ = None
        # gap fill looks for the missed stances of a run; a threshold the detector
        # lowered for gentle motion says there is no run here
        lowered = threshold is not None and threshold < getattr(det, "threshold", threshold)
        before = int(np.count_nonzero(stance))
        if self.gap_fill > 0 and threshold is not None and not lowered:
            try:
                self.statistic_ = np.asarray(det.statistic(stream), float)
            except NotImplementedError:
                pass
            if self.statistic_ is not None:
                stance = fill_missed_stances(stance, self.statistic_, threshold, self.gap_fill)
        self.filled_ = int(np.count_nonzero(stance)) - before
        self.merged_ = 0
        if self.merge_swing > 0 and stream.n_samples > 1:
            dt = float(np.median(np.diff(stream.t)))
            merged = merge_short_swings(stance, int(round(self.merge_swing / dt)) if dt > 0 else 0)
            self.merged_ = int(np.count_nonzero(merged)) - int(np.count_nonzero(stance))
            stance = merged
        self.stance_, self.threshold_ = stance, threshold
        if not hasattr(self, "trust_limit_"):
            self.trust_limit_ = None if self.trust_limit == "auto" else self.trust_limit
        self.trust_mask_ = self.trust_mask(stream.gyro)
        self.notes_ = []
        if self.filled_:
            self.notes_.append(f"stance gap fill: {self.filled_} sample(s) inside long swings turned to stance "
                               f"(gap_fill={self.gap_fill:g}; 0 turns it off)")
        if self.merged_:
            self.notes_.append(f"stance merging: {self.merged_} sample(s) of swings shorter than "
                               f"{self.merge_swing:g} s turned to stance")
        return self


def as_stance_pipeline(value, owner: str) -> StancePipeline:
    """A ``stance`` setting: a :class:`StancePipeline`, True (defaults) or a dict of
    its settings (``--set stance='{"gap_fill": 0}'``, a get_params round trip)."""
    if value is None or value is False:
        raise ConfigError(f"{owner}: stance must be a stance pipeline (switch its steps off one by one instead)")
    return as_parameter_object(value, StancePipeline, owner, "stance")


__all__ = ["DEFAULT_SHOE_THRESHOLD", "StancePipeline", "StanceRejection", "as_stance_pipeline", "fill_missed_stances",
           "inner_swings", "merge_short_swings", "moving_mean", "protect_stances", "resolve_trust_limit", "supported_stances",
           "typical_swing"]
