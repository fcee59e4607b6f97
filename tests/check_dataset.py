#!/usr/bin/env python3
"""Opens a `driveby run` results folder with pyarrow (a real Parquet client, not ours) and
checks the dataset's schema (columns and types), that every column states its unit in its
field metadata, that "not applicable" is NULL (never NaN or -1), that every table carries the
study and its scenario keys, and a few invariants.

    python3 tests/check_dataset.py DIR

Exit status 0 when every check passes; otherwise each failure is printed and it exits 1.
"""
import json
import math
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.parquet as pq

F64, I64, STR, BOOL = pa.float64(), pa.int64(), pa.string(), pa.bool_()
LIST_I64 = pa.list_(pa.int64())

DETECTABILITY = {
    "study": STR, "scenario": I64, "speed_index": I64, "speed_mps": F64, "speed_kmh": F64,
    "location_index": I64, "damage_elements": LIST_I64, "damage_label": STR, "damage_x_m": F64,
    "damage_level": F64, "noise_index": I64, "noise_level": F64, "noise_reference": STR,
    "realisations": I64, "null_pairs": I64, "baseline_passes": I64, "false_alarm_rate": F64,
    "threshold": F64, "detections": I64, "pod": F64, "pod_ci_low": F64, "pod_ci_high": F64,
    "di_mean": F64, "di_std": F64, "di_p05": F64, "di_p50": F64, "di_p95": F64,
    "di_min": F64, "di_max": F64, "di_noise_free": F64, "noise_free_x_m": F64,
    "noise_free_scale": F64, "localisation_tolerance_m": F64, "loc_hit_rate": F64,
    "loc_error_mean_m": F64, "method": STR, "backend": STR,
}
SUMMARY = {
    "study": STR, "noise_index": I64, "noise_level": F64, "noise_reference": STR,
    "speed_index": I64, "speed_kmh": F64, "location_index": I64, "damage_elements": LIST_I64,
    "damage_label": STR, "damage_x_m": F64, "false_alarm_rate": F64, "threshold": F64,
    "d90": F64, "d90_status": STR, "d90_lower_level": F64, "d90_upper_level": F64,
    "d90_95": F64, "d90_95_status": STR, "d90_95_lower_level": F64, "d90_95_upper_level": F64,
    "backend": STR,
}
REALISATIONS = {
    "study": STR, "scenario": I64, "speed_kmh": F64, "location_index": I64,
    "damage_label": STR, "damage_x_m": F64, "damage_level": F64, "noise_level": F64,
    "realisation": I64, "di": F64, "scale_index": I64, "scale": F64,
    "pseudo_freq_hz": F64, "sample": I64, "time_s": F64, "x_hat_m": F64, "hit": BOOL,
    "detected": BOOL,
}
SIGNALS = {
    "study": STR, "pass": I64, "speed_kmh": F64, "location_index": I64, "damage_level": F64, "sample": I64,
    "time_s": F64, "front_bogie_x_m": F64, "front_bogie_acc_mps2": F64, "in_window": BOOL,
}
SCALOGRAMS = {
    "study": STR, "speed_kmh": F64, "location_index": I64, "damage_label": STR,
    "damage_level": F64, "noise_level": F64,
    "realisation": I64, "scale_index": I64, "scale": F64, "pseudo_freq_hz": F64,
    "sample": I64, "time_s": F64, "bogie_x_m": F64, "coefficient_diff": F64,
}
METADATA = ["driveby.version", "driveby.study", "driveby.study_sha256", "driveby.seed",
            "driveby.backend", "driveby.noise_reference"]

failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)


