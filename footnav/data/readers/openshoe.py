"""OpenShoe logged text (``openshoe-txt``) and the zupt-aided-ins ``square2.mat``
(``zupt-mat``): two headerless formats of the OpenShoe family.

**OpenShoe text**: one sample per line, ``ax,ay,az,gx,gy,gz`` in m/s² and rad/s,
no timestamps; the OpenShoe unit samples at 820 Hz (option ``rate_hz``), so time
is ``row / 820`` s. At rest the z axis reads about +9.8: the sensor frame is z-up
and the values are specific force, used as is.

**square2.mat** (MATLAB v5): ``u`` 6×N — rows accelerometer (m/s²) and gyro
(rad/s) — plus the authors' attitude estimate ``dcm``, ``quat`` (ignored); 100 Hz
(option ``rate_hz``). At rest z reads -9.82: z-down sensor frame, specific force,
used as is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from footnav.data.model import ImuStream, Recording, SourceInfo
from footnav.data.readers import Reader, register
from footnav.data.readers._common import finish, licence_beside, load_mat, mat_array, rate_option
from footnav.data.readers._fastcsv import head, parse_numeric, read_bytes
from footnav.errors import DataError

OPENSHOE_RATE_HZ = 820.0
SQUARE_RATE_HZ = 100.0


def sniff_openshoe(path: Path) -> bool:
    if path.suffix.lower() != ".txt":
        return False
    lines = head(path, 4096).split(b"\n")[:-1][:5]
    if not lines:
        return False
    try:
        return all(len([float(x) for x in ln.split(b",")]) == 6 for ln in lines)
    except ValueError:
        return False


def _rate(options: dict, default: float, path: Path, fmt: str) -> float:
    rate = rate_option(options, default, path, fmt)
    return rate


def read_openshoe(path: Path, **options) -> Recording:
    rate = _rate(options, OPENSHOE_RATE_HZ, path, "openshoe-txt")
    data = read_bytes(path)
    cols = ["ax", "ay", "az", "gx", "gy", "gz"]
    values = parse_numeric(data, 6, path=path, first_line=1, columns=cols)
    if len(values) < 2:
        raise DataError(f"only {len(values)} sample(s)", path=path)
    stream = ImuStream("imu0", np.arange(len(values)) / rate, gyro=values[:, 3:6], accel=values[:, 0:3],
                       placement="left_foot", nominal_rate_hz=rate)
    src = SourceInfo(str(path), "openshoe-txt", licence=licence_beside(path), attribution="OpenShoe project (Nilsson, Skog, Händel et al.)")
    return finish(Recording((stream,), source=src, metadata={"sensor_model": "openshoe"}))


def sniff_zupt_mat(path: Path) -> bool:
    if path.suffix.lower() != ".mat":
        return False
    try:
        import scipy.io

        shapes = {n: s for n, s, _ in scipy.io.whosmat(str(path))}
    except Exception:
        return False
    return "u" in shapes and len(shapes["u"]) == 2 and shapes["u"][0] == 6


def read_zupt_mat(path: Path, **options) -> Recording:
    rate = _rate(options, SQUARE_RATE_HZ, path, "zupt-mat")
    m = load_mat(path)
    u = mat_array(m, "u", path, (6, None))
    stream = ImuStream("imu0", np.arange(u.shape[1]) / rate, gyro=u[3:6].T, accel=u[0:3].T,
                       placement="foot", nominal_rate_hz=rate)
    src = SourceInfo(str(path), "zupt-mat", licence=licence_beside(path), attribution="OpenShoe zupt-aided-ins example (square walk)")
    return finish(Recording((stream,), source=src))


register(Reader("openshoe-txt", "OpenShoe text log: ax,ay,az,gx,gy,gz (m/s², rad/s), 820 Hz", sniff_openshoe, read_openshoe))
register(Reader("zupt-mat", "zupt-aided-ins MATLAB file with u (6×N, m/s², rad/s), 100 Hz", sniff_zupt_mat, read_zupt_mat))
