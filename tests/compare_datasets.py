#!/usr/bin/env python3
"""Compare two `driveby run` results folders bit for bit.

    python3 tests/compare_datasets.py BEFORE_DIR AFTER_DIR [--rows-only] [--png-pixels] [--max-diffs N]

Every Parquet file of either folder must exist in both, with the same schema, the same number
of rows and, row by row, the same values: floats compared by their bit patterns (so NaN equals
NaN, and -0.0 differs from 0.0), lists element by element. The Parquet key-value metadata must
match too, and so must manifest.json, except for what differs between two runs of the same
study by nature: the timings (`timings_s`), the study's path, and `passes_simulated` (the effort
of the process that wrote it: a merge or a resumed run simulates fewer passes for the same
dataset). PNG plots are compared byte for byte. Exits 0 when everything matches, 1 listing the first differences otherwise.

`--rows-only` compares the Parquet rows and the plots only (not the metadata or the
manifest, which name the thread count): for two runs of one build with other settings that
must not change results, e.g. `--threads 1` against the default (.ci/run does).

`--png-pixels` compares each PNG's header and decoded image data instead of its bytes: for a
change of the PNG encoder (its deflate backend or level), which gives other bytes for the
same pixels.

Used to check that a refactor changes no result (issue 8): run each study before and after,
then compare the two folders (.ci/run does it for bowe2015 when DRIVEBY_BASELINE names the
results folder of a run before the change).
"""

import json
import math
import struct
import sys
import zlib
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

# Key-value metadata and manifest entries that legitimately differ between two runs.
IGNORED_MANIFEST_KEYS = {"timings_s", "passes_simulated"}
IGNORED_STUDY_KEYS = {"path"}


def float_bits(x):
    """The IEEE-754 bit pattern of a float (None stays None), so NaN == NaN compares equal."""
    if x is None:
        return None
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def normalise(value):
    """A value whose == is bit equality: floats become their bit patterns, lists recurse."""
    if isinstance(value, float):
        return ("f64", float_bits(value))
    if isinstance(value, list):
        return [normalise(v) for v in value]
    if isinstance(value, dict):
        return {k: normalise(v) for k, v in value.items()}
    return value


def show(value):
    if isinstance(value, float) and not math.isnan(value):
        return f"{value!r} (0x{float_bits(value):016x})"
    return repr(value)


def same_values_buffer(cb, ca):
    """Whether two null-free fixed-width arrays hold byte-identical values (bit equality)."""
    t = cb.type
    if t != ca.type or len(cb) != len(ca) or cb.null_count or ca.null_count:
        return False
    if not (pa.types.is_integer(t) or pa.types.is_floating(t)):
        return False
    width = t.bit_width // 8
    vb, va = cb.buffers()[1], ca.buffers()[1]
    start_b, start_a = cb.offset * width, ca.offset * width
    n = len(cb) * width
    return vb.to_pybytes()[start_b : start_b + n] == va.to_pybytes()[start_a : start_a + n]


def compare_parquet(name, before, after, diffs, max_diffs, rows_only=False):
    fb, fa = pq.ParquetFile(before), pq.ParquetFile(after)
    kv_b = dict(fb.metadata.metadata or {}) if not rows_only else {}
    kv_a = dict(fa.metadata.metadata or {}) if not rows_only else {}
    for key in sorted(set(kv_b) | set(kv_a)):
        if kv_b.get(key) != kv_a.get(key):
            diffs.append(
                f"{name}: metadata {key.decode()!r}: {kv_b.get(key)!r:.120} != {kv_a.get(key)!r:.120}"
            )
    tb, ta = fb.read(), fa.read()
    if rows_only:
        tb, ta = tb.replace_schema_metadata(None), ta.replace_schema_metadata(None)
    if tb.schema != ta.schema:
        diffs.append(f"{name}: schema differs:\n  before: {tb.schema}\n  after:  {ta.schema}")
        return
    if tb.num_rows != ta.num_rows:
        diffs.append(f"{name}: {tb.num_rows} rows before, {ta.num_rows} after")
    rows = min(tb.num_rows, ta.num_rows)
    for column in tb.schema.names:
        cb = tb.column(column).combine_chunks()
        ca = ta.column(column).combine_chunks()
        # Fast path: fixed-width columns whose value buffers are byte-identical.
        if same_values_buffer(cb, ca):
            continue
        vb, va = cb.to_pylist(), ca.to_pylist()
        for row in range(rows):
            if normalise(vb[row]) != normalise(va[row]):
                diffs.append(
                    f"{name}: row {row}, column {column}: {show(vb[row])} != {show(va[row])}"
                )
                if len(diffs) >= max_diffs:
                    return


def png_pixels(path):
    """A PNG's IHDR chunk and its inflated image data (the filtered scanlines)."""
    data = path.read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return data
    i, header, idat = 8, b"", b""
    while i + 8 <= len(data):
        (n,) = struct.unpack(">I", data[i : i + 4])
        kind = data[i + 4 : i + 8]
        if kind == b"IHDR":
            header = data[i + 8 : i + 8 + n]
        elif kind == b"IDAT":
            idat += data[i + 8 : i + 8 + n]
        i += 12 + n
    return header + zlib.decompress(idat)


def strip_manifest(manifest):
    m = {k: v for k, v in manifest.items() if k not in IGNORED_MANIFEST_KEYS}
    if isinstance(m.get("study"), dict):
        m["study"] = {k: v for k, v in m["study"].items() if k not in IGNORED_STUDY_KEYS}
    return m


def compare_manifest(before, after, diffs):
    mb = strip_manifest(json.loads(before.read_text()))
    ma = strip_manifest(json.loads(after.read_text()))
    for key in sorted(set(mb) | set(ma)):
        if normalise(mb.get(key)) != normalise(ma.get(key)):
            diffs.append(f"manifest.json: {key}: {mb.get(key)!r:.200} != {ma.get(key)!r:.200}")


def main(argv):
    max_diffs = 20
    args = list(argv[1:])
    rows_only = "--rows-only" in args
    if rows_only:
        args.remove("--rows-only")
    pixels = "--png-pixels" in args
    if pixels:
        args.remove("--png-pixels")
    if "--max-diffs" in args:
        i = args.index("--max-diffs")
        max_diffs = int(args[i + 1])
        del args[i : i + 2]
    if len(args) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    before, after = Path(args[0]), Path(args[1])
    diffs = []
    names_b = {p.name for p in before.iterdir() if p.is_file()}
    names_a = {p.name for p in after.iterdir() if p.is_file()}
    for missing in sorted(names_b - names_a):
        diffs.append(f"{missing}: only in {before}")
    for extra in sorted(names_a - names_b):
        diffs.append(f"{extra}: only in {after}")
    checked = 0
    for name in sorted(names_b & names_a):
        if len(diffs) >= max_diffs:
            break
        b, a = before / name, after / name
        if name.endswith(".parquet"):
            compare_parquet(name, b, a, diffs, max_diffs, rows_only)
        elif name == "manifest.json":
            if not rows_only:
                compare_manifest(b, a, diffs)
        elif pixels and name.endswith(".png"):
            if png_pixels(b) != png_pixels(a):
                diffs.append(f"{name}: pixels differ")
        elif b.read_bytes() != a.read_bytes():
            diffs.append(f"{name}: bytes differ")
        checked += 1
    if diffs:
        print(f"{before} and {after} differ:")
        for d in diffs[:max_diffs]:
            print(f"  {d}")
        return 1
    print(f"identical: {checked} files in {before} and {after}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
