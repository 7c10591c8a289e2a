"""The thesis's distributed virtual IMU: gyro from one unit, accelerometer from
another, magnetometer from a third, each converted to NED first (Johnson 2016,
distributed-sensor experiments).

Each chosen unit's own attitude ``q_u(t)`` (sensor → NED) comes from an attitude
estimator run on that unit alone (default: the thesis's PNS complementary filter,
``footnav.registry.ESTIMATORS.create("pns")``, whose trajectory attitude is used).
Its measurement is rotated into NED, ``x_n = R(q_u) x_u``, and then expressed in the
gyro unit's frame so that any single-IMU estimator can run on the result:

    ω_v = ω_g,   f_v = R(q_g)ᵀ R(q_a) f_a,   m_v = R(q_g)ᵀ R(q_m) m_m.

With gyro and accelerometer on the same unit this is that unit unchanged (apart
from the magnetometer). The units' NED frames must share one heading reference
(magnetometer-aided attitude), otherwise their yaw origins differ: the thesis's
finding that gyro and accelerometer must stay together shows up here as well.
The virtual stream keeps the gyro unit's mounting, lever arm and placement. The
streams must share one time base (``footnav align``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from footnav.arrays.fusion import Fusion, require_common_time_base
from footnav.data.model import Recording
from footnav.errors import ConfigError, DataError
from footnav.rotations import quat_to_matrix


@dataclass
class DistributedIMU(Fusion):
    """``gyro_from``, ``accel_from``, ``mag_from``: stream names or indices;
    ``attitude``: registered estimator name giving each unit's attitude, with
    ``attitude_settings`` (default ``declination=0``: headings from magnetic north,
    one reference for every unit)."""

    name: ClassVar[str] = "distributed"
    gyro_from: str | int = 0
    accel_from: str | int = 1
    mag_from: str | int = 2
    attitude: str = "pns"
    attitude_settings: dict = dataclasses.field(default_factory=lambda: {"declination": 0.0})

    def _index(self, rec: Recording, key: str | int, what: str) -> int:
        names = [s.name for s in rec.streams]
        if isinstance(key, str) and key in names:
            return names.index(key)
        if isinstance(key, (int, np.integer)) or (isinstance(key, str) and key.lstrip("-").isdigit()):
            i = int(key)
            if 0 <= i < len(names):
                return i
        raise ConfigError(f"distributed IMU: {what}_from={key!r} is not a stream of the recording (streams: {names})")

    def _attitude(self, rec: Recording, i: int) -> np.ndarray:
        from footnav.registry import ESTIMATORS  # by name: arrays sit below the estimators

        single = dataclasses.replace(rec, streams=(rec.streams[i],))
        return ESTIMATORS.create(self.attitude, **self.attitude_settings).estimate(single).attitude

    def fuse(self, recording: Recording) -> Recording:
        require_common_time_base(recording)
        ig = self._index(recording, self.gyro_from, "gyro")
        ia = self._index(recording, self.accel_from, "accel")
        im = self._index(recording, self.mag_from, "mag")
        if recording.streams[im].mag is None:
            im = None  # no magnetometer there: the virtual IMU has none either
        qs = {i: self._attitude(recording, i) for i in {ig, ia, *([im] if im is not None else [])}}
        Rg = quat_to_matrix(qs[ig])
        g, a = recording.streams[ig], recording.streams[ia]
        accel = np.einsum("nji,njk,nk->ni", Rg, quat_to_matrix(qs[ia]), a.accel)
        mag = None
        if im is not None:
            m = recording.streams[im]
            mag = np.einsum("nji,njk,nk->ni", Rg, quat_to_matrix(qs[im]), m.mag)
        virtual = dataclasses.replace(g, name="distributed", accel=accel, mag=mag,
                                      mag_unit=recording.streams[im].mag_unit if im is not None else g.mag_unit)
        meta = dict(recording.metadata)
        meta["fusion"] = {"strategy": "distributed", "gyro": g.name, "accel": a.name,
                          "mag": None if im is None else recording.streams[im].name, "attitude": self.attitude}
        return dataclasses.replace(recording, streams=(virtual,), metadata=meta)

    def sample_weights(self, arr):  # pragma: no cover - not a weighted average
        raise DataError("the distributed IMU is not a weighted average")


__all__ = ["DistributedIMU"]
