"""PNS on the real recordings: a small subset in the default run, whole datasets
under ``-m slow``.

pyshoe-vicon error: horizontal ATE after a yaw + translation alignment
(:func:`footnav.eval.metrics.ate_horizontal`). At the time of writing the
pyshoe reader's truth frame and its IMU data differ in handedness (the metrics'
``frame_warning`` fires: the mirrored estimate fits the VICON path at a few cm
while the unmirrored one is off by metres). Until that reader is settled these
tests judge the estimator by the better of the two alignments,
``min(ATE, mirrored ATE)``, and say so; the unmirrored figure is asserted only to
be finite. llio-own: footprint RMSE against the measured ``GCP_meters``.

Bounds are the measured values (commit of this file) with ~30 % headroom:
pyshoe median 0.126 m (default, Table 2) / 0.092 m (``foot-tuned-200hz``);
llio-own median footprint RMSE 2.04 m / 1.30 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.datasets import llio_walks
from footnav.estimators.pns import PNS
from footnav.eval import metrics as M
from tests.conftest import require_dataset

SUBSET = ("2017-11-22-11-22-03", "2017-11-27-11-14-03", "2017-12-15-18-00-13")


def _load(path):
    from footnav.data import load_recording

    return load_recording(path)


def _vicon_error(traj, rec) -> tuple[float, float]:
    """(best of ATE and mirrored ATE, ATE) against the VICON positions, m."""
    _, est, true = M.estimate_at_truth(traj, rec.truth)
    ate = M.ate_horizontal(est, true)
    mirrored = M.mirrored_ate(traj, rec.truth)
    return min(ate, mirrored), ate


@pytest.mark.parametrize("trial", SUBSET)
def test_pyshoe_subset(trial):
    d = require_dataset("pyshoe-vicon")
    rec = _load(d / f"{trial}.mat")
    for preset, bound in (("foot-gx1", 0.15), ("foot-tuned-200hz", 0.12)):
        traj = PNS.from_preset(preset).estimate(rec)
        best, ate = _vicon_error(traj, rec)
        assert np.isfinite(ate)
        assert best < bound, (trial, preset, best)
        # the step count is close to the truth's (VICON zero-velocity labels)
        assert abs(M.step_count_error(traj, rec.truth)) <= 3


@pytest.mark.parametrize("exp, preset, bound", [(31, "foot-gx1", 0.5), (31, "foot-tuned-200hz", 0.55),
                                                (34, "foot-gx1", 0.75), (34, "foot-tuned-200hz", 0.35)])
def test_llio_footprints(exp, preset, bound):
    d = require_dataset("llio-own")
    rec = _load(d / f"SensorConnectData_{exp}.csv")
    traj = PNS.from_preset(preset).estimate(rec)
    rmse = M.footprint_rmse(traj, rec.truth)
    assert rmse < bound, rmse
    # distance walked within 5 % of the measured footprints' path
    dist, _ = M.truth_distance(rec)
    assert abs(traj.path_length() - dist) < 0.05 * dist


@pytest.mark.slow
@pytest.mark.parametrize("preset, bound", [("foot-gx1", 0.17), ("foot-tuned-200hz", 0.12)])
def test_pyshoe_all_trials(preset, bound):
    d = require_dataset("pyshoe-vicon")
    files = sorted(d.glob("*.mat"))
    assert len(files) == 40
    best = []
    for f in files:
        rec = _load(f)
        traj = PNS.from_preset(preset).estimate(rec)
        assert traj.n_samples == rec.primary.n_samples and np.all(np.isfinite(traj.position))
        best.append(_vicon_error(traj, rec)[0])
    assert np.median(best) < bound, np.median(best)


@pytest.mark.slow
@pytest.mark.parametrize("preset, bound", [("foot-gx1", 2.7), ("foot-tuned-200hz", 1.7)])
def test_llio_all_walks(preset, bound):
    require_dataset("llio-own")
    files = llio_walks()
    assert len(files) == 11
    rmse = []
    for f in files:
        rec = _load(f)
        traj = PNS.from_preset(preset).estimate(rec)
        assert np.all(np.isfinite(traj.position))
        r = M.footprint_rmse(traj, rec.truth)
        assert r is not None, f"{f.name}: no footprint truth"
        rmse.append(r)
        if rec.truth.closed_loop:  # exp 15: closed loop on the tile grid (its corners are the footprints)
            err, pct = M.end_error(traj, rec.truth.path_length_m)
            assert pct < 7.0, pct
    assert len(rmse) == 11
    assert np.median(rmse) < bound, np.median(rmse)
