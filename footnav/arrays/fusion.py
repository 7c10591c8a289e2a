"""Fusing a co-located IMU array into one virtual IMU, behind one interface.

``make_fusion(name).fuse(recording) -> Recording`` with a single stream
``"fused"``. The members must share one time base (``footnav align`` first). Each
member's samples are rotated into the bracket (body) frame with its ``mounting``,
then combined per sensor type with weights ``w_i(t)`` (Σ w = 1):

    ω = Σ w_i ω_i,   f = Σ w_i (f_i + L (p₀ − r_i)),   L = [α×] + [ω×]²,

where ``r_i`` are the lever arms and ``p₀ = Σ w̄_i r_i`` the centroid under the
strategy's base weights ``w̄``: for constant weights the lever-arm term vanishes
exactly (specific force is affine in position on a rigid body), so the virtual
IMU sits at ``p₀``; when weights change over time (``robust``) ``L`` from the
median gyro and its time derivative keeps the virtual IMU at ``p₀``. The fused
stream's ``lever_arm`` is ``p₀`` and its mounting the identity; truth is kept as
is (it refers to the primary unit, a few cm away).

Strategies:

* ``average``: plain mean (the thesis).
* ``weighted``: inverse-variance weights per member and sensor type, the noise
  variance estimated from stance data (samples where the array is still): with
  three or more members by the three-cornered hat (``var(x_i − x_j) = σ_i² + σ_j²``
  solved by least squares, which cancels any motion common to all), with two from
  each member's variance about its mean over each stance interval.
* ``robust``: ``weighted``, then per window of ``window_s`` each member's RMS
  residual against a median consensus (per axis, of the other members when there
  are four or more, of all three otherwise: one bad unit cannot drag it along) is
  divided by that member's median over all windows (its usual level: deterministic
  scale-factor and misalignment differences between good units are always there
  and are not faults); ``ratio`` is that divided by the median of the same over the
  members in the window (a livelier stretch of walking flags nobody). With
  ``s = min(own, ratio)``, a member with ``s > k`` (``k = inconsistency``) is
  down-weighted by ``(k/s)²`` and dropped beyond ``drop_ratio``. Samples
  on a saturated plateau (an axis stuck at its extreme value) get weight 0. With
  two members residuals cannot say which one is wrong: only saturation is handled.

Results of the last ``fuse`` are kept as ``weights_`` (per sensor type, (M,) base
weights), ``noise_`` (estimated per-member white-noise σ per sample, per type) and,
for ``robust``, ``sample_weights_`` ((M, N) per type).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from footnav.base import Algorithm
from footnav.data.model import ImuStream, Recording, intervals
from footnav.errors import ConfigError, DataError
from footnav.registry import FUSIONS  # name → strategy class, lazily
from footnav.rotations import IDENTITY, quat_to_matrix
from footnav.sensors import G0


def require_common_time_base(rec: Recording) -> None:
    """Raise :class:`DataError` unless every stream has the primary's timestamps."""
    t0 = rec.primary.t
    for s in rec.streams[1:]:
        if s.n_samples != len(t0) or not np.allclose(s.t, t0, rtol=0, atol=1e-9):
            raise DataError(
                f"stream {s.name!r} is not on the time base of {rec.primary.name!r}: "
                "align the array first (footnav align A B ... --out array.h5)", path=rec.source.path or None)


@dataclass(frozen=True)
class BodyArray:
    """Members' samples in the body frame: (M, N, 3) arrays, lever arms (M, 3)."""

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray | None
    lever_arms: np.ndarray
    names: tuple


def body_array(rec: Recording) -> BodyArray:
    """Rotate every member into the bracket frame (``mounting``: sensor → body)."""
    require_common_time_base(rec)
    R = np.stack([quat_to_matrix(s.mounting) for s in rec.streams])
    gyro = np.einsum("mij,mnj->mni", R, np.stack([s.gyro for s in rec.streams]))
    accel = np.einsum("mij,mnj->mni", R, np.stack([s.accel for s in rec.streams]))
    mag = None
    if all(s.mag is not None for s in rec.streams):
        mag = np.einsum("mij,mnj->mni", R, np.stack([s.mag for s in rec.streams]))
    for arr, what in ((gyro, "gyro"), (accel, "accel")):
        bad = ~np.isfinite(arr)
        if bad.any():
            m, n, _ = np.argwhere(bad)[0]
            raise DataError(f"stream {rec.streams[m].name!r}: non-finite {what} value", sample=int(n),
                            path=rec.source.path or None)
    return BodyArray(rec.primary.t, gyro, accel, mag, np.stack([s.lever_arm for s in rec.streams]),
                     tuple(s.name for s in rec.streams))


