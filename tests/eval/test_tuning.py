"""Auto-tuning: the search on functions with known minima, the cross-validation's
bookkeeping on a made-up error matrix, and a real tuning of the PNS gait threshold
on pyshoe-vicon trials."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from footnav.data.model import ImuStream, Recording, SourceInfo, Trajectory
from footnav.errors import ConfigError, EstimationError
from footnav.estimators.base import Estimator
from footnav.eval.tuning import Evaluator, Param, cross_validate, parse_space, search, tune
from tests.conftest import require_dataset


def test_param_scales_and_space_parsing():
    p = Param("k", 1e-4, 1.0)
    assert p.value(0.0) == pytest.approx(1e-4) and p.value(0.5) == pytest.approx(1e-2) and p.value(1.0) == 1.0
    assert p.value(2.0) == 1.0  # clipped to the range
    lin = parse_space({"a": (0.0, 2.0, "linear")})[0]
    assert not lin.log and lin.value(0.25) == pytest.approx(0.5)
    with pytest.raises(ConfigError, match="0 < low < high"):
        Param("k", 0.0, 1.0)
    with pytest.raises(ConfigError, match="low, high"):
        parse_space({"a": (1, 2, "cubic")})


@pytest.mark.parametrize("method", ["grid", "nelder-mead", "grid+nelder-mead"])
def test_search_finds_known_minimum_on_log_scale(method):
    # Minimum at threshold = 0.3, k_d = 0.02 (a bowl in log coordinates).
    def objective(s):
        return (math.log(s["thr"] / 0.3)) ** 2 + 0.5 * (math.log(s["kd"] / 0.02)) ** 2

    space = {"thr": (0.03, 3.0), "kd": (1e-4, 1.0)}
    res = search(objective, space, method=method, n_grid=9, max_evals=60)
    tol = 0.8 if method == "grid" else 0.1  # grid: within half a step (log-range/8/2)
    assert abs(math.log(res.settings["thr"] / 0.3)) < tol
    assert abs(math.log(res.settings["kd"] / 0.02)) < tol * 1.5
    if method != "nelder-mead":
        assert res.n_evaluations >= 81
    assert res.n_evaluations <= (81 if method == "grid" else 81 + 60)


@dataclass
class _Offset(Estimator):
    """A stand-in estimator whose error on recording r is |gain − best_r| where
    best_r is stored in the recording's metadata (known answer for the CV)."""

    name: ClassVar[str] = "offset"
    gain: float = 1.0
    crash_below: float = 0.0

    def estimate(self, recording: Recording) -> Trajectory:
        if self.gain > 50:
            raise EstimationError("gain too high")
        if self.gain < self.crash_below:
            raise RuntimeError("a bug")
        n = recording.primary.n_samples
        err = abs(math.log(self.gain / recording.metadata["best"]))
        pos = np.zeros((n, 3))
        pos[:, 0] = err
        return Trajectory(t=recording.primary.t, position=pos, velocity=np.zeros((n, 3)),
                          attitude=np.tile([1.0, 0, 0, 0], (n, 1)), stance=np.zeros(n, bool))


def _rec(best: float, name: str) -> Recording:
    t = np.arange(10) / 10.0
    s = ImuStream("imu0", t, np.zeros((10, 3)), np.tile([0, 0, -9.81], (10, 1)))
    return Recording((s,), source=SourceInfo(path=f"/x/{name}.h5"), metadata={"best": best})


def _err(traj, rec):
    return float(traj.position[0, 0])


def test_cross_validation_known_answer():
    # Grid of gains 0.1, 1, 10, 100 (log, n_grid=4). Recordings prefer 1, 1, 10.
    recs = [_rec(1.0, "a"), _rec(1.0, "b"), _rec(10.0, "c")]
    cv = cross_validate(_Offset(), {"gain": (0.1, 100.0)}, recs, metric=_err, method="grid", n_grid=4)
    by = {f.recording: f for f in cv.folds}
    ln10 = math.log(10)
    for name in ("a", "b", "c"):
        assert by[name].self_error == pytest.approx(0.0, abs=1e-9)
    # Leaving out "a": b (best 1) and c (best 10) tie between 1 (mean ln10/2) and 10 → first (1).
    assert by["a"].cross_settings["gain"] == pytest.approx(1.0)
    assert by["a"].cross_error == pytest.approx(0.0, abs=1e-9)
    # Leaving out "c": a, b prefer 1 → on c the error is ln 10.
    assert by["c"].cross_settings["gain"] == pytest.approx(1.0)
    assert by["c"].cross_error == pytest.approx(ln10)
    assert by["c"].gap == pytest.approx(ln10)
    assert by["c"].default_error == pytest.approx(ln10)  # default gain 1
    s = cv.summary()
    assert s["gap_mean"] == pytest.approx(ln10 / 3)
    # Every fold reuses the cached grid: four grid points × three recordings, plus
    # the default-settings run of each recording.
    assert cv.n_runs == 4 * 3 + 3


