"""The small real recording shipped inside the package.

``llio_exp31.h5`` is llio-own experiment 31 (MIT licence, see ``LICENSE`` and
``ATTRIBUTION.md`` here): a 42.7 s, 48 m indoor walk with a MicroStrain
3DM-GX5-25 on the foot at 200 Hz (9-DOF: accelerometer, gyro, magnetometer in
Gauss) and 34 measured footprints on a floor-tile grid. It was converted from
``SensorConnectData_31.csv`` (+ ``.mat`` and stride CSV) by the
``sensorconnect-csv`` reader and written with :func:`footnav.data.native.write_recording`,
so it is in SI units with the footprint truth attached.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from footnav.data.model import Recording

DEFAULT_FILE = "llio_exp31.h5"


def default_recording_path() -> Path:
    """Path of the embedded default recording (inside the installed package)."""
    return Path(str(resources.files(__name__).joinpath(DEFAULT_FILE)))


def load_default() -> Recording:
    """The embedded default recording (llio-own exp 31) as a :class:`Recording`."""
    from footnav.data.native import read_recording

    return read_recording(default_recording_path())


__all__ = ["DEFAULT_FILE", "default_recording_path", "load_default"]
