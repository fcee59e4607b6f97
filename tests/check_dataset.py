#!/usr/bin/env python3
"""Opens a `driveby run` results folder with pyarrow (a real Parquet client, not ours) and
checks the dataset's schema (columns and types) and a few invariants.

    python3 tests/check_dataset.py DIR

Exit status 0 when every check passes; otherwise each failure is printed and it exits 1.
"""
import json
import math
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

F64, I64, STR, BOOL = pa.float64(), pa.int64(), pa.string(), pa.bool_()
LIST_I64 = pa.list_(pa.int64())

DETECTABILITY = {
    "scenario": I64, "speed_index": I64, "speed_mps": F64, "speed_kmh": F64,
    "location_index": I64, "damage_elements": LIST_I64, "damage_x_m": F64,
    "damage_level": F64, "noise_index": I64, "noise_level": F64, "noise_reference": STR,
    "realisations": I64, "null_pairs": I64, "baseline_passes": I64, "false_alarm_rate": F64,
    "threshold": F64, "detections": I64, "pod": F64, "pod_ci_low": F64, "pod_ci_high": F64,
    "di_mean": F64, "di_std": F64, "di_p05": F64, "di_p50": F64, "di_p95": F64,
    "di_min": F64, "di_max": F64, "di_noise_free": F64, "noise_free_x_m": F64,
    "noise_free_scale": F64, "localisation_tolerance_m": F64, "loc_hit_rate": F64,
    "loc_error_mean_m": F64, "method": STR, "backend": STR,
}
SUMMARY = {
    "noise_index": I64, "noise_level": F64, "noise_reference": STR, "speed_index": I64,
    "speed_kmh": F64, "location_index": I64, "damage_elements": LIST_I64, "damage_x_m": F64,
    "false_alarm_rate": F64, "threshold": F64, "d90": F64, "d90_95": F64, "backend": STR,
}
REALISATIONS = {
    "scenario": I64, "realisation": I64, "di": F64, "scale_index": I64, "scale": F64,
    "pseudo_freq_hz": F64, "sample": I64, "time_s": F64, "x_hat_m": F64, "hit": BOOL,
    "detected": BOOL,
}
SIGNALS = {
    "pass": I64, "speed_kmh": F64, "location_index": I64, "damage_level": F64, "sample": I64,
    "time_s": F64, "front_bogie_x_m": F64, "front_bogie_acc_mps2": F64, "in_window": BOOL,
}
SCALOGRAMS = {
    "speed_kmh": F64, "location_index": I64, "damage_level": F64, "noise_level": F64,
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
    for r in ds.dataset(d / "summary.parquet", format="parquet").to_table().to_pylist():
        for k in ("d90", "d90_95"):
            v = r[k]
            check(v is None or math.isnan(v) or 0.0 <= v < 1.0, f"summary: {k} = {v}")
        if not (math.isnan(r["d90"]) or math.isnan(r["d90_95"])):
            check(r["d90"] <= r["d90_95"] + 1e-12, f"summary: d90 {r['d90']} > d90/95")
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
