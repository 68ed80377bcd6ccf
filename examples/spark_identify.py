#!/usr/bin/env python3
"""Fit a fleet of recordings on a Spark cluster: the table of
`rigscope identify --batch ... --out fits.parquet`, one row per recording
and corner (and window, with `--window-s`), made by mapping
`rigscope identify FILE --rig RIG --format json` over the recordings on
Spark's workers.

    spark-submit examples/spark_identify.py --rig rigs/quarter-car-road.toml \\
        --list runs.txt --out fits.parquet
    python examples/spark_identify.py --rig rigs/quarter-car-road.toml \\
        --out fits.parquet runs/day1/a.mcap runs/day1/b.mcap   # local[*]
    python examples/spark_identify.py --rig rigs/quarter-car-road.toml \\
        --window-s 60 --out windows.parquet --list runs.txt

Recordings are paths every worker can read, or URLs: http(s):// and file://
through urllib, any other scheme (s3://, gs://, abfs://, ...) through
fsspec where the workers have it installed. `--list` is a text file with one
recording a line (blank lines and `#` comments skipped); recordings may also
be given as arguments. `rigscope` must be on the workers' PATH (or
`--rigscope PATH`). Options after `--` go to `rigscope identify` as they are
(`-- --fit bl_tm,c2_ns_per_m,k2_n_per_m,m2_kg`).

The table: rigscope's JSON carries, under `batch_table`, the rows
`identify --batch` writes for that file and their columns with their types
(string, long, double, boolean); this job writes exactly those, so its
Parquet has rigscope's column names and types (Spark writes a directory of
part files, `fits.parquet/part-*.parquet`). A recording rigscope cannot fit
is a row with its `error` (the last `error:` line rigscope printed), its
content hash (FNV-1a 64, computed here as rigscope does) and, for an MCAP
whose header is readable, its start time (`rigscope info --json`), the
other columns null; the job then exits 1 after writing the table, as the batch does. If
no recording can be fitted, the columns are unknown: the job writes nothing
and exits 1. With `--window-s S` (and `--step-s`) each recording is fitted
window by window, streamed (`rigscope identify FILE --window-s S
--cold-starts --format json`: every window from the rig's values, as the
batch fits them), and its rows are the batch's window rows, failed windows
and the windows a damaged chunk cost (an error row) included; the job
then exits 1, as the batch does.

Needs pyspark (tested with 4.1.1 on Java 17).
"""

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
import urllib.parse
import urllib.request

FNV_OFFSET = 0xCBF29CE484222325
FNV_PRIME = 0x00000100000001B3
MASK = (1 << 64) - 1


def content_hash(data):
    """rigscope's content hash: `fnv1a64:HEX:LEN` (batch.rs ContentHash)."""
    h = FNV_OFFSET
    for b in data:
        h = ((h ^ b) * FNV_PRIME) & MASK
    return f"fnv1a64:{h:016x}:{len(data)}"


def is_url(name):
    scheme = urllib.parse.urlparse(name).scheme
    return len(scheme) > 1  # not a Windows drive letter


def fetch(name):
    """The bytes of a recording given as a URL."""
    scheme = urllib.parse.urlparse(name).scheme
    if scheme in ("http", "https", "file"):
        with urllib.request.urlopen(name) as r:
            return r.read()
    import fsspec  # only for object stores

    with fsspec.open(name, "rb") as f:
        return f.read()


def last_error(stderr):
    lines = [l for l in stderr.splitlines() if l.startswith("error: ")]
    return lines[-1][len("error: "):] if lines else (stderr.strip() or "no output")


def identify_one(name, rig, rigscope, extra):
    """[("ok", columns, rows)] or [("failed", row)] for one recording."""
    local, tmp = name, None
    try:
        if is_url(name):
            data = fetch(name)
            suffix = os.path.splitext(urllib.parse.urlparse(name).path)[1]
            fd, tmp = tempfile.mkstemp(suffix=suffix or ".mcap")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            local = tmp
        cmd = [rigscope, "identify", local, "--rig", rig, "--format", "json", *extra]
        p = subprocess.run(cmd, capture_output=True, text=True)
        # A windowed fit prints its rows even when some failed (exit 1).
        table = batch_table(p.stdout) if p.returncode in (0, 1) else None
        if table is not None:
            for row in table["rows"]:
                row["file"] = name
            return [("ok", table["columns"], table["rows"])]
        why = last_error(p.stderr)
    except Exception as e:  # a worker reports, it does not stop the job
        why = f"{type(e).__name__}: {e}"
    row = {"file": name, "content_hash": None, "start_time": "", "error": why}
    try:
        with open(local, "rb") as f:
            row["content_hash"] = content_hash(f.read())
        if name.endswith(".mcap"):
            row["start_time"] = start_time(local, rigscope)
    except OSError:
        pass
    finally:
        if tmp:
            os.unlink(tmp)
    return [("failed", row)]


def batch_table(stdout):
    """The `batch_table` of rigscope's JSON, or None."""
    try:
        return json.loads(stdout)["batch_table"]
    except (ValueError, KeyError, TypeError):
        return None


