"""Run a one-batch solve on a thread with a deep stack.

GTSAM's elimination and the Bayes tree it builds recurse about once per level of
the elimination tree, which on a walk's keyframe chain grows with the walk: one
batch over a 2-hour walk at 200 Hz overflows the main thread's default 8 MB stack
and the process dies with a segfault (``benchmarks/bench_long_walks.py``; the
windows of ``window="auto"`` stay far below it). A thread's stack size is set when
it is created, so the batch runs on a thread of :data:`SOLVE_STACK_BYTES` while
the calling thread waits; GTSAM holds the GIL, so nothing runs beside it.
"""

from __future__ import annotations

import contextvars
import threading

#: stack of the solving thread, bytes: address space reserved by the kernel and
#: backed by memory only as the recursion touches it, so a short walk costs nothing;
#: 1 GiB is over a hundred times what the 2-hour batch was seen to overflow.
SOLVE_STACK_BYTES = 1 << 30


def call_with_deep_stack(fn, *args, stack_bytes: int = SOLVE_STACK_BYTES, **kwargs):
    """``fn(*args, **kwargs)`` on a new thread whose stack is ``stack_bytes``; its
    return value, or the exception it raised, re-raised here. Where the platform
    cannot make such a thread, ``fn`` runs on the caller's own stack. The thread
    runs in a copy of the caller's context variables (numpy's error state is one)."""
    out: dict = {}
    context = contextvars.copy_context()  # the caller's context (numpy's error state) on the thread too

    def target():
        try:
            out["value"] = context.run(fn, *args, **kwargs)
        except BaseException as exc:  # re-raised in the caller's thread
            out["error"] = exc

    try:
        previous = threading.stack_size(int(stack_bytes))
    except (ValueError, RuntimeError):  # a platform that cannot set it: the caller's stack
        return fn(*args, **kwargs)
    try:
        worker = threading.Thread(target=target, name="footnav-graph-batch", daemon=True)
        worker.start()
    except RuntimeError:  # no thread of that size (e.g. a 32-bit address space)
        return fn(*args, **kwargs)
    finally:
        threading.stack_size(previous)
    worker.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


__all__ = ["SOLVE_STACK_BYTES", "call_with_deep_stack"]
