"""Xsens MTw Awinda text exports with step events (voisard-gait): ``xsens-mtw-txt``.

File ``<subject>-<trial>_{lf,rf,lb}.txt``: a first line ``Acquisition frequency:
100 Hz``, a tab-separated header ``PacketCounter Acc_X ... Gyr_Z Mag_X ...``,
then tab-separated numbers. Acc in m/s² (specific force, Xsens sensor frame z up:
at rest the z axis reads about +9.8), Gyr rad/s, Mag in Xsens normalised units
(``mag_unit="normalized"``). No conversion.

Timing: the wireless link loses packets (up to 15 % of a trial), so time comes
from the packet counter, ``(PacketCounter - first) / rate``; the losses then show
as timestamp gaps in the warnings. The step events of ``<subject>-<trial>.json``
(``LeftFootEvents`` / ``RightFootEvents``: sample pairs of each footstep, counted on
the loss-free packet grid — they run past the number of rows in lossy files) are
mapped to the nearest received sample; ``TrialBoundaries``, ``UTurnBoundaries`` and
the subject fields are kept in the metadata.

The voisard-gait folder is AGPL-3.0 (read from its ``LICENSE.txt``): read only, never
shipped.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo
from footnav.data.readers import Reader, register
from footnav.data.readers._common import finish, licence_beside
from footnav.data.readers._fastcsv import head
from footnav.data.readers._table import read_table
from footnav.errors import DataError

FORMAT = "xsens-mtw-txt"
PLACEMENT = {"lf": "left_foot", "rf": "right_foot", "lb": "lower_back"}
EVENTS_KEY = {"lf": "LeftFootEvents", "rf": "RightFootEvents"}


def sniff(path: Path) -> bool:
    lines = head(path, 2048).split(b"\n")
    return len(lines) > 2 and lines[0].startswith(b"Acquisition frequency:") and lines[1].startswith(b"PacketCounter\t")


def read(path: Path, **options) -> Recording:
    if options:
        raise DataError(f"format {FORMAT} takes no options, got {sorted(options)}", path=path)
    first = head(path, 256).split(b"\n", 1)[0].decode("utf-8", "replace")
    m = re.match(r"Acquisition frequency:\s*([0-9.]+)\s*Hz", first)
    if not m:
        raise DataError(f"first line must be 'Acquisition frequency: <rate> Hz', got {first.strip()!r}", path=path, line=1)
    rate = float(m.group(1))
    if not rate > 0:
        raise DataError(f"acquisition frequency must be positive, got {rate}", path=path, line=1)
    tab = read_table(path, n_header=1, delimiter="\t", skip_lines=1)
    packets = tab.get(["PacketCounter"])[:, 0]
    acc = tab.get(["Acc_X", "Acc_Y", "Acc_Z"])
    gyr = tab.get(["Gyr_X", "Gyr_Y", "Gyr_Z"])
    has_mag = all(c in tab.header[-1] for c in ("Mag_X", "Mag_Y", "Mag_Z"))
    mag = tab.get(["Mag_X", "Mag_Y", "Mag_Z"]) if has_mag else None
    dp = np.diff(packets)
    if np.any(dp <= 0):
        i = int(np.flatnonzero(dp <= 0)[0]) + 1
        raise DataError(f"PacketCounter {packets[i]:g} does not increase (after {packets[i - 1]:g})",
                        path=path, line=tab.first_data_line + i, column="PacketCounter")
    lost = int(packets[-1] - packets[0] + 1 - len(packets))
    warnings = [f"{lost} packets lost on the wireless link ({100 * lost / (packets[-1] - packets[0] + 1):.1f} %)"] if lost else []
    mm = re.match(r"(.+)_(lf|rf|lb)$", path.stem)
    where = mm.group(2) if mm else None
    stream = ImuStream(
        name="imu0", t=(packets - packets[0]) / rate, gyro=gyr, accel=acc, mag=mag, mag_unit="normalized",
        placement=PLACEMENT.get(where, "unknown"), nominal_rate_hz=rate,
    )
    meta = {"sensor_model": "xsens-mtw", "packets_lost": lost}
    files = [str(path)]
    truth = None
    side = path.with_name(f"{mm.group(1)}.json") if mm else None
    if side is not None and side.exists():
        files.append(str(side))
        try:
            info = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise DataError(f"step-event file is not valid JSON ({exc})", path=side) from None
        for key in ("Subject", "Trial", "Age", "Gender", "Height", "Weight", "TrialBoundaries", "UTurnBoundaries"):
            if key in info:
                meta[key] = info[key]
        if where in EVENTS_KEY and EVENTS_KEY[where] in info:
            ev = np.asarray(info[EVENTS_KEY[where]], dtype=float)
            if ev.ndim != 2 or ev.shape[1] != 2 or not np.all(np.isfinite(ev)):
                raise DataError(f"{EVENTS_KEY[where]} must be a list of [start, end] pairs", path=side)
            grid = packets - packets[0]
            idx = np.clip(np.searchsorted(grid, ev), 0, len(grid) - 1).astype(np.int64)
            truth = GroundTruth(step_events=idx, frame="")
    lic = licence_beside(path)
    voisard = lic.startswith("AGPL")
    src = SourceInfo(";".join(files), FORMAT, licence=lic,
                     attribution="Voisard et al., reference gait data set (IPOL 2023)" if voisard else "")
    return finish(Recording((stream,), truth=truth, source=src, metadata=meta), warnings)


register(Reader(FORMAT, "Xsens MTw text export (voisard-gait), optional <trial>.json step events", sniff, read))
