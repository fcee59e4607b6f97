#!/usr/bin/env python3
"""Read the chunk files of a sharded run's shard folders with DuckDB, as a user watching a
long study would, and check them independently of driveby.

    python3 tests/check_chunks.py SHARDS_DIR [--expect N]

SHARDS_DIR holds the shard folders (`SHARDS_DIR/*/chunks/*.parquet`, the layout `driveby
slurm` makes). Checks, for every chunk file: DuckDB reads it with the others as one table
(`read_parquet('SHARDS_DIR/*/chunks/*.parquet')`); its rows carry one key (configuration,
speed_index, null, start, len), the one its file name says, and number `peak` 0, 1, …; its
key-value metadata `driveby.chunk` announces as many peaks as it has rows and the same key;
and the SHA-256 of its peaks (value as f64 bits, scale index and sample as u32, all
little-endian, 16 bytes a peak), computed here with hashlib, is the header's
`payload_sha256`. No chunk is in two folders with different peaks. With `--expect N`, there
must be N distinct chunks. Prints a progress summary per (configuration, speed, kind). Exits
0 when every check passes, 1 naming the first that fails.
"""

import argparse
import hashlib
import re
import struct
import sys
from pathlib import Path

import duckdb

NAME = re.compile(r"^(?:c(\d+)-)?(null|mc)-s(\d+)-r(\d+)-n(\d+)\.parquet$")


def fail(msg):
    print(f"check_chunks: {msg}", file=sys.stderr)
    sys.exit(1)


def header(text):
    fields = dict(line.split(" ", 1) for line in text.strip().split("\n"))
    if fields.get("format") != "driveby-chunk 3":
        fail(f"unexpected header format: {fields.get('format')!r}")
    return fields


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("shards")
    ap.add_argument("--expect", type=int)
    args = ap.parse_args()
    glob = str(Path(args.shards) / "*" / "chunks" / "*.parquet")
    con = duckdb.connect()
    files = [r[0] for r in con.execute("SELECT file FROM glob(?) ORDER BY file", [glob]).fetchall()]
    if not files:
        fail(f"no chunk file matches {glob}")
    # The one query a user runs: every chunk as one table.
    progress = con.execute(
        f"""SELECT configuration, speed_index, "null", count(DISTINCT start) AS chunks,
                   count(*) AS peaks
            FROM read_parquet('{glob}') GROUP BY ALL ORDER BY ALL"""
    ).fetchall()
    seen = {}
    for f in files:
        name = Path(f).name
        m = NAME.match(name)
        if not m:
            fail(f"{f}: not a chunk file name")
        key = (int(m[1] or 0), int(m[3]), m[2] == "null", int(m[4]), int(m[5]))
        kv = con.execute(
            "SELECT decode(value) FROM parquet_kv_metadata(?) WHERE decode(key) = 'driveby.chunk'",
            [f],
        ).fetchall()
        if len(kv) != 1:
            fail(f"{f}: no driveby.chunk metadata")
        h = header(kv[0][0])
        hkey = (
            int(h["configuration"]),
            int(h["speed_index"]),
            h["null"] == "true",
            int(h["start"]),
            int(h["len"]),
        )
        if hkey != key:
            fail(f"{f}: the header's key {hkey} is not the file name's {key}")
        rows = con.execute(
            """SELECT configuration, speed_index, "null", start, len, peak, value, scale_index,
                      sample FROM read_parquet(?) ORDER BY peak""",
            [f],
        ).fetchall()
        if len(rows) != int(h["peaks"]):
            fail(f"{f}: {len(rows)} rows, the header announces {h['peaks']} peaks")
        payload = bytearray()
        for i, r in enumerate(rows):
            if tuple(r[:5]) != key:
                fail(f"{f}: row {i} has key {tuple(r[:5])}, not {key}")
            if r[5] != i:
                fail(f"{f}: row {i} numbers peak {r[5]}")
            payload += struct.pack("<dII", r[6], r[7], r[8])
        digest = hashlib.sha256(payload).hexdigest()
        if digest != h["payload_sha256"]:
            fail(f"{f}: peaks' SHA-256 {digest}, the header says {h['payload_sha256']}")
        if key in seen and seen[key][1] != digest:
            fail(f"{f}: chunk {name} also in {seen[key][0]} with different peaks")
        seen[key] = (f, digest)
    if args.expect is not None and len(seen) != args.expect:
        fail(f"{len(seen)} distinct chunks, expected {args.expect}")
    for c, s, null, chunks, peaks in progress:
        kind = "null" if null else "indicator"
        print(f"configuration {c}, speed {s}, {kind}: {chunks} chunks, {peaks} peaks")
    print(f"check_chunks: {len(files)} chunk files ({len(seen)} distinct) read by DuckDB and verified")


if __name__ == "__main__":
    main()
