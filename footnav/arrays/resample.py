"""Array members on the primary stream's time base.

Estimators that keep every member of a co-located array (the graph's per-unit
bias chains) need all streams on one set of stamps. :func:`on_primary_time_base`
keeps a member whose stamps already match the primary's (within 0.1 ms) and
linearly interpolates the others onto the primary's stamps (gyro and specific
force; the magnetometer is dropped). Members must cover the primary's span to
within 50 ms (one or two samples of start-up skew): anything more needs a clock
alignment first (:class:`~footnav.arrays.align.TimeAligner`, ``footnav align``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from footnav.data.model import ImuStream, Recording
from footnav.errors import DataError

#: s; stamps closer than this count as the same sample
SAME_STAMP_TOL = 1e-4
#: s; how far a member may start after / end before the primary
COVERAGE_TOL = 0.05


def on_primary_time_base(recording: Recording) -> list[ImuStream]:
    """Every stream of ``recording``, primary first, on the primary's stamps."""
    prim = recording.primary
    out = [prim]
    for s in recording.streams[1:]:
        if s.n_samples == prim.n_samples and np.allclose(s.t, prim.t, atol=SAME_STAMP_TOL):
            out.append(s)
            continue
        if s.t[0] > prim.t[0] + COVERAGE_TOL or s.t[-1] < prim.t[-1] - COVERAGE_TOL:
            raise DataError(
                f"stream {s.name!r} covers {s.t[0]:.3f}-{s.t[-1]:.3f} s but the primary {prim.name!r} "
                f"covers {prim.t[0]:.3f}-{prim.t[-1]:.3f} s; align the array first (footnav align)",
                path=recording.source.path or None,
            )
        gyro = np.stack([np.interp(prim.t, s.t, s.gyro[:, i]) for i in range(3)], 1)
        accel = np.stack([np.interp(prim.t, s.t, s.accel[:, i]) for i in range(3)], 1)
        out.append(dataclasses.replace(s, t=prim.t, gyro=gyro, accel=accel, mag=None))
    return out


__all__ = ["on_primary_time_base"]
