"""The self-contained HTML report: every figure embedded as a decodable PNG, no
external assets, and it renders in headless Chromium."""

import base64
import io
import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from footnav.cli import main
from footnav.estimators import REGISTRY
from footnav.eval.compare import compare
from footnav.eval.report import expected_figures, report_html, write_outputs
from tests.conftest import require_dataset
from tests.eval.fakes import FakeEKF, FakeGraph, walking_recording

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
IMG = re.compile(r'<img data-figure="([^"]+)" data-recording="([^"]+)"[^>]*src="data:image/png;base64,([^"]+)"')


def figures_in(page: str) -> dict[tuple[str, str], bytes]:
    return {(kind, rec): base64.b64decode(data, validate=True) for kind, rec, data in IMG.findall(page)}


def check_images(page: str, expected) -> None:
    found = figures_in(page)
    missing = set(expected) - set(found)
    assert not missing, f"figures missing from the report: {sorted(missing)}"
    from matplotlib.image import imread

    for key, png in found.items():
        assert png.startswith(PNG_MAGIC), key
        img = imread(io.BytesIO(png))
        assert img.shape[0] > 100 and img.shape[1] > 100, key
        assert np.std(img[..., :3]) > 0.02, f"{key} is blank"


def check_self_contained(page: str) -> None:
    assert not re.search(r'(src|href)="(?!data:)', page), "external asset referenced"
    assert "<link" not in page and "<script" not in page


def test_report_embeds_every_figure_for_both_kinds_of_truth():
    recs = [walking_recording(name="mocap"), walking_recording(name="footprints", footprints=True)]
    comp = compare(recs, [FakeEKF(), FakeGraph()])
    page = report_html(comp)
    want = expected_figures(comp)
    assert {k for k, _ in want} == {"summary", "steps", "error", "gait", "biases", "covariance"}
    assert len(want) == 1 + 5 * 2
    check_images(page, want)
    check_self_contained(page)
    assert "graph is " in page and "% lower than ekf" in page
    for rec in ("mocap", "footprints"):
        assert page.count(f'<td class="l">{rec}</td>') == 2  # one metrics row per estimator
    # one pair table per kind of truth, each with the one wording of a gain
    for key, rec in (("ate_m", "mocap"), ("footprint_rmse_m", "footprints")):
        g, e = comp.run(rec, "graph").metrics[key], comp.run(rec, "ekf").metrics[key]
        row = f'<td class="l">graph is {100 * (e - g) / e:.1f} % lower than ekf</td><td>1/1</td>'
        table = page[page.index(f'data-pairs="{key}"'):]
        assert row in table[:table.index("</table>")]


def test_metrics_json_keeps_trajectory_and_footprint_medians_apart():
    from footnav.eval.report import metrics_document

    recs = [walking_recording(name="mocap"), walking_recording(name="footprints", footprints=True)]
    comp = compare(recs, [FakeEKF(), FakeGraph()])
    doc = metrics_document(comp)
    assert doc["estimator_kinds"] == {"ekf": "filter", "graph": "smoother"}
    assert {r: v["truth_kind"] for r, v in doc["recordings"].items()} == {"mocap": "trajectory",
                                                                          "footprints": "footprints"}
    for key, rec in (("ate_m", "mocap"), ("footprint_rmse_m", "footprints")):
        # one recording each: the median is that recording's value, nothing pooled in
        assert doc["medians"][key]["graph"] == comp.run(rec, "graph").metrics[key]
    assert {(p["key"], p["a"], p["b"]) for p in doc["pairwise"]} == {("ate_m", "graph", "ekf"),
                                                                     ("footprint_rmse_m", "graph", "ekf")}
    page = report_html(comp)
    assert "data-truth='trajectory'" in page and "data-truth='footprints'" in page


def test_report_says_what_is_missing_without_truth_or_extras():
    rec = walking_recording()
    bare = rec.__class__(streams=rec.streams, truth=None, source=rec.source)
    comp = compare([bare], [FakeGraph()])
    page = report_html(comp)
    assert "data-missing='error'" in page
    check_images(page, expected_figures(comp))


