"""The one-batch solve's deep-stack thread (footnav.estimators.graph.deep_stack)."""

import subprocess
import sys
import textwrap

import pytest

from footnav.estimators.graph.deep_stack import call_with_deep_stack


def test_returns_the_value_and_reraises_the_error_of_the_call():
    import threading

    assert call_with_deep_stack(lambda a, b=0: a + b, 2, b=3) == 5
    assert call_with_deep_stack(threading.current_thread).name == "footnav-graph-batch"

    def fail():
        raise ValueError("bad walk")

    with pytest.raises(ValueError, match="bad walk"):
        call_with_deep_stack(fail)


def test_the_thread_keeps_the_callers_numpy_error_state():
    """The CLI quiets numpy's overflow warnings with np.errstate, a context variable
    a bare thread would not inherit."""
    import numpy as np

    with np.errstate(over="raise"):
        with pytest.raises(FloatingPointError):
            call_with_deep_stack(lambda: np.float64(1e308) * 10)
    with np.errstate(over="ignore"):
        assert np.isinf(call_with_deep_stack(lambda: np.float64(1e308) * 10))


#: a Levenberg-Marquardt solve of a Pose2 chain of N poses: GTSAM's elimination and
#: Bayes tree recurse along the chain (100 000 poses overflow an 8 MB stack)
CHAIN = textwrap.dedent("""
    import sys, gtsam
    from footnav.estimators.graph.deep_stack import call_with_deep_stack
    n, where = int(sys.argv[1]), sys.argv[2]
    def solve():
        g, v = gtsam.NonlinearFactorGraph(), gtsam.Values()
        noise = gtsam.noiseModel.Isotropic.Sigma(3, 0.1)
        g.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(), noise))
        for i in range(n):
            g.add(gtsam.BetweenFactorPose2(i, i + 1, gtsam.Pose2(1.0, 0.0, 0.01), noise))
        for i in range(n + 1):
            v.insert(i, gtsam.Pose2(float(i), 0.1, 0.0))
        p = gtsam.LevenbergMarquardtParams()
        p.setMaxIterations(2)
        return gtsam.LevenbergMarquardtOptimizer(g, v, p).optimize().size()
    print(solve() if where == "main" else call_with_deep_stack(solve))
""")


@pytest.mark.slow
def test_a_chain_that_overflows_the_main_stack_solves_on_the_deep_stack_thread():
    def run(where):
        # a fresh interpreter with the default 8 MB stack (a segfault must not take pytest with it)
        return subprocess.run([sys.executable, "-c", CHAIN, "100000", where], capture_output=True, text=True,
                              timeout=600)

    main = run("main")
    if main.returncode == 0:
        pytest.skip("this machine's main-thread stack is deep enough for the chain; nothing to show")
    assert main.returncode < 0  # killed by a signal (SIGSEGV), not a Python error
    deep = run("thread")
    assert deep.returncode == 0, deep.stderr[-300:]
    assert deep.stdout.split()[-1] == "100001"


def test_runs_on_the_callers_stack_where_no_such_thread_can_be_made(monkeypatch):
    import threading

    def refuse(size=None):
        raise ValueError("size not valid")

    monkeypatch.setattr(threading, "stack_size", refuse)
    assert call_with_deep_stack(threading.current_thread) is threading.main_thread()
