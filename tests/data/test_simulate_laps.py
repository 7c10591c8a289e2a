"""``simulate(laps=N)``: the same footfalls every lap, true lap times in the truth."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.simulate import simulate
from footnav.errors import ConfigError


def test_lap_times_are_stances_on_the_start_point(tmp_path):
    rec = simulate("track", laps=2, rate_hz=50.0, timing=None, ideal=True, seed=1)
    tr = rec.truth
    assert tr.lap_times is not None and len(tr.lap_times) == 3
    assert tr.path_length_m == pytest.approx(2 * 404.6)
    i = np.searchsorted(tr.position_t, tr.lap_times)
    assert tr.zero_velocity["truth"][i].all()
    assert np.abs(tr.position[i, :2] - tr.position[i[0], :2]).max() < 1e-9
    # halfway through a lap the foot is far from the start
    assert np.linalg.norm(tr.position[(i[0] + i[1]) // 2, :2]) > 50
    from footnav.data.native import read_recording, write_recording

    write_recording(rec, tmp_path / "r.h5")
    assert np.allclose(read_recording(tmp_path / "r.h5").truth.lap_times, tr.lap_times)


def test_laps_need_a_closed_level_path():
    with pytest.raises(ConfigError, match="not a closed level loop"):
        simulate("stairs", laps=2, rate_hz=50.0, timing=None)
    assert simulate("stairs", rate_hz=50.0, timing=None, ideal=True).truth.lap_times is None
    assert len(simulate("corridor", rate_hz=50.0, timing=None, ideal=True).truth.lap_times) == 2
