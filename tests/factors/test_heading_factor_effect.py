"""Effect of the magnetometer-heading factor inside the graph smoother (slow).

* Simulated outdoor walk (clean earth field plus the simulator's hard/soft iron):
  the heading factor must remove most of the heading drift of the IMU-only smoother.
* Real indoor walks (llio-own exps 31-38): the field there is strongly disturbed
  (stance field norms vary by ±30 %, the dip by tens of degrees; even gated, the
  magnetic heading is off by a median 3-13° against the measured footprints while
  the smoother's own yaw is within 1-4°, see ``benchmarks/eval_llio_heading.py``).
  What the gated, robust factor must guarantee there is that it does no harm: the
  footprint RMSE with it stays within a few percent of the RMSE without it on every
  walk. It does *not* improve them measurably, and this test does not claim it does.
"""

from __future__ import annotations

import pytest

from footnav.eval.metrics import footprint_rmse

pytestmark = pytest.mark.slow


def _smoother(use: bool):
    from footnav.estimators.graph import GraphSmoother

    return GraphSmoother(compute_covariance=False, use_magnetometer=use)


def test_heading_factor_removes_heading_drift_on_a_clean_field_walk():
    from footnav.data.simulate import simulate
    from footnav.eval.metrics import ate_horizontal, estimate_at_truth

    rec = simulate("track", seed=1)
    assert rec.primary.has_mag
    ate = {}
    for use in (False, True):
        traj = _smoother(use).estimate(rec)
        _, est, true = estimate_at_truth(traj, rec.truth)
        ate[use] = ate_horizontal(est[:, :2], true[:, :2])
    assert ate[True] < 0.5 * ate[False], ate


def test_heading_factor_does_no_harm_on_the_disturbed_indoor_walks():
    from tests.conftest import require_dataset

    from footnav.data import load_recording

    d = require_dataset("llio-own")
    paths = [d / f"SensorConnectData_{w}.csv" for w in (31, 32, 33, 34, 35, 36, 37, 38)]
    paths = [p for p in paths if p.exists()]
    if not paths:
        pytest.skip("no llio-own walks with a magnetometer")
    rows = []
    for p in paths:
        rec = load_recording(p)
        off = footprint_rmse(_smoother(False).estimate(rec), rec.truth)
        est = _smoother(True)
        on = footprint_rmse(est.estimate(rec), rec.truth)
        assert est.heading_factors_ > 0, f"{p.name}: no stance passed the magnetic gate"
        rows.append((p.name, off, on))
    for name, off, on in rows:
        assert on <= 1.05 * off + 0.02, f"{name}: heading factor made the footprint RMSE worse: {off:.3f} → {on:.3f} m"
    # and the gated headings are used at all: some walks change by at least 1 mm
    assert any(abs(on - off) > 1e-3 for _, off, on in rows), rows
