"""Stand-in estimators for the comparison tests (they read the truth, so their
errors are known by construction)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, Trajectory, intervals
from footnav.errors import EstimationError
from footnav.estimators.base import Estimator


@dataclass
class FakeEstimator(Estimator):
    """Returns the truth path turned by a heading drift of ``drift`` rad/s about the
    first truth sample, plus bias / covariance extras shaped like a smoother's."""

    name: ClassVar[str] = "fake"
    drift: float = 0.0
    stance_gyro: float = 0.6

    def estimate(self, rec: Recording) -> Trajectory:
        s, truth = rec.primary, rec.truth
        n = s.n_samples
        if truth is not None and truth.position is not None:
            p = np.column_stack([np.interp(s.t, truth.position_t, truth.position[:, k]) for k in range(3)])
        elif truth is not None and truth.footprints is not None:
            fp = np.column_stack([truth.footprints[:, :2], np.zeros(len(truth.footprints))])
            p = np.column_stack([np.interp(np.arange(n), truth.footprint_indices, fp[:, k]) for k in range(3)])
        else:
            p = np.zeros((n, 3))
        p = p - p[0]
        ang = self.drift * (s.t - s.t[0])
        c, si = np.cos(ang), np.sin(ang)
        # heading drift: turn each increment by the heading error accumulated so far
        dp = np.diff(p, axis=0, prepend=p[:1])
        dx = c * dp[:, 0] - si * dp[:, 1]
        dy = si * dp[:, 0] + c * dp[:, 1]
        pos = np.column_stack([np.cumsum(dx), np.cumsum(dy), p[:, 2]])
        metric = np.linalg.norm(s.gyro, axis=1) + 1e-3
        stance = metric < self.stance_gyro
        iv = intervals(stance)
        if len(iv) == 0:
            raise EstimationError(f"{self.name}: no stance detected")
        mid = (iv[:, 0] + iv[:, 1]) // 2
        cov = np.zeros((n, 3, 3))
        cov[:] = np.eye(3) * (1e-4 + 1e-4 * (s.t - s.t[0]))[:, None, None]
        cov[:, 0, 1] = cov[:, 1, 0] = 0.5e-4
        kt = s.t[mid]
        extras = {
            "metric": metric,
            f"accel_bias/{s.name}": np.tile([0.01, -0.02, 0.03], (len(mid), 1)),
            f"accel_bias_sigma/{s.name}": np.tile([0.005, 0.005, 0.004], (len(mid), 1)),
            f"gyro_bias/{s.name}": np.tile([1e-3, 0.0, -1e-3], (len(mid), 1)),
            f"gyro_bias_sigma/{s.name}": np.tile([2e-4, 2e-4, 3e-4], (len(mid), 1)),
            f"bias_t/{s.name}": kt,
            "stance_cov_index": mid,
        }
        att = np.tile([1.0, 0, 0, 0], (n, 1))
        return Trajectory(s.t, pos, np.gradient(pos, s.t, axis=0), att, stance, position_cov=cov,
                          estimator=self.name, settings={"drift": self.drift, "detector": {"threshold": self.stance_gyro}},
                          extras=extras)


@dataclass
class FakeGraph(FakeEstimator):
    name: ClassVar[str] = "graph"
    kind: ClassVar[str] = "smoother"
    drift: float = 0.002


@dataclass
class FakePNS(FakeEstimator):
    """A filter without bias states: only a detector statistic in its extras."""

    name: ClassVar[str] = "pns"
    drift: float = 0.02

    def estimate(self, rec):
        traj = super().estimate(rec)
        return dataclasses.replace(traj, position_cov=None, extras={"metric": traj.extras["metric"]})


@dataclass
class FakeEKF(FakeEstimator):
    name: ClassVar[str] = "ekf"
    drift: float = 0.01


@dataclass
class FailingEstimator(FakeEstimator):
    name: ClassVar[str] = "broken"

    def estimate(self, rec):
        raise EstimationError("broken: diverged (test)")


