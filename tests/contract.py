"""Contract tests every registered estimator and detector must pass (a mixin:
subclass it, set ``name`` and ``bad_settings``).

* ``get_params``/``set_params``/``clone`` round-trip, and a clone is independent
  of the original and carries no results (trailing-underscore attributes, nested
  parameter objects' included);
* each of ``bad_settings`` fails at construction and in ``set_params`` with a
  one-line :class:`ConfigError`;
* the algorithm works on a short synthetic walk (:mod:`footnav.data.simulate`):
  estimators give one finite row per sample ending near the true end point,
  detectors flag most true stance samples and few swing samples.
"""

from __future__ import annotations

import functools
import json
from typing import Any, ClassVar

import numpy as np
import pytest

from footnav.base import Registry
from footnav.errors import ConfigError

WALK_M = 4.0


@functools.lru_cache(maxsize=1)
def short_walk():
    """A 4 m straight walk at 100 Hz (18 s with the simulator's standing start),
    one YEI-like unit, truth positions and stance labels (``"truth"``)."""
    from footnav.data.simulate import simulate
    from footnav.data.simulate.scenarios import Path

    return simulate(Path("contract", (("line", WALK_M),)), 1, seed=0, timing=None, rate_hz=100.0)


def _params_json(obj) -> str:
    return json.dumps(obj.get_params(), sort_keys=True, default=repr)


def _results(obj) -> list[str]:
    from footnav.base import Algorithm

    out = [k for k in vars(obj) if k.endswith("_") and not k.startswith("_")]
    for key, value in vars(obj).items():
        if isinstance(value, Algorithm):
            out += [f"{key}.{k}" for k in _results(value)]
    return out


class AlgorithmContract:
    registry: ClassVar[Registry]
    name: ClassVar[str]
    #: settings each of which must be refused (a ConfigError) at construction
    bad_settings: ClassVar[list[dict[str, Any]]] = []

    def make(self, **params):
        return self.registry.create(self.name, **params)

    def run(self, obj):  # pragma: no cover - each kind says how
        """Run ``obj`` on the short walk; returns the object holding the results."""
        raise NotImplementedError

    def test_registered_name(self):
        assert self.registry.load(self.name).name == self.name

    def test_get_set_params_round_trip(self):
        a = self.make()
        b = type(a)()
        b.set_params(**a.get_params(deep=False))
        assert _params_json(b) == _params_json(a)
        assert json.loads(json.dumps(a.get_params(), default=repr))  # JSON-friendly

    def test_clone_is_an_independent_copy_of_the_parameters(self):
        a = self.make()
        c = a.clone()
        assert type(c) is type(a) and _params_json(c) == _params_json(a)
        for key, value in a.get_params(deep=False).items():
            if hasattr(value, "get_params"):
                assert getattr(c, key) is not value, f"clone shares nested {key!r}"

    def test_clone_drops_results(self):
        ran = self.run(self.make())
        assert _results(ran), "running it should leave results (trailing '_' attributes)"
        assert _results(ran.clone()) == []

    def test_bad_settings_fail_at_construction(self):
        assert self.bad_settings, "name at least one setting the class must refuse"
        cls = self.registry.load(self.name)
        for bad in self.bad_settings:
            with pytest.raises(ConfigError) as exc:
                cls(**bad)
            assert "\n" not in str(exc.value)
            with pytest.raises(ConfigError):
                cls().set_params(**bad)

    def test_boolean_settings_are_strict(self):
        """issue 18.4: ``"False"`` must switch a boolean setting off, ``"maybe"`` fail."""
        import dataclasses

        a = self.make()
        flags = [f.name for f in dataclasses.fields(a) if f.init and f.type in (bool, "bool")]
        for name in flags:
            assert getattr(a.clone().set_params(**{name: "False"}), name) is False
            assert getattr(a.clone().set_params(**{name: "yes"}), name) is True
            with pytest.raises(ConfigError, match=f"'{type(a).__name__}.{name}' is a boolean"):
                a.clone().set_params(**{name: "maybe"})

    def test_unknown_setting_is_refused(self):
        with pytest.raises(ConfigError, match="has no setting 'no_such_setting'"):
            self.make().set_params(no_such_setting=1)


class EstimatorContract(AlgorithmContract):
    from footnav.registry import ESTIMATORS as registry  # noqa: N811

    #: largest horizontal distance, m, of the estimated end point from the true one
    end_tolerance_m: ClassVar[float] = 0.5

    def run(self, est):
        return est.run(short_walk())

    def test_estimate_on_a_short_synthetic_walk(self):
        rec = short_walk()
        traj = self.make().estimate(rec)
        n = rec.primary.n_samples
        assert traj.position.shape == (n, 3) and traj.attitude.shape == (n, 4) and traj.stance.shape == (n,)
        assert np.all(np.isfinite(traj.position)) and np.allclose(traj.position[0], 0.0, atol=1e-6)
        assert np.allclose(np.linalg.norm(traj.attitude, axis=1), 1.0, atol=1e-6)
        true_end = rec.truth.position[-1, :2] - rec.truth.position[0, :2]
        assert np.linalg.norm(true_end) == pytest.approx(WALK_M)
        # the walk is along the truth's x axis from a level start: only the heading
        # origin may differ, so compare distances from the start
        assert abs(np.linalg.norm(traj.position[-1, :2]) - WALK_M) < self.end_tolerance_m


class DetectorContract(AlgorithmContract):
    from footnav.registry import DETECTORS as registry  # noqa: N811

    #: least fraction of true stance samples flagged, most of swing samples flagged
    min_stance_recall: ClassVar[float] = 0.6
    max_swing_flagged: ClassVar[float] = 0.2

    def run(self, det):
        return det.prepare(short_walk()).run(short_walk().primary)  # prepare binds labels (a copy)

    def test_detect_on_a_short_synthetic_walk(self):
        rec = short_walk()
        det = self.make().prepare(rec)
        s = rec.primary
        stat, flags = det.statistic(s), det.detect(s)
        assert stat.shape == (s.n_samples,) and flags.shape == (s.n_samples,) and flags.dtype == bool
        assert np.isfinite(float(det.applied_threshold(s)))
        truth = rec.truth.zero_velocity["truth"]
        assert flags[truth].mean() >= self.min_stance_recall
        assert flags[~truth].mean() <= self.max_swing_flagged