def test_write_outputs_keeps_existing_files_without_force(tmp_path):
    comp = compare([walking_recording()], [FakeGraph()])
    out = tmp_path / "r"
    write_outputs(comp, out)
    assert json.loads((out / "metrics.json").read_text())["estimators"] == ["graph"]
    from footnav.errors import OutputExistsError

    with pytest.raises(OutputExistsError):
        write_outputs(comp, out)
    write_outputs(comp, out, force=True)
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "report.html"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium not installed (Debian: apt-get install -y chromium); the HTML-level checks still ran")
    return exe


def render(html_path, png_path, tmp_path) -> None:
    cmd = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run",
           f"--user-data-dir={tmp_path / 'chromium-profile'}", f"--screenshot={png_path}",
           "--window-size=1400,4000", html_path.resolve().as_uri()]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)


def check_screenshot(png_path) -> None:
    from matplotlib.image import imread

    assert png_path.exists() and png_path.stat().st_size > 50_000
    img = imread(str(png_path))[..., :3]
    assert img.shape[:2] == (4000, 1400)
    ink = np.mean(np.any(img < 0.9, axis=-1))
    assert ink > 0.05, f"screenshot is nearly blank ({ink:.1%} of pixels drawn)"


def _real_pair():
    pyshoe = require_dataset("pyshoe-vicon")
    llio = require_dataset("llio-own")
    return [pyshoe / "2017-11-22-11-22-03.mat", llio / "SensorConnectData_31.csv"]


