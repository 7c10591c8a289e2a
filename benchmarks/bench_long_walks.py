"""Long walks: time, peak memory, convergence and loop-closure error of the graph
smoother (windowed automatically above ``window_above_s``) against the EKF.

    python benchmarks/bench_long_walks.py [--minutes 5 30 60 120] [--out docs/results/long-walks.md]
    python benchmarks/bench_long_walks.py --batch-minutes 5 10 20   # one batch, LM iterations
    python benchmarks/bench_long_walks.py --compare-minutes 15 20   # windowed against one batch
    python benchmarks/bench_long_walks.py --profile-minutes 30 120   # where the time goes
    python benchmarks/bench_long_walks.py --converge-minutes 30 120  # default LM tolerance against 1e-6
    python benchmarks/bench_long_walks.py --repeats 3   # median time of 3 runs, range beside it

Inputs: the simulator's ``track`` scenario (the thesis's 404.6 m lap, about 4.9 min
per lap) walked ``N`` laps at 200 Hz, 3DM-GX5-25 error model, seed 0; a walk of M
minutes is ``round(M / 4.9)`` laps. Each length is simulated once into a cached
.h5 and each run is its own process reading it (peak resident memory by
``resource.getrusage``, which sees GTSAM's C++ allocations, unlike tracemalloc;
it includes the recording itself and the Python/numba/gtsam imports), the
estimators called on the loaded recording. Loop-closure error: horizontal distance between
the first and last sample of the estimate (the track ends where it starts). No
constraints are given: this is the free walk. Writes a markdown table stamped with
the commit and the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _stamp import check_output, commit, write

LAP_MIN = 4.9


CACHE = Path(os.environ.get("TMPDIR", "/tmp")) / "footnav-long-walks"


def walk_file(minutes: float) -> Path:
    """The walk of about ``minutes`` as a native .h5 (simulated once, cached), so a
    child process reads it instead of simulating and its peak memory is the
    estimator's and the recording's alone."""
    from footnav.data.native import write_recording
    from footnav.data.simulate import simulate

    laps = max(1, int(round(minutes / LAP_MIN)))
    path = CACHE / f"track-{laps}laps-200hz-seed0.h5"
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        rec = simulate("track", laps=laps, rate_hz=200.0, timing=None, synchronous=True, sensor="3dm-gx5-25", seed=0)
        write_recording(rec, path, force=True)
    return path


def walk(minutes: float):
    from footnav.data.native import read_recording

    return read_recording(walk_file(minutes))


class RssSampler:
    """Largest resident set (MB, /proc/self/statm every 20 ms) while the block runs,
    and the resident set just before it: the process's ``ru_maxrss`` is dominated by
    reading the recording, which both estimators share."""

    def __enter__(self):
        import threading

        self.before_mb = self._rss()
        self.peak_mb = self.before_mb
        self._stop = threading.Event()

        def loop():
            while not self._stop.wait(0.02):
                self.peak_mb = max(self.peak_mb, self._rss())

        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak_mb = max(self.peak_mb, self._rss())

    @staticmethod
    def _rss() -> float:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def one(minutes: float, estimator: str, settings: dict) -> dict:
    from footnav.estimators import make_estimator

    rec = walk(minutes)
    est = make_estimator(estimator)
    if settings:
        est.set_params(**settings)
    if estimator == "graph":
        est.set_params(compute_covariance=False, progress=False)
    est.clone().estimate(rec.with_streams([rec.primary.slice(0, 4000)]))  # warm-up: numba compile / cache load
    sampler = RssSampler()
    t0, c0 = time.perf_counter(), time.thread_time()
    with sampler:
        traj = est.estimate(rec)
    dt, cpu = time.perf_counter() - t0, time.thread_time() - c0
    p = traj.position
    out = {"minutes": rec.primary.duration_s / 60, "samples": rec.primary.n_samples, "estimator": estimator,
           "seconds": dt, "cpu_seconds": cpu, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
           "estimate_peak_mb": sampler.peak_mb, "before_mb": sampler.before_mb,
           "loop_error_m": float(np.linalg.norm(p[-1, :2] - p[0, :2]))}
    if estimator == "graph":
        rep = est.windows_
        out.update(iterations=int(est.iterations_), converged=bool(est.converged_),
                   windows=0 if rep is None else len(rep.windows),
                   max_window_iterations=None if rep is None else int(max(rep.iterations)),
                   notes=est.notes())
    return out


def lm_variants(minutes: float) -> list[str]:
    """One batch of the walk under Levenberg-Marquardt variants (GTSAM parameters
    patched into footnav's solve_batch): why the iteration count grows."""
    import gtsam

    import footnav.estimators.graph.solve as sv
    from footnav.errors import EstimationError
    from footnav.estimators.graph import GraphSmoother

    rec = walk(minutes)
    original = sv.solve_batch
    rows = ["", f"Levenberg-Marquardt variants, one batch of {rec.primary.duration_s / 60:.0f} min (window='off', "
                "no ZUPT rejection):", "", "| variant | s | iterations | final error | loop error m |", "|---|---|---|---|---|"]
    for label, setup in (("footnav default (lambda0 1e-3, factor 10)", lambda p: None),
                         ("diagonal damping", lambda p: p.setDiagonalDamping(True)),
                         ("lambda0 1e-5", lambda p: p.setlambdaInitial(1e-5)),
                         ("lambda factor 3", lambda p: p.setlambdaFactor(3.0))):
        def patched(graph, values, name, max_iterations, setup=setup):
            params = gtsam.LevenbergMarquardtParams()
            params.setMaxIterations(int(max_iterations))
            params.setRelativeErrorTol(sv.RELATIVE_ERROR_TOL)
            params.setAbsoluteErrorTol(1e-6)
            params.setlambdaInitial(sv.LAMBDA_INITIAL)
            setup(params)
            opt = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
            try:
                result = opt.optimize()
            except RuntimeError as exc:
                raise EstimationError(str(exc).strip().splitlines()[0]) from None
            return result, int(opt.iterations()), float(graph.error(result))

        sv.solve_batch = patched
        est = GraphSmoother(compute_covariance=False, window="off", progress=False)
        est.set_params(stance__rejection=None)
        t0 = time.perf_counter()
        try:
            p = est.estimate(rec).position
            rows.append(f"| {label} | {time.perf_counter() - t0:.1f} | {est.iterations_} | {est.final_error_:.0f} | "
                        f"{np.linalg.norm(p[-1, :2] - p[0, :2]):.2f} |")
        except EstimationError as exc:
            rows.append(f"| {label} | failed: {exc} | | | |")
        print(rows[-1], flush=True)
    sv.solve_batch = original
    return rows


def windowed_vs_batch(minutes: float) -> list[str]:
    """The walk of about ``minutes`` solved in windows (forced on) and in one batch,
    free (``window="fixed"``, ``window_s`` s windows) and with its true lap times
    (lap by lap against one batch with the same lap constraints, which starts from
    the lap windows' solution): ATE against the truth positions (yaw + translation
    aligned) and end error. Short enough that the one batch converges (its
    iteration count is in the table)."""
    from footnav.data.constraints import Constraints, Laps
    from footnav.estimators.graph import GraphSmoother
    from footnav.eval.metrics import evaluate

    rec = walk(minutes)
    laps = Constraints(laps=Laps(tuple(rec.truth.lap_times)))
    rows = []
    for label, kw, cons in (("free, one batch", {"window": "off"}, None),
                            ("free, windows of 300 s", {"window": "fixed"}, None),
                            ("laps, one batch (from the lap windows)", {"window": "off"}, laps),
                            ("laps, lap by lap", {"window": "laps"}, laps)):
        est = GraphSmoother(compute_covariance=False, progress=False, **kw)
        t0 = time.perf_counter()
        tr = est.estimate(rec, constraints=cons)
        dt = time.perf_counter() - t0
        p = tr.position
        nw = 0 if est.windows_ is None else len(est.windows_.windows)
        rows.append((label, evaluate(tr, rec)["ate_m"], float(np.linalg.norm(p[-1, :2] - p[0, :2])), dt,
                     est.iterations_, est.converged_, nw))
        print(rows[-1], flush=True)
    out = ["", f"Windowed against one batch, {rec.primary.duration_s / 60:.1f} min ({len(rec.truth.lap_times) - 1} laps, "
               f"lap times from the simulator's truth):", "",
           "| run | windows | ATE m (aligned, truth positions) | end error m | s | LM iterations | converged |",
           "|---|---|---|---|---|---|---|"]
    out += [f"| {a} | {g} | {b:.2f} | {c:.2f} | {d:.1f} | {e} | {f} |" for a, b, c, d, e, f, g in rows]
    out += ["", f"Windowed ATE / one-batch ATE: free {rows[1][1] / rows[0][1]:.3f}, laps {rows[3][1] / rows[2][1]:.3f} "
                "(the issue asks for at most 1.05). Over laps, `window=\"off\"` starts its batch from the lap "
                "windows' solution (its seconds include them; its LM iterations are the batch's own); "
                "`benchmarks/long_walks_seeds.py --lap-seeds` also runs it from dead reckoning."]
    return out


def converge_check(minutes: float, tight: float = 1e-6) -> list[str]:
    """The windowed smoother on the walk of about ``minutes`` at footnav's
    Levenberg-Marquardt tolerance and at ``tight``: if the default stops at the
    optimum, the tight run barely moves the result."""
    import footnav.estimators.graph.solve as sv
    from footnav.estimators.graph import GraphSmoother
    from footnav.eval.metrics import evaluate

    rec = walk(minutes)
    default = sv.RELATIVE_ERROR_TOL
    rows = ["", f"Convergence, {rec.primary.duration_s / 60:.0f} min: the windowed smoother at the default relative "
                f"error tolerance and at {tight:g}:", "",
            "| tolerance | LM iterations (max per window) | ATE m (aligned) | loop error m | s |", "|---|---|---|---|---|"]
    try:
        for tol in (default, tight):
            sv.RELATIVE_ERROR_TOL = tol
            est = GraphSmoother(compute_covariance=False, progress=False)
            t0 = time.perf_counter()
            tr = est.estimate(rec)
            dt = time.perf_counter() - t0
            p = tr.position
            its = est.windows_.iterations if est.windows_ is not None else [est.iterations_]
            rows.append(f"| {tol:g} | {sum(its)} ({max(its)}) | {evaluate(tr, rec)['ate_m']:.2f} | "
                        f"{np.linalg.norm(p[-1, :2] - p[0, :2]):.2f} | {dt:.1f} |")
            print(rows[-1], flush=True)
    finally:
        sv.RELATIVE_ERROR_TOL = default
    return rows


#: profile rows: (stage, (file suffix, function name)); cumulative seconds under cProfile
STAGES = (("stance detection, time base, keyframes", ("graph/prepare.py", "prepare")),
          ("preintegration", ("graph/problem.py", "_preintegrate_all")),
          ("graph building (build_problem, preintegration included)", ("graph/problem.py", "build_problem")),
          ("Levenberg-Marquardt (gtsam optimize)", ("~", "<built-in method gtsam.gtsam.optimize>")),
          ("border priors (past factors linearised, marginalised)", ("graph/windows.py", "border_prior")),
          ("output: per-sample states", ("graph/output.py", "trajectory_from")),
          ("stitching the windows", ("graph/windows.py", "add")))


def profile_stages(minutes: float) -> list[str]:
    """Where the windowed smoother's time goes on the walk of about ``minutes``
    (cProfile, cumulative seconds per stage; cProfile's own overhead included)."""
    import cProfile
    import pstats

    from footnav.estimators.graph import GraphSmoother

    rec = walk(minutes)
    est = GraphSmoother(compute_covariance=False, progress=False)
    est.clone().estimate(rec.with_streams([rec.primary.slice(0, 4000)]))
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    est.estimate(rec)
    prof.disable()
    total = time.perf_counter() - t0
    stats = pstats.Stats(prof).stats
    rows = ["", f"Profile of the {rec.primary.duration_s / 60:.0f}-min walk ({len(est.windows_.windows) if est.windows_ else 0} "
                f"windows, {est.iterations_} LM iterations, {total:.1f} s under cProfile, load {os.getloadavg()[0]:.1f}):", "",
            "| stage | s | share |", "|---|---|---|"]
    for label, (suffix, fn) in STAGES:
        sec = sum(v[3] for (f, _, name), v in stats.items() if name == fn and f.endswith(suffix))
        rows.append(f"| {label} | {sec:.1f} | {100 * sec / total:.0f} % |")
    return rows


def run_child(minutes: float, estimator: str, settings: dict) -> dict:
    walk_file(minutes)
    cmd = [sys.executable, __file__, "--child", str(minutes), estimator, json.dumps(settings)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        return {"minutes": minutes, "estimator": estimator, "error": (res.stderr.strip().splitlines() or ["?"])[-1],
                "returncode": res.returncode}
    return json.loads(res.stdout.strip().splitlines()[-1])


def repeated(minutes: float, estimator: str, repeats: int) -> dict:
    """:func:`run_child` ``repeats`` times: the first run's figures (the estimators
    are deterministic) with ``seconds`` the median over the runs and ``times`` all
    of them; a failed run is returned as it is."""
    runs = []
    for _ in range(repeats):
        r = run_child(minutes, estimator, {})
        if "error" in r:
            return r
        runs.append(r)
    times = [r["seconds"] for r in runs]
    cpu = [r.get("cpu_seconds", float("nan")) for r in runs]
    return {**runs[0], "seconds": float(np.median(times)), "times": times, "cpu_seconds": float(np.median(cpu)),
            "cpu_times": cpu}


def seconds(r: dict, digits: int, key: str = "seconds") -> str:
    """Median time (``key``: ``"seconds"`` wall, ``"cpu_seconds"`` the estimating
    thread's CPU), with the range of the repeats when there were several."""
    times = r.get("times" if key == "seconds" else "cpu_times", [r.get(key, float("nan"))])
    text = f"{r.get(key, float('nan')):.{digits}f}"
    return text if len(times) < 2 else f"{text} ({min(times):.{digits}f}-{max(times):.{digits}f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, nargs="*", default=[5, 30, 60, 120])
    ap.add_argument("--batch-minutes", type=float, nargs="*", default=[],
                    help="also one batch (window=off) at these lengths")
    ap.add_argument("--out", default=None, help="markdown file to write (default: print only)")
    ap.add_argument("--lm-minutes", type=float, default=None, help="also Levenberg-Marquardt variants at this length")
    ap.add_argument("--compare-minutes", type=float, nargs="*", default=[],
                    help="also windowed against one batch at these lengths (free and with lap times)")
    ap.add_argument("--profile-minutes", type=float, nargs="*", default=[],
                    help="also profile the windowed smoother (stage by stage) at these lengths")
    ap.add_argument("--converge-minutes", type=float, nargs="*", default=[],
                    help="also the windowed smoother at a tight LM tolerance at these lengths")
    ap.add_argument("--repeats", type=int, default=1, help="time every run this many times (median, range)")
    ap.add_argument("--force", action="store_true", help="overwrite --out")
    ap.add_argument("--child", nargs=3, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        m, est, settings = args.child
        print(json.dumps(one(float(m), est, json.loads(settings))))
        return
    check_output(args.out, args.force)
    if args.repeats < 1:
        raise SystemExit("bench_long_walks.py: --repeats must be at least 1")
    rows = []
    for m in args.minutes:
        g = repeated(m, "graph", args.repeats)
        e = repeated(m, "ekf", args.repeats)
        rows.append((g, e))
        print(json.dumps(g), json.dumps(e), flush=True)
    batch = []
    for m in args.batch_minutes:
        b = run_child(m, "graph", {"window": "off"})
        batch.append(b)
        print(json.dumps(b), flush=True)
    lines = ["# Long walks: graph smoother (windowed) vs EKF", "",
             f"Commit {commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
             f"{os.getloadavg()[0]:.1f} (2 cores shared), "
             f"`python benchmarks/bench_long_walks.py{''.join(' ' + a for a in sys.argv[1:])}`.",
             "Dataset: simulated `track` laps (404.6 m each), 200 Hz, 3DM-GX5-25 error model, seed 0; "
             "no constraints; compute_covariance off.", "",
             "Peak MB: largest resident set while the estimator runs (recording already in memory; "
             "process peak including the read in brackets)."
             + (f" Times: median of {args.repeats} runs, each in a fresh process (range in brackets)."
                if args.repeats > 1 else ""), "",
             "CPU s: the estimating thread's CPU time (`time.thread_time`). Close to the wall time, it says "
             "the run did not wait: a slower run then had a slower CPU (a shared host), not other work on "
             "this machine.", "",
             "| walk | samples | graph s | graph CPU s | graph peak MB | windows | LM iterations (max per window) | "
             "converged | graph loop error m | EKF s | EKF peak MB | EKF loop error m |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for g, e in rows:
        if "error" in g:
            lines.append(f"| {g['minutes']:.0f} min | | failed: {g['error']} | | | | | | | | | |")
            continue
        lines.append(f"| {g['minutes']:.1f} min | {g['samples']} | {seconds(g, 1)} | {seconds(g, 1, 'cpu_seconds')} | "
                     f"{g.get('estimate_peak_mb', float('nan')):.0f} ({g['peak_mb']:.0f}) | {g['windows']} | "
                     f"{g['iterations']} ({g['max_window_iterations'] if g['max_window_iterations'] is not None else g['iterations']}) | "
                     f"{g['converged']} | {g['loop_error_m']:.2f} | {seconds(e, 2)} | "
                     f"{e.get('estimate_peak_mb', float('nan')):.0f} ({e.get('peak_mb', float('nan')):.0f}) | "
                     f"{e.get('loop_error_m', float('nan')):.2f} |")
    ok = [g for g, _ in rows if "error" not in g]
    if len(ok) >= 2:
        n = np.log([g["samples"] for g in ok])
        s = np.log([g["seconds"] for g in ok])
        lines += ["", f"Graph time grows as n^{np.polyfit(n, s, 1)[0]:.2f} from {ok[0]['minutes']:.0f} to "
                      f"{ok[-1]['minutes']:.0f} min (least-squares slope of log time on log samples)."]
    if batch:
        lines += ["", "One batch (window='off'):", "", "| walk | s | peak MB (while estimating) | LM iterations | converged | loop error m |",
                  "|---|---|---|---|---|---|"]
        for b in batch:
            if "error" in b:
                lines.append(f"| {b['minutes']:.0f} min | failed: {b['error']} (exit {b['returncode']}) | | | | |")
            else:
                lines.append(f"| {b['minutes']:.1f} min | {b['seconds']:.1f} | {b.get('estimate_peak_mb', float('nan')):.0f} | {b['iterations']} | "
                             f"{b['converged']} | {b['loop_error_m']:.2f} |")
    for m in args.profile_minutes:
        lines += profile_stages(m)
    for m in args.converge_minutes:
        lines += converge_check(m)
    for m in args.compare_minutes:
        lines += windowed_vs_batch(m)
    if args.lm_minutes:
        lines += lm_variants(args.lm_minutes)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        write(args.out, text)


if __name__ == "__main__":
    main()
