"""The one registry mechanism (footnav.base.Registry) and the public names of each
package, importable without gtsam."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from footnav.base import Algorithm, Registry
from footnav.errors import ConfigError, EstimatorUnavailable
from footnav.registry import DETECTORS, ESTIMATORS, FUSIONS


def test_every_registry_uses_the_one_mechanism():
    from footnav import detectors, estimators
    from footnav.arrays import fusion
    from footnav.data.readers import READERS
    from footnav.sensors import SENSOR_MODELS

    assert estimators.REGISTRY is ESTIMATORS and detectors.REGISTRY is DETECTORS and fusion.FUSIONS is FUSIONS
    for reg in (ESTIMATORS, DETECTORS, FUSIONS, READERS, SENSOR_MODELS):
        assert isinstance(reg, Registry)


@pytest.mark.parametrize("registry", [ESTIMATORS, DETECTORS, FUSIONS], ids=lambda r: r.kind)
def test_every_entry_loads_a_class_of_that_name(registry):
    for name in registry:
        if name == "graph":
            pytest.importorskip("gtsam")
        cls = registry.load(name)
        assert issubclass(cls, Algorithm) and cls.name == name


def test_unknown_and_unavailable_names():
    reg = Registry("widget", {"a": "footnav.base:Algorithm", "gone": "footnav.not_built_here:X"},
                   unavailable=EstimatorUnavailable)
    with pytest.raises(ConfigError, match="^unknown widget 'b'; choose from a, gone$"):
        reg.load("b")
    with pytest.raises(EstimatorUnavailable, match="^widget 'gone' is not available in this build$"):
        reg.load("gone")
    reg.register("c", int)
    assert reg.load("c") is int and reg.register("d")(str) is str and reg.load("d") is str
    with pytest.raises(ModuleNotFoundError):  # a missing third-party module is not "unavailable": a real error
        Registry("w", {"x": "no_such_top_level_module_xyz:X"}).load("x")


def test_create_sets_parameters_and_rejects_unknown_ones():
    assert DETECTORS.create("shoe", threshold=1e5).threshold == 1e5
    with pytest.raises(ConfigError, match="has no setting 'nope'"):
        DETECTORS.create("shoe", nope=1)


def _fresh(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_public_names_import_without_gtsam():
    code = ("import sys\n"
            "import footnav.detectors, footnav.estimators, footnav.arrays, footnav.pipeline\n"
            "from footnav.detectors import SHOE, ARED, AMVD, MBGTD, AdaptiveSHOE, LabelDetector\n"
            "from footnav.estimators import ZuptEKF, ZuptEKFRTS, PNS\n"
            "from footnav.arrays import WeightedFusion, DistributedIMU\n"
            "print(SHOE.name, ZuptEKF.name, WeightedFusion.name, 'gtsam' in sys.modules)")
    assert _fresh(code) == "shoe ekf weighted False"


def test_importing_a_package_loads_no_plugin_module():
    code = ("import sys\nimport footnav.detectors, footnav.estimators\n"
            "print(sorted(m for m in sys.modules if m.startswith(('numba', 'gtsam', 'footnav.estimators.',"
            " 'footnav.detectors.')) and m.count('.') < 3))")
    assert _fresh(code) == "['footnav.detectors.base', 'footnav.estimators.base']"


def test_unknown_public_name_is_an_attribute_error():
    import footnav.detectors

    with pytest.raises(AttributeError, match="has no attribute 'NOPE'"):
        footnav.detectors.NOPE  # noqa: B018


def test_data_model_stores_one_array_layout():
    """Fortran-order, float32 or int input: the stream and truth hold read-only
    C-contiguous float64 arrays, so numba kernels compile for one type."""
    from footnav.data.model import GroundTruth, ImuStream
    from footnav.detectors.angular_rate import _metric

    n = 50
    g32 = np.asfortranarray(np.random.default_rng(0).normal(size=(n, 3)).astype(np.float32))
    s_f = ImuStream("a", np.arange(n), g32, np.asfortranarray(np.ones((n, 3))))
    s_c = ImuStream("b", np.arange(n, dtype=float) / 10, np.ones((n, 3)), np.ones((n, 3)))
    tr = GroundTruth(position_t=np.arange(n), position=np.asfortranarray(np.zeros((n, 3), np.float32)))
    for a in (s_f.t, s_f.gyro, s_f.accel, s_c.gyro, tr.position, tr.position_t):
        assert a.dtype == np.float64 and a.flags.c_contiguous and not a.flags.writeable
    before = len(_metric.signatures)
    _metric(s_f.gyro, True)
    _metric(s_c.gyro, True)
    assert len(_metric.signatures) <= before + 1  # one compiled variant for both
