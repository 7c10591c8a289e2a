"""footnav.data.simulate.gaps: gaps cut into true stances."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.simulate import simulate
from footnav.data.simulate.gaps import gaps_in_stance
from footnav.errors import DataError


def test_gaps_are_inside_true_stances_and_as_long_as_asked():
    rec = simulate("corridor", ideal=True, rate_hz=100.0, seed=1)
    cut = gaps_in_stance(rec, seconds=(0.12, 0.2))
    t, zv = rec.primary.t, rec.truth.zero_velocity["truth"]
    kept = np.isin(t, cut.primary.t)
    gone = np.flatnonzero(~kept)
    assert len(gone) > 0 and zv[gone].all()  # only stance samples removed
    dt = np.diff(cut.primary.t)
    big = np.sort(dt[dt > 0.05])
    assert len(big) == 2
    assert big == pytest.approx([0.12 + 0.01, 0.2 + 0.01], abs=0.011)  # the gap plus one sample period
    assert len(cut.truth.position) == len(cut.primary.t) == len(cut.truth.zero_velocity["truth"])


def test_a_walk_without_long_stances_is_refused():
    rec = simulate("corridor", ideal=True, rate_hz=100.0, seed=1)
    with pytest.raises(DataError, match="stance"):
        gaps_in_stance(rec, seconds=(5.0,))