def walking_recording(seconds: float = 40.0, rate: float = 100.0, name: str = "walk",
                      footprints: bool = False) -> Recording:
    """A synthetic walk around a 6 m × 3 m rectangle: stance 0.3 s, swing 0.7 s (gyro
    zero in stance, 3 rad/s about the vertical in swing), truth positions (or footprints) included."""
    n = int(seconds * rate)
    t = np.arange(n) / rate
    phase = (t % 1.0)
    stance = phase < 0.3
    gyro = np.zeros((n, 3))
    gyro[~stance, 2] = 3.0  # about the vertical: the constant accelerometer stays physical
    accel = np.tile([0.0, 0.0, -9.81], (n, 1))
    # distance along the rectangle: advances 1.2 m per swing
    prog = np.floor(t) * 1.2 + np.clip((phase - 0.3) / 0.7, 0, 1) * 1.2
    perim = 18.0
    u = prog % perim
    x = np.select([u < 6, u < 9, u < 15], [u, 6.0, 15 - u], 0.0)
    y = np.select([u < 6, u < 9, u < 15], [0 * u, u - 6, 3.0], 18 - u)
    pos = np.column_stack([x, y, -0.05 * np.sin(np.pi * np.clip((phase - 0.3) / 0.7, 0, 1))])
    s = ImuStream("imu0", t, gyro, accel, placement="right_foot", nominal_rate_hz=rate)
    if footprints:
        idx = intervals(stance)[:, 0] + 5
        truth = GroundTruth(footprint_indices=idx, footprints=pos[idx, :2], closed_loop=False)
    else:
        truth = GroundTruth(position_t=t, position=pos, zero_velocity={"vicon": stance})
    return Recording((s,), truth=truth, source=SourceInfo(path=f"/synthetic/{name}.h5", format="test",
                                                         licence="CC0", attribution="footnav tests"))


@dataclass
class CompilingGraph(FakeGraph):
    """Like a numba kernel: the first call in a process costs ``compile_s`` extra."""

    compile_s: ClassVar[float] = 0.4
    compiled: ClassVar[bool] = False

    def estimate(self, rec):
        import time

        if not CompilingGraph.compiled:
            time.sleep(self.compile_s)
            CompilingGraph.compiled = True
        return super().estimate(rec)


@dataclass
class FakeArrayGraph(FakeGraph):
    """A smoother of an IMU array: per unit a weight, accel/gyro noise scales, and
    bias estimates that are the simulator's true mean bias plus a known offset
    (``bias_offset``, m/s² and rad/s), the truth given as ``true_*`` extras."""

    supports_arrays: ClassVar[bool] = True
    bias_offset: float = 0.002

    def estimate(self, rec):
        traj = super().estimate(rec.with_streams(rec.streams[:1]))
        extras = {"metric": traj.extras["metric"], "stance_cov_index": traj.extras["stance_cov_index"]}
        kt = traj.extras[f"bias_t/{rec.primary.name}"]
        units = {u["name"]: u for u in rec.metadata.get("units", [])}
        for i, s in enumerate(rec.streams):
            extras[f"unit_weight/{s.name}"] = np.array([0.3 if i < 3 else 0.1])
            extras[f"noise_scale/{s.name}"] = np.array([1.0, 1.0]) * (5.0 if units[s.name]["degraded"] else 1.0)
            extras[f"bias_t/{s.name}"] = kt
            for kind in ("accel", "gyro"):
                true = np.asarray(units[s.name][kind]["bias_mean"], float)
                extras[f"{kind}_bias/{s.name}"] = np.tile(true + self.bias_offset, (len(kt), 1))
                extras[f"{kind}_bias_sigma/{s.name}"] = np.full((len(kt), 3), 1e-3)
                extras[f"true_{kind}_bias/{s.name}"] = true
        return dataclasses.replace(traj, extras=extras)
