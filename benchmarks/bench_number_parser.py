"""One number parser? footnav's numba CSV parser against ``np.loadtxt`` and pyarrow.

Issue 17 asks for one number parser, keeping the custom one only where it wins by
a measured margin. This times, best of ``--repeat`` runs each, on the numeric
block of (a) a generated SensorConnect-layout file (``--minutes`` of 200 Hz,
13 columns, ``%.9g``, the layout of ``bench_read.py``) and (b) the largest real
llio-own ``SensorConnectData_*.csv`` when the datasets are present:

* ``parse_numeric`` (footnav, serial and threaded);
* ``np.loadtxt(delimiter=",")`` (numpy's C reader);
* ``pyarrow.csv.read_csv`` (threaded and single-threaded) → float64 array;
* ``pandas.read_csv`` (C engine) for reference.

It also checks that every parser returns the same numbers bit for bit, and what
each says about a bad field (``12x``), since footnav's error must name the line
and column. Writes ``docs/results/number-parser.md`` stamped with the commit, the
machine's load and the data used. Run: ``python benchmarks/bench_number_parser.py``.
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_read import best_of, write_file  # noqa: E402

from footnav.data.datasets import dataset_dir  # noqa: E402
from footnav.data.readers._fastcsv import parse_numeric, read_bytes, split_header  # noqa: E402
from footnav.errors import DataError  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "docs" / "results" / "number-parser.md"


def parsers():
    import pandas as pd
    import pyarrow as pa
    import pyarrow.csv as pacsv

    def arrow(threads: bool):
        def run(body: bytes, ncols: int):
            tab = pacsv.read_csv(pa.BufferReader(body), read_options=pacsv.ReadOptions(
                autogenerate_column_names=True, use_threads=threads),
                convert_options=pacsv.ConvertOptions(column_types={f"f{i}": pa.float64() for i in range(ncols)}))
            return np.column_stack([c.to_numpy() for c in tab.columns])
        return run

    return {
        "footnav parse_numeric (serial)": lambda body, n: parse_numeric(body, n, parallel=False),
        "footnav parse_numeric (threaded)": lambda body, n: parse_numeric(body, n, parallel=True),
        "np.loadtxt": lambda body, n: np.loadtxt(io.BytesIO(body), delimiter=",", dtype=np.float64, ndmin=2),
        "pyarrow.csv (threaded)": arrow(True),
        "pyarrow.csv (1 thread)": arrow(False),
        "pandas.read_csv (C)": lambda body, n: pd.read_csv(io.BytesIO(body), header=None, dtype=np.float64,
                                                          engine="c").to_numpy(),
    }


def error_of(name: str, fn, n: int) -> str:
    bad = b"1,2,3\n4,12x,6\n7,8,9\n"
    try:
        fn(bad, 3)
    except DataError as exc:
        return str(exc)
    except Exception as exc:  # noqa: BLE001 - we want each library's own message
        return f"{type(exc).__name__}: {' '.join(str(exc).split())[:110]}"
    return "(no error)"


def measure(label: str, body: bytes, ncols: int, repeat: int) -> list[str]:
    rows = []
    ref = None
    mb = len(body) / 1e6
    for name, fn in parsers().items():
        wall, cpu, out = best_of(lambda: fn(body, ncols), repeat)
        if ref is None:
            ref = out
        same = out.shape == ref.shape and np.array_equal(out.view(np.uint64), ref.view(np.uint64))
        rows.append(f"| {label} | {name} | {wall * 1e3:.0f} | {mb / wall:.0f} | {mb / cpu:.0f} | "
                    f"{'yes' if same else 'NO'} |")
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "SensorConnectData_bench.csv"
        n = write_file(path, args.minutes)
        (_,), body = split_header(bytes(read_bytes(path)), 1, path)
        rows += measure(f"generated, {n} rows", bytes(body), 13, args.repeat)
    real = dataset_dir("llio-own")
    real_name = "absent"
    if real is not None:
        f = max(real.glob("SensorConnectData_*.csv"), key=lambda p: p.stat().st_size)
        real_name = f"llio-own/{f.name}"
        (header,), body = split_header(bytes(read_bytes(f)), 1, f)
        rows += measure(f"{real_name}", bytes(body), len(header.split(",")), args.repeat)
    errors = [f"| {name} | {error_of(name, fn, 3)} |" for name, fn in parsers().items()]
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip()
    import pyarrow

    text = "\n".join([
        "# Number parser: footnav's numba parser vs np.loadtxt vs pyarrow",
        "",
        f"Written by `benchmarks/bench_number_parser.py` at commit `{commit}`; numpy {np.__version__}, "
        f"pyarrow {pyarrow.__version__}; data: generated SensorConnect layout ({args.minutes:g} min at 200 Hz) "
        f"and {real_name}; best of {args.repeat}; load average {load0:.1f} before, "
        f"{os.getloadavg()[0]:.1f} after, on a shared 2-core machine (threaded times depend on idle cores).",
        "",
        "| data | parser | ms | MB/s wall | MB/s CPU | same bits as footnav |",
        "|---|---|---:|---:|---:|---|",
        *rows,
        "",
        "What each says about `4,12x,6` on line 2 (footnav's message is the one the user sees):",
        "",
        "| parser | error |",
        "|---|---|",
        *errors,
        "",
    ])
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