def start_time(path, rigscope):
    """An MCAP's start as the batch writes it (UTC, milliseconds), from
    `rigscope info --json`, which reads the header of a cut file too."""
    p = subprocess.run([rigscope, "info", path, "--json"], capture_output=True, text=True)
    if p.returncode != 0:
        return ""
    ns = json.loads(p.stdout).get("start_time_ns")
    if ns is None:
        return ""
    secs, rest = divmod(int(ns), 10**9)
    t = datetime.datetime.fromtimestamp(secs, tz=datetime.timezone.utc)
    return t.strftime("%Y-%m-%dT%H:%M:%S") + f".{rest // 10**6:03d}Z"


def spark_type(name):
    from pyspark.sql import types as T

    return {
        "string": T.StringType(),
        "long": T.LongType(),
        "double": T.DoubleType(),
        "boolean": T.BooleanType(),
    }[name]


def typed(value, kind):
    if value is None:
        return None
    return {"string": str, "long": int, "double": float, "boolean": bool}[kind](value)


def recordings(args):
    names = list(args.recordings)
    if args.list:
        with open(args.list) as f:
            for line in f:
                line = line.strip()
                if line and not line.startswith("#"):
                    names.append(line)
    return names


def main():
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("recordings", nargs="*", help="recordings (paths or URLs)")
    ap.add_argument("--list", help="a text file of recordings, one a line")
    ap.add_argument("--rig", required=True, help="a rig file or shipped rig name")
    ap.add_argument("--out", required=True, help="the Parquet table (a directory)")
    ap.add_argument("--rigscope", default="rigscope", help="the rigscope binary")
    ap.add_argument("--window-s", type=float, help="fit each window of this many seconds")
    ap.add_argument("--step-s", type=float, help="--window-s: from one window's start to the next")
    ap.add_argument("--partitions", type=int, help="Spark tasks (default: one per recording)")
    ap.add_argument("--master", default=None, help="Spark master (default: spark-submit's, else local[*])")
    args = ap.parse_args(argv)
    if args.step_s is not None and args.window_s is None:
        sys.exit("spark_identify: --step-s needs --window-s")
    if args.window_s is not None:
        extra = ["--window-s", repr(args.window_s), "--cold-starts", *extra]
        if args.step_s is not None:
            extra = ["--step-s", repr(args.step_s), *extra]
    names = recordings(args)
    if not names:
        sys.exit("spark_identify: no recordings (give them as arguments or --list)")

    from pyspark.sql import SparkSession
    from pyspark.sql import types as T

    builder = SparkSession.builder.appName("rigscope identify")
    if args.master:
        builder = builder.master(args.master)
    elif "PYSPARK_GATEWAY_PORT" not in os.environ:  # not under spark-submit
        builder = builder.master("local[*]")
    spark = builder.getOrCreate()
    sc = spark.sparkContext
    rig, rigscope = args.rig, args.rigscope
    results = (
        sc.parallelize(names, args.partitions or len(names))
        .flatMap(lambda n: identify_one(n, rig, rigscope, extra))
        .cache()
    )
    ok = results.filter(lambda r: r[0] == "ok").take(1)
    if not ok:
        failed = results.collect()
        for _, row in failed:
            print(f"{row['file']}: FAILED: {row['error']}", file=sys.stderr)
        spark.stop()
        sys.exit(f"spark_identify: none of {len(names)} recording(s) could be fitted; nothing written")
    columns = ok[0][1]
    rig_name = ok[0][2][0]["rig"] if ok[0][2] else None
    kinds = [(c["name"], c["type"]) for c in columns]
    schema = T.StructType([T.StructField(n, spark_type(k), True) for n, k in kinds])

    def rows_of(result):
        if result[0] == "ok":
            got = result[2]
        else:
            got = [dict(result[1], rig=rig_name, corner="", samples=0)]
        return [tuple(typed(r.get(n), k) for n, k in kinds) for r in got]

    table = spark.createDataFrame(results.flatMap(rows_of), schema)
    table.write.mode("overwrite").parquet(args.out)
    failed = results.filter(lambda r: r[0] == "failed").map(lambda r: r[1]).collect()
    fitted = results.filter(lambda r: r[0] == "ok").map(lambda r: len(r[2])).collect()
    # Rows with an error (failed windows) fail the job too, as the batch.
    bad_rows = (
        results.filter(lambda r: r[0] == "ok")
        .flatMap(lambda r: [(row["file"], row["from_s"], row["error"]) for row in r[2] if row.get("error")])
        .collect()
    )
    spark.stop()
    print(
        f"{len(names)} recording(s): {len(fitted)} fitted ({sum(fitted)} rows), "
        f"{len(failed)} failed; wrote {args.out}",
        file=sys.stderr,
    )
    for row in failed:
        print(f"{row['file']}: FAILED: {row['error']}", file=sys.stderr)
    for file, from_s, why in bad_rows:
        print(f"{file} from {from_s} s: FAILED: {why}", file=sys.stderr)
    sys.exit(1 if failed or bad_rows else 0)


if __name__ == "__main__":
    main()