def check_schema(path, expected):
    schema = pq.read_schema(path)
    for name, typ in expected.items():
        i = schema.get_field_index(name)
        if i < 0:
            failures.append(f"{path.name}: column {name} missing")
            continue
        got = schema.field(i).type
        # The list's item field name is not part of the contract, only its type.
        same = got == typ or (pa.types.is_list(got) and pa.types.is_list(typ)
                              and got.value_type == typ.value_type)
        check(same, f"{path.name}: column {name} is {got}, expected {typ}")
    # Every column states its unit (`1` dimensionless, `none` for labels and flags).
    for field in schema:
        unit = (field.metadata or {}).get(b"unit")
        check(unit is not None and unit != b"", f"{path.name}: column {field.name} has no unit")
    # NULL, not NaN or -1, for "not applicable".
    table = pq.read_table(path)
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_floating(col.type):
            nans = pc.sum(pc.is_nan(col).cast(pa.int64())).as_py() or 0
            check(nans == 0, f"{path.name}: column {name} holds {nans} NaN (NULL expected)")
        if pa.types.is_integer(col.type):
            low = pc.min(col).as_py()
            check(low is None or low >= 0, f"{path.name}: column {name} holds {low} (a sentinel?)")
        if name in ("damage_level", "noise_level"):
            # Grid values as the study wrote them: no 0.009000000000000001.
            for v in pc.unique(col).to_pylist():
                check(v is None or v == round(v, 12), f"{path.name}: {name} {v!r} unrounded")
    check(table.num_rows == 0 or pc.count_distinct(table.column("study")).as_py() == 1,
          f"{path.name}: study column missing or mixed")
    # Parquet key-value metadata of the file (not the Arrow schema's).
    kv = pq.read_metadata(path).metadata or {}
    meta = {k.decode(): v.decode() for k, v in kv.items()}
    for key in METADATA:
        check(key in meta and meta[key] != "", f"{path.name}: metadata {key} missing")
    return meta


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    d = Path(argv[1])
    manifest = json.loads((d / "manifest.json").read_text())
    det_path = d / "detectability.parquet"
    meta = check_schema(det_path, DETECTABILITY)
    check_schema(d / "summary.parquet", SUMMARY)
    optional = {"realisations.parquet": REALISATIONS, "signals.parquet": SIGNALS,
                "scalograms.parquet": SCALOGRAMS}
    for name, schema in optional.items():
        if (d / name).exists():
            check_schema(d / name, schema)

    # The folder opens as one dataset per table (what DuckDB / Polars / Spark do with a glob).
    det = ds.dataset(det_path, format="parquet").to_table().to_pylist()
    check(len(det) == manifest["scenarios"],
          f"detectability rows {len(det)} != manifest scenarios {manifest['scenarios']}")
    check(meta.get("driveby.seed") == str(manifest["seed"]), "seed differs from the manifest")
    for r in det:
        tag = f"scenario {r['scenario']}"
        check(0.0 <= r["pod"] <= 1.0, f"{tag}: pod {r['pod']} outside [0, 1]")
        check(r["pod_ci_low"] <= r["pod"] <= r["pod_ci_high"],
              f"{tag}: interval [{r['pod_ci_low']}, {r['pod_ci_high']}] misses pod {r['pod']}")
        check(r["detections"] == round(r["pod"] * r["realisations"]), f"{tag}: pod != k/n")
        check(r["threshold"] >= 0.0, f"{tag}: negative threshold")
        check(r["di_min"] <= r["di_p05"] <= r["di_p50"] <= r["di_p95"] <= r["di_max"],
              f"{tag}: DI quantiles out of order")
        if r["noise_level"] == 0.0:
            check(r["threshold"] == 0.0, f"{tag}: noise-free threshold {r['threshold']} != 0")
            check(math.isclose(r["di_mean"], r["di_noise_free"], rel_tol=1e-12, abs_tol=0.0),
                  f"{tag}: noise-free DI {r['di_noise_free']} != mean {r['di_mean']}")
        if r["damage_level"] > 0.0:
            check(0.0 <= r["loc_hit_rate"] <= 1.0, f"{tag}: hit rate {r['loc_hit_rate']}")
        else:
            # A healthy row has no localisation: NULL.
            check(r["loc_hit_rate"] is None and r["noise_free_x_m"] is None,
                  f"{tag}: a healthy row with a localisation")
        els = r["damage_elements"]
        check(r["damage_label"] == (f"{els[0]}-{els[-1]}" if len(els) > 1 else str(els[0]))
              or "+" in r["damage_label"], f"{tag}: label {r['damage_label']} vs {els}")
    # d90 is a number only when two damaged grid levels bracket it; otherwise NULL with the
    # bound. Recomputed here from the detectability rows, independently of the engine.
    by_key = {}
    for r in det:
        key = (r["noise_index"], r["speed_index"], r["location_index"])
        by_key.setdefault(key, []).append((r["damage_level"], r["pod"]))
    for r in ds.dataset(d / "summary.parquet", format="parquet").to_table().to_pylist():
        tag = f"summary noise {r['noise_level']} speed {r['speed_kmh']} loc {r['location_index']}"
        curve = sorted(c for c in by_key[(r["noise_index"], r["speed_index"],
                                           r["location_index"])] if c[0] > 0)
        first = next((i for i, (_, p) in enumerate(curve) if p >= 0.9), None)
        if first is None:
            want = ("above_grid", None, curve[-1][0] if curve else None, None)
        elif first == 0:
            want = ("below_grid", None, None, curve[0][0])
        else:
            (d0, p0), (d1, p1) = curve[first - 1], curve[first]
            want = ("interpolated", d0 + (0.9 - p0) * (d1 - d0) / (p1 - p0), d0, d1)
        got = (r["d90_status"], r["d90"], r["d90_lower_level"], r["d90_upper_level"])
        same = got[0] == want[0] and got[2:] == want[2:] and (
            (got[1] is None and want[1] is None)
            or (got[1] is not None and want[1] is not None and math.isclose(got[1], want[1])))
        check(same, f"{tag}: d90 {got} != {want}")
        if r["d90"] is not None and r["d90_95"] is not None:
            check(r["d90"] <= r["d90_95"] + 1e-12, f"{tag}: d90 {r['d90']} > d90/95")
    # realisations.parquet carries its scenario's keys: equal to the detectability row's.
    if (d / "realisations.parquet").exists():
        rs = pq.read_table(d / "realisations.parquet").to_pylist()
        by_scn = {r["scenario"]: r for r in det}
        for r in rs[:: max(1, len(rs) // 500)]:
            s = by_scn[r["scenario"]]
            for k in ("speed_kmh", "location_index", "damage_label", "damage_level",
                      "noise_level", "study"):
                check(r[k] == s[k], f"realisation of scenario {r['scenario']}: {k} {r[k]} != {s[k]}")
    for f in manifest["files"]:
        check((d / f).exists(), f"manifest lists {f}, which is missing")
    if failures:
        for f in failures:
            print(f"check_dataset: {f}", file=sys.stderr)
        return 1
    print(f"check_dataset: {d}: {len(det)} scenarios, schema and invariants OK")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