def test_failed_runs_score_the_penalty():
    ev = Evaluator(_Offset(), [_rec(1.0, "a")], metric=_err, penalty=7.0)
    assert ev.error({"gain": 100.0}, 0) == 7.0
    assert "gain too high" in next(iter(ev.failures.values()))
    # An estimator bug (not a FootnavError) is a failed run too, recorded as such.
    ev = Evaluator(_Offset(crash_below=0.5), [_rec(1.0, "a")], metric=_err, penalty=7.0)
    assert ev.error({"gain": 0.2}, 0) == 7.0
    assert list(ev.failures.values()) == ["unexpected RuntimeError: a bug"]
    assert ev.error({"gain": 1.0}, 0) == pytest.approx(0.0)
    with pytest.raises(ConfigError, match="no setting"):
        ev.error({"gian": 1.0}, 0)
    res = tune(_Offset(), {"gain": (0.1, 100.0)}, [_rec(3.0, "a")], metric=_err, method="grid+nelder-mead",
               n_grid=4, max_evals=20)
    assert res.settings["gain"] == pytest.approx(3.0, rel=0.05)


def test_tuning_pns_gait_threshold_on_pyshoe_trials():
    from footnav.data import load_recording

    folder = require_dataset("pyshoe-vicon")
    paths = sorted(folder.glob("2017-11-22-11-2*.mat"))[:2] + sorted(folder.glob("2017-11-22-11-30-*.mat"))
    recs = [load_recording(p) for p in paths]
    # Log grid 0.0875, 0.175, 0.35, 0.7, 1.4: the thesis default 0.35 is on it, so
    # the tuned mean error cannot exceed the default's.
    space = {"detector__threshold": (0.35 / 4, 0.35 * 4)}
    res = tune("pns", space, recs, metric="pyshoe_m", method="grid", n_grid=5)
    ev = Evaluator("pns", recs, "pyshoe_m")
    default = ev.score({}, range(len(recs)))
    assert ev.score({"detector__threshold": 0.35}, range(len(recs))) == pytest.approx(default)
    assert res.score <= default + 1e-12
    assert res.n_evaluations == 5
    cv = cross_validate("pns", space, recs, metric="pyshoe_m", method="grid", n_grid=5)
    for f in cv.folds:
        # On a shared grid, the recording's own optimum cannot be beaten by others' choice.
        assert f.self_error <= f.cross_error + 1e-12
        assert f.self_error > 0
    assert cv.n_runs <= 5 * len(recs) + len(recs)


def test_a_metric_the_recording_cannot_give_is_an_error_not_a_penalty():
    """Before: with no truth every candidate scored the penalty (100) and `tune`
    reported a 'best' setting."""
    ev = Evaluator(_Offset(), [_rec(1.0, "walk")], metric="ate_m")
    with pytest.raises(ConfigError, match="walk: metric 'ate_m' is not available on this recording"):
        ev.error({"gain": 1.0}, 0)


def test_a_signal_swallowed_inside_compiled_code_still_ends_the_search(monkeypatch):
    """SIGTERM's handler raised inside numba's callbacks could be lost and `tune`
    ran on; the evaluator checks the handler's record before every run."""
    import footnav.outputs as outputs

    ev = Evaluator(_Offset(), [_rec(1.0, "a")], metric=_err)
    assert ev.error({"gain": 1.0}, 0) == pytest.approx(0.0)
    monkeypatch.setattr(outputs, "_SIGNALLED", 15)
    with pytest.raises(SystemExit) as exc:
        ev.error({"gain": 2.0}, 0)
    assert exc.value.code == 128 + 15
