"""Regenerate the malformed-input corpus: ``python tests/data/malformed/make_corpus.py``.

Each file is small and broken in one way; ``MANIFEST.json`` lists, per file, the
extra ``footnav info`` arguments and a fragment the one-line error must contain.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PREFIX = "inertial-6253.76535:"
SC_HEADER = "Time," + ",".join(
    PREFIX + c
    for c in ["scaledAccelX", "scaledAccelY", "scaledAccelZ", "scaledGyroX", "scaledGyroY", "scaledGyroZ",
              "scaledMagX", "scaledMagY", "scaledMagZ", "roll", "pitch", "yaw"]
)


def _sc_rows(n=400, rate=200.0, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    acc = np.tile([0.0, 0.0, -1.0], (n, 1)) + rng.normal(0, 0.002, (n, 3))
    gyr = rng.normal(0, 0.003, (n, 3))
    mag = np.tile([0.2, 0.0, 0.4], (n, 1))
    att = np.zeros((n, 3))
    return np.column_stack([t, acc, gyr, mag, att])


def _sc_text(rows: np.ndarray, header: str = SC_HEADER) -> str:
    return header + "\n" + "\n".join(",".join(f"{v:.9g}" for v in r) for r in rows) + "\n"


def build() -> dict:
    import h5py
    import scipy.io

    manifest = {}

    def add(name, content, args=(), expect="", binary=False):
        p = HERE / name
        if callable(content):
            content(p)
        elif binary:
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8", newline="\n")
        manifest[name] = {"args": list(args), "expect": expect}

    rows = _sc_rows()
    add("empty.csv", "", expect="unrecognised file format")
    text = _sc_text(rows)
    add("sc_truncated.csv", text[: text.rfind("\n", 0, len(text) - 1) + 40], expect="file truncated")
    add("sc_missing_gyro_column.csv",
        _sc_text(np.delete(rows, 6, axis=1), SC_HEADER.replace("," + PREFIX + "scaledGyroZ", "")),
        expect="scaledGyroZ")
    lines = text.split("\n")
    lines[101] = lines[101].replace(lines[101].split(",")[4], "abc", 1)
    add("sc_text_in_numbers.csv", "\n".join(lines), expect="line 102")
    bad = rows.copy()
    bad[57, 5] = np.nan
    add("sc_nan_sample.csv", _sc_text(bad), expect="sample 57")
    bad = rows.copy()
    bad[200, 0] = bad[150, 0]
    add("sc_backwards_time.csv", _sc_text(bad), expect="decreasing timestamp")
    bad = rows.copy()
    bad[300, 0] = bad[299, 0]
    add("sc_duplicate_time.csv", _sc_text(bad), expect="duplicate timestamp")
    add("sc_one_row.csv", _sc_text(rows[:1]), expect="only 1 data row")
    bad = rows.copy()
    bad[:, 1:4] /= 9.80665 * 1000  # pretend "g" column holds milli-... i.e. wrong scale
    add("sc_accel_wrong_scale.csv", _sc_text(bad), expect="accelerometer magnitude at rest")
    add("sc_as_xsens.csv", text, args=["--format", "xsens-mtw-txt"], expect="Acquisition frequency")
    gen = "t,ax,ay,az,gx,gy,gz\n" + "\n".join(
        f"{r[0]:.4f},{r[1]:.5f},{r[2]:.5f},{r[3]:.5f},{r[4]:.5f},{r[5]:.5f},{r[6]:.5f}" for r in rows
    ) + "\n"
    add("generic_accel_in_g.csv", gen, expect="looks like g")
    walk = _sc_rows(600)
    walk[:, 1:4] *= 9.80665
    walk[300:, 4:7] = 300.0 * np.sin(np.arange(300) / 10.0)[:, None]  # deg/s-sized swings
    gen2 = "t,ax,ay,az,gx,gy,gz\n" + "\n".join(",".join(f"{v:.6g}" for v in r[:7]) for r in walk) + "\n"
    add("generic_gyro_in_degs.csv", gen2, expect="looks like deg/s")
    add("generic_unknown_unit.csv", gen2, args=["--format", "generic-csv?units=accel=furlongs"], expect="unknown accel unit")
    xi = "Packet number,Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)\n"
    xi += "".join(f"{p},0.1,0.2,0.1,0.0,0.0,1.0\n" for p in [3, 5, 6, 8, 7, 9, 10, 12])
    add("ximu_packets_backwards.csv", xi, expect="does not increase")
    add("xsens_bad_frequency.txt", "Acquisition frequency: fast Hz\nPacketCounter\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z\n0\t0\t0\t9.8\t0\t0\t0\n",
        expect="Acquisition frequency")
    yei = "% log\n" + "".join(
        f"14/12/26 10:00:{k / 60:09.6f}, 0.00100, 0.00200,-0.00100, 0.00100 0.00200 -1.00000, 0.20000 0.01000, 0.40000\n"
        for k in range(200)
    )
    yl = yei.split("\n")
    yl[120] = "14/12/26 27:00:02.000000" + yl[120][24:]
    add("yei_bad_stamp.txt", "\n".join(yl), expect="line 121")
    yl = yei.split("\n")
    yl[150] = yl[150].replace(", 0.00200,", ",,", 1)
    add("yei_empty_field.txt", "\n".join(yl), expect="empty field")
    add("yei_truncated.txt", yei + "14/12/26 10:00:04.000000, 0.001, 0.002", expect="file truncated")
    add("not_really.mat", "this is a text file pretending to be MATLAB\n", args=["--format", "pyshoe-mat"],
        expect="not a readable MATLAB file")
    add("binary_garbage.csv", bytes(np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8)), binary=True,
        expect="unrecognised file format")
    t = np.arange(300) / 200.0
    add("pyshoe_missing_imu.mat", lambda p: scipy.io.savemat(p, {"ts": t[None, :], "gt": np.zeros((300, 3))}),
        args=["--format", "pyshoe-mat"], expect="'imu' missing")
    imu = np.column_stack([np.tile([0, 0, -9.81], (300, 1)), np.zeros((300, 3))])
    add("pyshoe_length_mismatch.mat", lambda p: scipy.io.savemat(p, {"ts": t[None, :250], "imu": imu}),
        expect="'ts' has 250 samples")
    add("openshoe_five_columns.txt", "".join("0.1,0.2,9.8,0.01,0.02\n" for _ in range(20)),
        args=["--format", "openshoe-txt"], expect="5 of 6 columns")

    def h5(p):
        with h5py.File(p, "w") as f:
            f.create_dataset("x", data=np.arange(3))

    add("foreign.h5", h5, args=["--format", "native"], expect="not a footnav recording")
    gm = "sensor,left_sensor,left_sensor,left_sensor,left_sensor,left_sensor,left_sensor\naxis,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n"
    gm = gm.replace("sensor,", ",", 1)
    gm = "," + gm[1:]
    gm += "".join(f"{k},0,0,9.81,0,0,0\n" for k in range(50))
    add("gaitmap_missing_right_foot.csv", gm, args=["--format", "gaitmap-csv"], expect="right_sensor")
    # issue 18: implausible timing/units, a field blamed on its own column, corrupt native files
    si = rows.copy()
    si[:, 1:4] *= 9.80665  # m/s², so only the defect under test is wrong
    gen_si = lambda r: "t,ax,ay,az,gx,gy,gz\n" + "\n".join(",".join(f"{v:.6g}" for v in x[:7]) for x in r) + "\n"  # noqa: E731
    ms = si.copy()
    ms[:, 0] *= 1000.0
    add("generic_time_in_ms.csv", gen_si(ms), expect="milliseconds read as seconds")
    dead = si.copy()
    dead[:, 4:7] = 0.0
    add("generic_dead_gyro.csv", gen_si(dead), expect="the gyro reads exactly 0 on every axis")
    degs = si.copy()
    degs[:, 4:7] = np.degrees(degs[:, 4:7] + [0.02, -0.01, 0.015])  # a gyro at rest, in deg/s
    add("generic_degs_at_rest.csv", gen_si(degs), expect="this looks like deg/s, not rad/s")
    lines = gen_si(si).split("\n")
    lines[42] = lines[42].rsplit(",", 1)[0] + ",12x"
    add("generic_bad_last_column.csv", "\n".join(lines), expect="line 43, column 'gz': not a number: '12x'")

    def streams_dataset(p):
        with h5py.File(p, "w") as f:
            f.attrs["format"] = "footnav-recording"
            f.attrs["version"] = 1
            f.create_dataset("streams", data=np.zeros(3))

    add("native_streams_dataset.h5", streams_dataset, expect="/streams is not a group")

    def bad_attribute(p):
        with h5py.File(p, "w") as f:
            f.attrs["format"] = "footnav-recording"
            f.attrs["version"] = 1
            g = f.create_group("streams/imu0")
            for key, val in (("t", si[:, 0]), ("accel", si[:, 1:4]), ("gyro", si[:, 4:7])):
                g.create_dataset(key, data=val)
            g.attrs["mounting"] = "sideways"

    add("native_bad_attribute.h5", bad_attribute, expect="attribute 'mounting' of stream 'imu0' is not numeric")
    (HERE / "MANIFEST.json").write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    return manifest


if __name__ == "__main__":
    m = build()
    print(f"{len(m)} malformed inputs written to {HERE}")
