"""The constraints data layer: CSV readers, their one-line errors, truth helpers."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.constraints import (
    Anchor, Constraints, Laps, Revisit, anchors_from_footprints, constraints_from_truth,
    parse_laps, read_anchors, read_laps, read_revisits,
)
from footnav.data.model import GroundTruth, ImuStream, Recording
from footnav.errors import ConfigError, DataError


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_anchors_optional_columns_and_defaults(tmp_path):
    p = _write(tmp_path, "a.csv", "t,x,y,z,sigma_m\n1.5,2,3,,\n# note\n4,5,6,-1,0.2\n")
    a = read_anchors(p)
    assert [x.t for x in a] == [1.5, 4.0]
    assert a[0].z is None and a[0].sigma_m == 0.05
    assert a[1].z == -1.0 and a[1].sigma_m == 0.2
    assert a[1].source.endswith("a.csv line 4")


@pytest.mark.parametrize("text, needle", [
    ("t,x,y\n1,2,abc\n", "line 2: y is 'abc', not a number"),
    ("t,x,y\n1,2,3\n1,4,5\n", "line 3: duplicate time 1 s (also line 2)"),
    ("t,x\n1,2\n", "lacks column(s) y"),
    ("t,x,y,w\n1,2,3,4\n", "unknown column(s) w"),
    ("t,x,y\n1,2\n", "line 2: 2 fields"),
    ("t,x,y,sigma_m\n1,2,3,0\n", "line 2: sigma_m is 0"),
    ("t,x,y\n1,2,nan\n", "not a finite number"),
    ("t,x,y\n", "no data rows"),
])
def test_anchor_errors_name_file_and_row(tmp_path, text, needle):
    p = _write(tmp_path, "bad.csv", text)
    with pytest.raises(DataError) as exc:
        read_anchors(p)
    msg = str(exc.value)
    assert "bad.csv" in msg and needle in msg and "\n" not in msg


def test_revisits_and_their_errors(tmp_path):
    r = read_revisits(_write(tmp_path, "r.csv", "t1,t2\n1,20\n3,30\n"))
    assert [(x.t1, x.t2, x.sigma_m) for x in r] == [(1, 20, 0.05), (3, 30, 0.05)]
    with pytest.raises(DataError, match=r"r2.csv, line 3: duplicate revisit 1/20"):
        read_revisits(_write(tmp_path, "r2.csv", "t1,t2\n1,20\n20,1\n"))
    with pytest.raises(DataError, match="line 2: t1 and t2 are both 5"):
        read_revisits(_write(tmp_path, "r3.csv", "t1,t2\n5,5\n"))


def test_laps_file_and_list(tmp_path):
    laps = read_laps(_write(tmp_path, "l.csv", "t\n10\n300\n590\n"))
    assert laps.times == (10.0, 300.0, 590.0)
    assert [(r.t1, r.t2) for r in laps.revisits()] == [(10.0, 300.0), (10.0, 590.0)]
    assert parse_laps("10,300").times == (10.0, 300.0)
    with pytest.raises(DataError, match="line 3: duplicate time 10"):
        read_laps(_write(tmp_path, "l2.csv", "t\n10\n10\n"))
    with pytest.raises(DataError, match="line 3: lap time 5 s comes before"):
        read_laps(_write(tmp_path, "l3.csv", "t\n10\n5\n"))
    with pytest.raises(ConfigError, match="neither a CSV file"):
        parse_laps("10,abc")
    # before: one time was accepted and silently did nothing, empty fields were skipped
    with pytest.raises(ConfigError, match=r"one lap time \(99 s\); laps need at least two boundaries"):
        parse_laps("99")
    with pytest.raises(ConfigError, match="an empty time in the list"):
        parse_laps("2.6,,8.9")
    with pytest.raises(ConfigError, match="--laps is empty"):
        parse_laps(" ")


def test_anchor_coordinates_must_be_local():
    """Before: x = 1e20 m went into the EKF as a position and the sane anchor was rejected."""
    assert Anchor(1.0, -1e6, 1e6, -20.0).x == -1e6
    for kw in ({"x": 1e20}, {"y": -2e6}, {"z": 5e6}):
        with pytest.raises(ConfigError, match=r"beyond ±1e\+06 m: the map frame is local"):
            Anchor(**{"t": 1.0, "x": 0.0, "y": 0.0, **kw})


def test_times_outside_the_recording_are_refused():
    c = Constraints(anchors=(Anchor(1.0, 0, 0, source="a.csv line 2"),), revisits=(Revisit(2.0, 99.0, source="r.csv line 5"),))
    c.check_times(0.0, 100.0)
    with pytest.raises(DataError, match=r"r.csv line 5: time 99 s is outside walk \(0-50 s\)"):
        c.check_times(0.0, 50.0, "walk")
    with pytest.raises(DataError, match="duplicate anchor time"):
        Constraints(anchors=(Anchor(1.0, 0, 0), Anchor(1.0, 1, 1)))


def test_describe_counts_what_was_given():
    c = Constraints(anchors=(Anchor(1.0, 0, 0, 2.0),), closed_loop=True, laps=Laps((1.0, 5.0, 9.0)))
    assert c.describe() == {"anchors": 1, "revisits": 0, "closed_loop": True, "laps": 3, "anchor_3d": 1}
    assert len(c.all_revisits()) == 2 and not c.empty and Constraints().empty


def _recording_with_footprints(k=25):
    n = 1000
    t = np.arange(n) / 100.0 + 5.0
    s = ImuStream("imu0", t, np.zeros((n, 3)), np.tile([0, 0, -9.81], (n, 1)))
    idx = np.linspace(10, n - 10, k).astype(int)
    fp = np.column_stack([np.arange(k) * 0.7, np.sin(np.arange(k))])
    return Recording((s,), truth=GroundTruth(footprint_indices=idx, footprints=fp))


def test_every_kth_footprint_becomes_an_anchor_at_its_time():
    rec = _recording_with_footprints()
    anchors, used = anchors_from_footprints(rec, every=10)
    assert np.flatnonzero(used).tolist() == [0, 10, 20]
    idx = rec.truth.footprint_indices
    assert [a.t for a in anchors] == [rec.primary.t[idx[k]] for k in (0, 10, 20)]
    assert anchors[1].x == pytest.approx(7.0) and anchors[1].y == pytest.approx(np.sin(10))
    c, used2 = constraints_from_truth(rec, anchor_every=10)
    assert len(c.anchors) == 3 and np.array_equal(used, used2)
    with pytest.raises(DataError, match="not say the walk is a closed loop"):
        constraints_from_truth(rec, closed_loop=True)
    with pytest.raises(DataError, match="no lap times"):
        constraints_from_truth(rec, laps=True)