def test_compare_on_real_recordings_renders_in_chromium(tmp_path, monkeypatch):
    """pyshoe-vicon trial + llio-own walk: the real pns estimator and a truth-reading
    stand-in for the smoother (fast, default run)."""
    monkeypatch.setitem(REGISTRY, "graph", "tests.eval.fakes:FakeGraph")
    paths = _real_pair()
    out = tmp_path / "out"
    assert main(["compare", *map(str, paths), "--estimators", "pns,graph", "--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["recordings"]) == {"2017-11-22-11-22-03", "SensorConnectData_31"}
    for rec in doc["recordings"].values():
        for est in ("pns", "graph"):
            m = rec["estimators"][est]
            assert m["status"] == "ok"
            for key in ("end_error_m", "end_error_pct", "distance_m", "steps", "runtime_s"):
                assert key in m and m[key] is not None, (est, key)
    assert doc["recordings"]["SensorConnectData_31"]["truth_kind"] == "footprints"
    assert doc["recordings"]["SensorConnectData_31"]["estimators"]["pns"]["ate_m"] is None
    assert doc["recordings"]["2017-11-22-11-22-03"]["estimators"]["pns"]["pyshoe_m"] is not None
    page = (out / "report.html").read_text()
    check_self_contained(page)
    kinds = {k for k, _ in figures_in(page)}
    assert kinds >= {"summary", "steps", "error", "gait", "biases", "covariance"}
    check_images(page, [(k, r) for k in ("steps", "error", "gait") for r in doc["recordings"]])
    shot = tmp_path / "report.png"
    render(out / "report.html", shot, tmp_path)
    check_screenshot(shot)


def test_compare_all_real_estimators_on_real_recordings(tmp_path):
    """The must-show with every estimator of this build (about 10 s)."""
    paths = _real_pair()
    out = tmp_path / "out"
    rc = main(["compare", *map(str, paths), "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "metrics.json").read_text())
    page = (out / "report.html").read_text()
    ok = [(r, e) for r, rec in doc["recordings"].items() for e, m in rec["estimators"].items() if m["status"] == "ok"]
    assert ok
    want = [(k, r) for k in ("steps", "error", "gait") for r in doc["recordings"]]
    # the smoother reports biases with sigmas and stance marginals
    want += [(k, r) for r, e in ok if e == "graph" for k in ("biases", "covariance")]
    check_images(page, want)
    shot = tmp_path / "report.png"
    render(out / "report.html", shot, tmp_path)
    check_screenshot(shot)


def _simulated_array():
    from footnav.data.simulate import simulate

    return simulate(scenario="corridor", n_imus=4, degraded=1, seed=3, synchronous=True)


def test_report_shows_the_array_weights_noise_scales_and_biases_against_truth():
    from tests.eval.fakes import FakeArrayGraph, FakePNS

    rec = _simulated_array()
    comp = compare([rec], [FakePNS(), FakeArrayGraph()])
    page = report_html(comp)
    check_images(page, [("array", rec.name), ("biases", rec.name)])
    table = page[page.index('data-table="array"'):]
    table = table[:table.index("</table>")]
    units = rec.metadata["units"]
    for u in units:
        # one row per unit of the smoother, none for the filter (it has no array extras)
        row = table[table.index(f'<td class="l">graph</td><td class="l">{u["name"]}</td>'):]
        row = row[:row.index("</tr>")]
        assert ("<td>0.1</td>" if u["degraded"] else "<td>0.3</td>") in row
        assert ("5 (accel), 5 (gyro)" if u["degraded"] else "1 (accel), 1 (gyro)") in row
        true = np.asarray(u["accel"]["bias_mean"])
        assert "[" + ", ".join(f"{x:+.4f}" for x in true) + "]" in row
        # the estimate is truth + 0.002 on each axis: |error| = 0.002 √3
        assert f"<td>{0.002 * np.sqrt(3):.4f}</td>" in row  # m/s²
        assert f"<td>{np.degrees(0.002) * np.sqrt(3):.4f}</td>" in row  # deg/s
    assert '<td class="l">pns</td>' not in table


def test_a_filter_without_bias_states_gets_no_bias_panel():
    from footnav.eval import figures as F
    from tests.eval.fakes import FakePNS

    rec = walking_recording()
    comp = compare([rec], [FakePNS()])
    assert F.bias_plot(rec, comp.ok_runs("walk"), comp.estimators) is None
    assert "data-missing='biases'" in report_html(comp)
    # an estimator reporting all-zero biases (bias states switched off) is left out too
    comp = compare([rec], [FakePNS(), FakeEKF()])
    ekf = comp.run("walk", "ekf")
    zero = {k: (np.zeros_like(v) if k.startswith(("accel_bias/", "gyro_bias/")) else v)
            for k, v in ekf.trajectory.extras.items()}
    ekf.trajectory = ekf.trajectory.__class__(**{**ekf.trajectory.__dict__, "extras": zero})
    assert F.bias_plot(rec, comp.ok_runs("walk"), comp.estimators) is None


def test_gait_figure_covers_the_whole_recording_or_the_chosen_window_and_shows_every_stance_strip():
    from footnav.eval import figures as F

    rec = walking_recording()
    comp = compare([rec], [FakeEKF(), FakeGraph()])
    fig = F.gait_phase_plot(rec, comp.ok_runs("walk"), comp.estimators)
    axes = fig.get_axes()
    assert axes[-1].get_xlim() == pytest.approx((0.0, rec.primary.t[-1] - rec.primary.t[0]))
    strip = axes[1]
    assert [t.get_text() for t in strip.get_yticklabels()] == ["truth (vicon)", "ekf", "graph"]
    # each strip draws one bar per stance of that estimator (40 stances in 40 s)
    bars = [len(c.get_paths()) for c in strip.collections]
    assert bars == [40, 40, 40]
    # the detector statistic spans decades here (1e-3 in stance, 3 in swing): log axis
    assert axes[2].get_yscale() == "log"
    fig = F.gait_phase_plot(rec, comp.ok_runs("walk"), comp.estimators, window=(10.0, 20.0))
    assert fig.get_axes()[-1].get_xlim() == pytest.approx((10.0, 20.0), abs=0.02)


def test_cli_compare_takes_a_gait_window(tmp_path, monkeypatch, capsys):
    from footnav.data import native

    monkeypatch.setitem(REGISTRY, "graph", "tests.eval.fakes:FakeGraph")
    path = tmp_path / "walk.h5"
    native.write_recording(walking_recording(), path)
    assert main(["compare", str(path), "--estimators", "graph", "--gait-window", "5:15",
                 "--out", str(tmp_path / "o")]) == 0
    assert main(["compare", str(path), "--estimators", "graph", "--gait-window", "15",
                 "--out", str(tmp_path / "p")]) == 2
    assert "START:END" in capsys.readouterr().err


def test_log_axis_only_where_the_values_span_decades():
    from matplotlib.figure import Figure

    from footnav.eval.figures import log_if_decades

    ax = Figure().add_subplot()
    assert not log_if_decades(ax, [0.04, 0.07, 0.2]) and ax.get_yscale() == "linear"
    assert log_if_decades(ax, [0.04, 0.07, 7.6]) and ax.get_yscale() == "log"