def still_mask(arr: BodyArray, gyro_max: float = 0.6, accel_tol: float = 1.0, window_s: float = 0.15) -> np.ndarray:
    """(N,) samples where the whole array is still: over a ``window_s`` window the
    median gyro norm stays below ``gyro_max`` rad/s and the median specific-force
    norm within ``accel_tol`` m/s² of g."""
    from scipy.ndimage import maximum_filter1d

    g = np.linalg.norm(np.median(arr.gyro, axis=0), axis=1)
    a = np.abs(np.linalg.norm(np.median(arr.accel, axis=0), axis=1) - G0)
    dt = np.median(np.diff(arr.t)) if len(arr.t) > 1 else 0.01
    w = max(1, int(round(window_s / dt)))
    return (maximum_filter1d(g, w) < gyro_max) & (maximum_filter1d(a, w) < accel_tol)


def stance_noise(x: np.ndarray, still: np.ndarray, min_len: int = 8) -> np.ndarray:
    """(M,) white-noise σ per sample of each member (averaged over axes) from the
    still samples of (M, N, 3) data (see module docstring).

    Each still interval gives a variance about its own mean (per member, or per
    pair of members' differences); the median over intervals (scaled by the
    Wilson-Hilferty median of χ²) is used, so a stretch where one unit misbehaves
    does not decide its weight for the whole walk."""
    iv = [(a, b) for a, b in intervals(still) if b - a >= min_len]
    if not iv:
        raise DataError("no still period long enough to estimate per-unit noise (weighted fusion needs stance data)")
    M = x.shape[0]
    pairs = [(i, i) for i in range(M)] if M < 3 else [(i, j) for i in range(M) for j in range(i + 1, M)]
    per = np.empty((len(iv), len(pairs)))
    dof = np.empty(len(iv))
    for k, (a, b) in enumerate(iv):
        seg = x[:, a:b] - x[:, a:b].mean(axis=1, keepdims=True)
        dof[k] = 3 * (b - a - 1)
        for p, (i, j) in enumerate(pairs):
            d = seg[i] if i == j else seg[i] - seg[j]
            per[k, p] = np.sum(d**2) / dof[k]
    median_chi2 = (1 - 2 / (9 * np.median(dof))) ** 3
    v = np.median(per, axis=0) / median_chi2
    if M < 3:
        return np.sqrt(v)
    rows = np.zeros((len(pairs), M))
    for p, (i, j) in enumerate(pairs):
        rows[p, [i, j]] = 1.0
    var, *_ = np.linalg.lstsq(rows, v, rcond=None)
    floor = 1e-6 * max(float(np.max(var)), 1e-30)
    return np.sqrt(np.maximum(var, floor))


def saturated(x: np.ndarray, min_run: int = 3) -> np.ndarray:
    """(M, N) True where any axis of a member sits on its extreme value, when that
    extreme is reached by at least ``min_run`` samples (a clipped plateau)."""
    ax = np.abs(x)
    peak = ax.max(axis=1, keepdims=True)
    on = ax >= peak * (1 - 1e-9)
    plateau = on.sum(axis=1, keepdims=True) >= min_run
    return np.any(on & plateau & (peak > 0), axis=2)


def _lever_term(arr: BodyArray) -> np.ndarray:
    """(N, 3, 3) L = [α×] + [ω×]² from the median gyro."""
    from footnav.rotations import skew

    w = np.median(arr.gyro, axis=0)
    alpha = np.gradient(w, arr.t, axis=0)
    W = skew(w)
    return skew(alpha) + W @ W


