#!/usr/bin/env python3
"""Writes the small recordings of tests/data/recordings/ (good) and tests/data/bad_recordings/
(each breaking one rule of `driveby detect`). Plain Python 3, no dependencies, deterministic:

    python3 tests/data/recordings/make_fixtures.py

A pass: the sensor moves at 10 m/s from x = -3 m to x = 7 m (1 s), sampled at 100 Hz, over a
bridge from 0 m to 4 m (the tests use --bridge-start-m 0 --bridge-end-m 4 --margin-m 1
--grid-step-m 0.1 --scales 4:8); the acceleration is a 2 m wave plus a small pass-dependent
ripple, in m/s^2 (column acc_mps2), or in g (acc_g).
"""
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
BAD = os.path.join(HERE, "..", "bad_recordings")


def samples(k, fs=100.0, x0=-3.0, x1=7.0, v=10.0):
    n = int(round((x1 - x0) / v * fs)) + 1
    rows = []
    for i in range(n):
        t = i / fs
        x = x0 + v * t
        a = math.sin(2 * math.pi * 0.5 * x) + 0.05 * math.sin(2 * math.pi * (0.9 + 0.1 * k) * x + k)
        rows.append([t, x, a])
    return rows


def write(path, rows, header=("time_s", "x_m", "acc_mps2")):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(c if isinstance(c, str) else repr(c) for c in r) + "\n")


for k in range(1, 5):
    write(os.path.join(HERE, f"base_{k}.csv"), samples(k))

good = samples(7)
r = [list(x) for x in good]
r[36][2] = "NaN"  # data row 37
write(os.path.join(BAD, "nan.csv"), r)
r = [list(x) for x in good]
r[11][2] = "abc"  # data row 12
write(os.path.join(BAD, "text.csv"), r)
r = [list(x) for x in good]
r[49][0] = r[48][0] - 0.01  # data row 50 goes back in time
write(os.path.join(BAD, "time_backwards.csv"), r)
r = [list(x) for x in good]
r[39][1] = r[38][1] - 0.2  # data row 40 goes back along the track
write(os.path.join(BAD, "position_backwards.csv"), r)
r = [x for x in good if not (0.405 < x[0] < 0.495)]  # 90 ms lost over the bridge
write(os.path.join(BAD, "gap.csv"), r)
write(os.path.join(BAD, "short.csv"), samples(7, x1=4.5))
write(os.path.join(BAD, "low_rate.csv"), samples(7, fs=20.0))
write(
    os.path.join(BAD, "in_g.csv"),
    [[t, x, a / 9.80665] for t, x, a in good],
    header=("time_s", "x_m", "acc_g"),
)
write(
    os.path.join(BAD, "no_position.csv"),
    [[t, a] for t, x, a in good],
    header=("time_s", "acc_mps2"),
)
two = [["1"] + x for x in good] + [["2"] + x for x in samples(8, x1=4.5)]
write(os.path.join(BAD, "two_passes.csv"), two, header=("pass", "time_s", "x_m", "acc_mps2"))
