#!/usr/bin/env python3
"""Round-trips `driveby export` through independent readers: every `*.mat` of OUT_MAT is read
with `scipy.io.loadmat` and every `*.csv` of OUT_CSV with Python's csv module, and each column
is compared with the Parquet table of DIR as pyarrow reads it (values, NULL <-> NaN / empty
cell, units, metadata).

    python3 tests/check_export.py DIR OUT_MAT OUT_CSV

Exit status 0 when every check passes; otherwise each failure is printed and it exits 1.
"""
import csv
import math
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import scipy.io as sio

failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)


def same_float(a, b):
    return (a is None and math.isnan(b)) or (a is not None and (a == b or (
        math.isnan(a) and math.isnan(b))))


def check_mat(parquet, mat):
    table = pq.read_table(parquet)
    m = sio.loadmat(mat, simplify_cells=True)
    data, units, meta = m["data"], m["units"], m["metadata"]
    kv = {k.decode(): v.decode() for k, v in (pq.read_metadata(parquet).metadata or {}).items()}
    for k, v in kv.items():
        key = "".join(c if c.isalnum() else "_" for c in k)
        check(meta.get(key) == v, f"{mat.name}: metadata {key} differs")
    for field in table.schema:
        name = field.name
        tag = f"{mat.name}:{name}"
        if name not in data:
            failures.append(f"{tag}: missing")
            continue
        got = np.atleast_1d(data[name])
        want = table.column(name).to_pylist()
        check(len(got) == len(want), f"{tag}: {len(got)} rows, expected {len(want)}")
        unit = (field.metadata or {}).get(b"unit", b"").decode()
        check(units.get(name) == unit, f"{tag}: unit {units.get(name)!r} != {unit!r}")
        t = field.type

        if pa.types.is_floating(t) or (pa.types.is_integer(t) and field.nullable):
            ok = all(same_float(w, float(g)) for w, g in zip(want, got))
            check(ok, f"{tag}: values differ")
        elif pa.types.is_integer(t):
            check(got.dtype == np.int64 and list(got) == want, f"{tag}: int64 values differ")
        elif pa.types.is_boolean(t):
            check([bool(g) for g in got] == want, f"{tag}: logical values differ")
        elif pa.types.is_string(t):
            check([str(g) if not isinstance(g, np.ndarray) else "" for g in got] == want,
                  f"{tag}: strings differ")
        elif pa.types.is_list(t):
            check([list(np.atleast_1d(g)) for g in got] == want, f"{tag}: lists differ")


def check_csv(parquet, path, units_csv):
    table = pq.read_table(parquet)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    check(rows[0] == table.column_names, f"{path.name}: header differs")
    body = rows[1:]
    check(len(body) == table.num_rows, f"{path.name}: {len(body)} rows")
    for j, field in enumerate(table.schema):
        want = table.column(j).to_pylist()
        cells = [r[j] for r in body]

        if pa.types.is_floating(field.type):
            ok = all((w is None and c == "") or (w is not None and float(c) == w)
                     for w, c in zip(want, cells))
        elif pa.types.is_integer(field.type):
            ok = all((w is None and c == "") or (w is not None and int(c) == w)
                     for w, c in zip(want, cells))
        elif pa.types.is_list(field.type):
            ok = all(c == ";".join(map(str, w)) for w, c in zip(want, cells))
        elif pa.types.is_boolean(field.type):
            ok = all(c == str(w).lower() for w, c in zip(want, cells))
        else:
            ok = cells == want
        check(ok, f"{path.name}:{field.name}: values differ")
        unit = (field.metadata or {}).get(b"unit", b"").decode()
        check(units_csv.get((parquet.stem, field.name)) == unit,
              f"units.csv: {parquet.stem}.{field.name}")


def main(argv):
    if len(argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    d, mats, csvs = map(Path, argv[1:])
    with open(csvs / "units.csv", newline="") as f:
        units_csv = {(r["table"], r["column"]): r["unit"] for r in csv.DictReader(f)}
    tables = sorted(d.glob("*.parquet"))
    check(tables, f"{d}: no tables")
    for p in tables:
        check_mat(p, mats / f"{p.stem}.mat")
        check_csv(p, csvs / f"{p.stem}.csv", units_csv)
    if failures:
        for f in failures:
            print(f"check_export: {f}", file=sys.stderr)
        return 1
    print(f"check_export: {len(tables)} tables round-trip through scipy.io.loadmat and csv")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