@dataclass
class Fusion(Algorithm):
    """Base of the fusion strategies: subclasses provide :meth:`sample_weights`."""

    name: ClassVar[str] = ""

    def sample_weights(self, arr: BodyArray) -> dict[str, np.ndarray]:  # pragma: no cover - abstract
        """Per sensor type (``gyro``, ``accel``, ``mag``) (M,) or (M, N) weights."""
        raise NotImplementedError

    def fuse(self, recording: Recording) -> Recording:
        if len(recording.streams) == 1:
            return recording
        arr = body_array(recording)
        weights = self.sample_weights(arr)
        base_a = weights["accel"] if weights["accel"].ndim == 1 else weights.get("accel_base")
        p0 = (base_a[:, None] * arr.lever_arms).sum(0) / base_a.sum()
        gyro = _combine(arr.gyro, weights["gyro"])
        wa = weights["accel"]
        if wa.ndim == 2:
            L = _lever_term(arr)
            comp = arr.accel + np.einsum("nij,mj->mni", L, p0[None, :] - arr.lever_arms)
            accel = _combine(comp, wa)
        else:
            accel = _combine(arr.accel, wa)
        mag = None if arr.mag is None else _combine(arr.mag, weights.get("mag", weights["accel"]))
        p = recording.primary
        fused = ImuStream(name="fused", t=arr.t, gyro=gyro, accel=accel, mag=mag, mag_unit=p.mag_unit,
                          placement=p.placement, mounting=IDENTITY.copy(), lever_arm=p0,
                          nominal_rate_hz=p.nominal_rate_hz, sampling=p.sampling)
        meta = dict(recording.metadata)
        meta["fusion"] = {"strategy": self.name, "members": list(arr.names), "lever_arm": p0.tolist(),
                          **{f"weights_{k}": (v if v.ndim == 1 else v.mean(axis=1)).tolist()
                             for k, v in weights.items() if k in ("gyro", "accel")}}
        noise = getattr(self, "noise_", None)
        if noise is not None:
            meta["fusion"].update({f"noise_{k}": np.asarray(v, float).tolist() for k, v in noise.items()})
        self.weights_ = {k: (v if v.ndim == 1 else v.mean(axis=1)) for k, v in weights.items()}
        return dataclasses.replace(recording, streams=(fused,), metadata=meta)


