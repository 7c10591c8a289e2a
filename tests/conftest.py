"""Shared fixtures. Real datasets are read from ../shared/datasets (or
$FOOTNAV_DATASETS); tests needing them skip with a clear reason when absent."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.datasets import dataset_dir, shared_datasets_dir
from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo


@pytest.fixture(scope="session")
def datasets_root():
    root = shared_datasets_dir()
    if root is None:
        pytest.skip("shared datasets folder not found (set FOOTNAV_DATASETS or place shared/datasets beside the repo)")
    return root


def require_dataset(name: str):
    d = dataset_dir(name)
    if d is None:
        pytest.skip(f"dataset {name!r} not found under the shared datasets folder")
    return d


@pytest.fixture
def static_recording():
    """10 s of a level IMU at rest, 100 Hz, with a small known noise."""
    rng = np.random.default_rng(0)
    n = 1000
    t = np.arange(n) / 100.0
    accel = np.tile([0.0, 0.0, -9.81], (n, 1)) + rng.normal(0, 0.01, (n, 3))
    gyro = rng.normal(0, 0.001, (n, 3))
    mag = np.tile([0.2, 0.0, 0.4], (n, 1))
    s = ImuStream("imu0", t, gyro, accel, mag=mag, placement="right_foot", nominal_rate_hz=100.0)
    truth = GroundTruth(closed_loop=True, zero_velocity={"truth": np.ones(n, bool)})
    return Recording((s,), truth=truth, source=SourceInfo(path="synthetic", format="test"))