def _combine(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    if w.ndim == 1:
        return np.einsum("m,mni->ni", w / w.sum(), x)
    tot = w.sum(axis=0)
    w = np.where(tot > 0, w / np.where(tot > 0, tot, 1.0), 1.0 / x.shape[0])
    return np.einsum("mn,mni->ni", w, x)


@dataclass
class AverageFusion(Fusion):
    """Plain mean of the members (the thesis's co-located averaging)."""

    name: ClassVar[str] = "average"

    def sample_weights(self, arr: BodyArray) -> dict[str, np.ndarray]:
        m = arr.gyro.shape[0]
        w = np.full(m, 1.0 / m)
        return {"gyro": w, "accel": w, "mag": w}


@dataclass
class WeightedFusion(Fusion):
    """Inverse-variance weights from stance noise (module docstring).

    ``gyro_max`` (rad/s), ``accel_tol`` (m/s²), ``still_window_s`` (s) define the
    still samples (:func:`still_mask`)."""

    name: ClassVar[str] = "weighted"
    gyro_max: float = 0.6
    accel_tol: float = 1.0
    still_window_s: float = 0.15

    def sample_weights(self, arr: BodyArray) -> dict[str, np.ndarray]:
        still = still_mask(arr, self.gyro_max, self.accel_tol, self.still_window_s)
        sg = stance_noise(arr.gyro, still)
        sa = stance_noise(arr.accel, still)
        self.noise_ = {"gyro": sg, "accel": sa}
        wg, wa = 1.0 / sg**2, 1.0 / sa**2
        return {"gyro": wg / wg.sum(), "accel": wa / wa.sum(), "mag": np.full(len(sg), 1.0 / len(sg))}


@dataclass
class RobustFusion(WeightedFusion):
    """Weighted fusion that down-weights or drops inconsistent members (module
    docstring). ``window_s`` s, ``inconsistency`` k, ``drop_ratio``."""

    name: ClassVar[str] = "robust"
    window_s: float = 5.0
    inconsistency: float = 2.5
    drop_ratio: float = 4.0

    def __post_init__(self) -> None:
        if not (self.window_s > 0 and 1.0 <= self.inconsistency <= self.drop_ratio):
            raise ConfigError("robust fusion needs window_s > 0 and 1 ≤ inconsistency ≤ drop_ratio")

    def sample_weights(self, arr: BodyArray) -> dict[str, np.ndarray]:
        base = super().sample_weights(arr)
        out = {"mag": base["mag"], "accel_base": base["accel"]}
        dt = np.median(np.diff(arr.t)) if len(arr.t) > 1 else 0.01
        w = max(2, int(round(self.window_s / dt)))
        for key, x in (("gyro", arr.gyro), ("accel", arr.accel)):
            M, N, _ = x.shape
            wt = np.repeat(base[key][:, None], N, axis=1)
            wt[saturated(x)] = 0.0
            if M >= 3:
                wt *= self._consistency(x, base[key], w)
            out[key] = wt
        self.sample_weights_ = {"gyro": out["gyro"], "accel": out["accel"]}
        return out

    def _consistency(self, x: np.ndarray, w0: np.ndarray, w: int) -> np.ndarray:
        M, N, _ = x.shape
        if M >= 4:  # each member against the median of the others
            resid = np.stack([np.sum((x[i] - np.median(np.delete(x, i, axis=0), axis=0)) ** 2, axis=1)
                              for i in range(M)])
        else:  # three: against the median of all (the odd one out is the extreme)
            resid = np.sum((x - np.median(x, axis=0)[None]) ** 2, axis=2)
        nwin = int(np.ceil(N / w))
        pad = np.full((M, nwin * w - N), np.nan)
        rms = np.sqrt(np.nanmean(np.concatenate([resid, pad], axis=1).reshape(M, nwin, w), axis=2))
        own = rms / np.maximum(np.median(rms, axis=1, keepdims=True), 1e-12)  # vs the unit's usual level
        ratio = own / np.maximum(np.median(own, axis=0, keepdims=True), 1e-12)  # vs what the others do then
        score = np.minimum(own, ratio)
        factor = np.where(score > self.inconsistency, (self.inconsistency / score) ** 2, 1.0)
        factor[score > self.drop_ratio] = 0.0
        return np.repeat(factor, w, axis=1)[:, :N]


def fusion_extras(recording: Recording) -> dict[str, np.ndarray]:
    """Trajectory extras describing the fusion that made ``recording`` (empty when
    it was not fused, or by a plain average: equal weights and no noise estimate say
    nothing about the units, so the report shows no array rows for it): per member
    ``unit_weight/<member>`` (1,), the mean of its accelerometer and gyro weights,
    and, when the strategy estimated the members' noise, ``noise_scale/<member>``
    (2,): its (accel, gyro) noise σ over the lower median of the members' (1 = as
    good as its peers)."""
    info = recording.metadata.get("fusion")
    if not isinstance(info, dict) or "members" not in info:
        return {}
    if "noise_accel" not in info and all(np.ptp(np.asarray(info.get(f"weights_{k}", [0.0]), float)) == 0
                                         for k in ("accel", "gyro")):
        return {}
    out: dict[str, np.ndarray] = {}
    members = list(info["members"])
    wa = np.asarray(info.get("weights_accel", []), float)
    wg = np.asarray(info.get("weights_gyro", []), float)
    if len(wa) == len(members) and len(wg) == len(members):
        for m, a, g in zip(members, wa / wa.sum(), wg / wg.sum()):
            out[f"unit_weight/{m}"] = np.array([0.5 * (a + g)])
    if "noise_accel" in info and "noise_gyro" in info:
        na, ng = np.asarray(info["noise_accel"], float), np.asarray(info["noise_gyro"], float)
        ra, rg = np.sort(na)[(len(na) - 1) // 2], np.sort(ng)[(len(ng) - 1) // 2]
        for m, a, g in zip(members, na, ng):
            out[f"noise_scale/{m}"] = np.array([a / ra if ra > 0 else 1.0, g / rg if rg > 0 else 1.0])
    return out


def describe_input(recording: Recording) -> dict:
    """What an estimator ran on, for ``metrics.json``: ``{"streams": [...],
    "fusion": strategy or None, "members": [...]}``."""
    info = recording.metadata.get("fusion")
    fused = isinstance(info, dict) and "strategy" in info
    return {"streams": [s.name for s in recording.streams], "fusion": info["strategy"] if fused else None,
            "members": list(info.get("members", [])) if fused else [s.name for s in recording.streams]}


def make_fusion(name: str, **params) -> Fusion:
    """A fusion strategy by name (``average``, ``weighted``, ``robust``,
    ``distributed``), optionally with settings."""
    return FUSIONS.create(name, **params)


__all__ = ["AverageFusion", "BodyArray", "FUSIONS", "Fusion", "RobustFusion", "WeightedFusion", "body_array",
           "describe_input", "fusion_extras",
           "make_fusion", "require_common_time_base", "saturated", "stance_noise", "still_mask"]
