#!/usr/bin/env python3
"""Cross-check the fleet table three ways, read back by DuckDB.

A few recordings are made with `rigscope simulate` (the shipped road rig,
`rigs/quarter-car-road.toml`, on class C roads with different seeds) and
one truncated copy. Then:

* `rigscope identify --batch 'runs/*.mcap' --out fits.csv`,
* the same batch with `--out fits.parquet` (rigscope's Parquet writer),
* `examples/spark_identify.py` in Spark's local mode over the same files
  (`rigscope identify FILE --format json` on each, written by Spark),

and DuckDB reads the three tables. They must hold the same rows (one per
recording here, the truncated file's an error row in all three, each run
exiting 1 for it) and the same values: the two Parquet tables the same
column names and types; numbers equal exactly between rigscope's CSV and
its Parquet (the CSV prints the shortest text that reads back as the same
double), and to 1e-12 relative against Spark's (rigscope's `--format json`
prints them the same way; the tolerance only allows for a different fit
path, which the batch and single-file `identify` do not take here); text
the same, the CSV's empty field standing for an empty string or a null;
`error` the same text between rigscope's two tables and present in the
same rows of Spark's (its text is the single-file command's message).

Then the windowed table: `identify --batch --window-s` to CSV and to
Parquet, and the Spark job with `--window-s` (`rigscope identify FILE
--window-s S --cold-starts --format json` on each), over two of the
recordings and the truncated copy: the same rows, one per window (keyed
by file, corner and from_s), checked the same way.

Spark needs a Java runtime: without one that part is skipped, saying so,
and the CSV and rigscope's Parquet are still compared. Exits 0 when all
agree, 1 when a check fails, 2 when it could not be made.
"""

import argparse
import glob
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
RIG = os.path.join(REPO, "rigs", "quarter-car-road.toml")
JOB = os.path.join(REPO, "examples", "spark_identify.py")


def run(cmd, cwd, expect):
    t = time.monotonic()
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    took = time.monotonic() - t
    if p.returncode != expect:
        print(p.stdout[-3000:], p.stderr[-3000:], sep="\n", file=sys.stderr)
        sys.exit(f"fleet: `{' '.join(cmd[:3])} ...` exited {p.returncode}, expected {expect}")
    return took, p


def make_runs(bin_, work, n, duration_s):
    runs = os.path.join(work, "runs")
    os.makedirs(runs)
    for seed in range(1, n + 1):
        out = os.path.join(runs, f"car-{seed}.mcap")
        run([bin_, "simulate", "--rig", RIG, "--excitation",
             f"road:class=C,speed_kmh=40,seed={seed}", "--duration-s", str(duration_s),
             "--rate-hz", "1000", "--out", out], work, 0)
    with open(os.path.join(runs, "car-1.mcap"), "rb") as f:
        good = f.read()
    with open(os.path.join(runs, "truncated.mcap"), "wb") as f:
        f.write(good[: len(good) // 3])
    return sorted(os.path.relpath(p, work) for p in glob.glob(os.path.join(runs, "*.mcap")))


def table(con, sql):
    cur = con.execute(sql)
    names = [d[0] for d in cur.description]
    return names, cur.fetchall()


def schema(con, source):
    return [(r[0], r[1]) for r in con.execute(f"DESCRIBE SELECT * FROM {source}").fetchall()]


def compare(name, cols, types, a, b, float_rel, error_text):
    """Differences between two row lists keyed by (file, corner)."""
    problems = []
    at = cols.index("from_s")
    key = lambda r: (r[cols.index("file")], r[cols.index("corner")] or "",
                     -1.0 if r[at] is None else r[at])
    a, b = sorted(a, key=key), sorted(b, key=key)
    if [key(r) for r in a] != [key(r) for r in b]:
        return [f"{name}: rows differ: {[key(r) for r in a]} vs {[key(r) for r in b]}"], 0.0
    worst = 0.0
    for ra, rb in zip(a, b):
        for c, t, x, y in zip(cols, types, ra, rb):
            where = f"{name}: {key(ra)[0]} {c}"
            if t == "VARCHAR":
                x, y = x or None, y or None
                if c == "error" and not error_text:
                    x, y = x is not None, y is not None
                if x != y:
                    problems.append(f"{where}: {x!r} vs {y!r}")
            elif t == "DOUBLE" and x is not None and y is not None:
                rel = abs(x - y) / max(abs(x), abs(y), 1e-300)
                worst = max(worst, rel)
                if rel > float_rel or math.isnan(x) != math.isnan(y):
                    problems.append(f"{where}: {x!r} vs {y!r} (relative {rel:.2e})")
            elif x != y:
                problems.append(f"{where}: {x!r} vs {y!r}")
    return problems, worst


def java_found():
    home = os.environ.get("JAVA_HOME")
    return shutil.which("java") or (home and os.path.exists(os.path.join(home, "bin", "java")))


def three_ways(bin_, work, files, runs, extra, label):
    """The batch to CSV and Parquet (resumed once) and the Spark job over
    `files` in `runs/`, compared under DuckDB: the problems found."""
    import duckdb
    name = label.replace(" ", "-")
    batch = [bin_, "identify", "--batch", f"{runs}/*.mcap", "--rig", RIG, *extra, "--out"]
    t_csv, _ = run(batch + [f"{name}fits.csv"], work, 1)
    t_pq, p = run(batch + [f"{name}fits.parquet"], work, 1)
    print(f"fleet: {label}{len(files)} recordings (one truncated): batch to CSV "
          f"{t_csv:.2f} s, to Parquet {t_pq:.2f} s")
    # Resumed from the Parquet table: nothing refitted, the error still counts.
    _, p = run(batch + [f"{name}fits.parquet"], work, 1)
    if f"0 fitted (0 rows), {len(files)} already in {name}fits.parquet" not in p.stderr:
        print(p.stderr, file=sys.stderr)
        return [f"{label}a rerun on {name}fits.parquet refitted files"]
    con = duckdb.connect()
    pq = f"read_parquet('{work}/{name}fits.parquet')"
    pq_schema = schema(con, pq)
    types = {n: t for n, t in pq_schema}
    cols = [n for n, _ in pq_schema]
    csv = (f"read_csv('{work}/{name}fits.csv', header=true, auto_detect=false, "
           f"columns={{{', '.join(repr(n) + ': ' + repr(t) for n, t in pq_schema)}}})")
    _, csv_rows = table(con, f"SELECT * FROM {csv}")
    _, pq_rows = table(con, f"SELECT * FROM {pq}")
    tcols = [types[c] for c in cols]
    problems, _ = compare(f"{label}csv vs parquet", cols, tcols, csv_rows, pq_rows, 0.0, True)
    print(f"fleet: {label}rigscope CSV = rigscope Parquet: {len(pq_rows)} rows x {len(cols)} "
          f"columns ({', '.join(sorted(set(tcols)))}), numbers exactly equal: "
          f"{'yes' if not problems else 'NO'}")
    spark = os.path.join(work, f"{name}spark.parquet")
    if not java_found():
        print(f"fleet: {label}Spark skipped (no Java runtime found: java not on PATH, no JAVA_HOME)")
        return problems
    with open(os.path.join(work, f"{name}runs.txt"), "w") as f:
        f.write("# the fleet\n" + "\n".join(files) + "\n")
    t_spark, p = run([sys.executable, JOB, "--rig", RIG, "--rigscope", bin_, *extra,
                      "--list", f"{name}runs.txt", "--out", spark], work, 1)
    said = [l for l in p.stderr.splitlines() if "recording(s):" in l]
    print(f"fleet: {label}Spark local job {t_spark:.1f} s: {said[-1] if said else '?'}")
    sp = f"read_parquet('{spark}/*.parquet')"
    sp_schema = schema(con, sp)
    if sp_schema != pq_schema:
        problems.append(f"{label}schemas differ: rigscope {pq_schema} vs Spark {sp_schema}")
    _, sp_rows = table(con, f"SELECT * FROM {sp}")
    more, worst = compare(f"{label}parquet vs spark", cols, tcols, pq_rows, sp_rows, 1e-12, False)
    problems += more
    print(f"fleet: {label}rigscope Parquet = Spark Parquet: {len(sp_rows)} rows, same schema: "
          f"{'yes' if sp_schema == pq_schema else 'NO'}, largest relative difference "
          f"{worst:.1e} (limit 1e-12)")
    return problems


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", required=True, help="the rigscope binary")
    ap.add_argument("--recordings", type=int, default=4)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--window-s", type=float, default=4.0,
                    help="the windowed check's windows (0: skip it)")
    args = ap.parse_args()
    try:
        import duckdb
    except ImportError as e:
        print(f"fleet: cannot check: {e}", file=sys.stderr)
        return 2
    bin_ = os.path.abspath(args.bin)
    work = tempfile.mkdtemp(prefix="rigscope-fleet-")
    try:
        files = make_runs(bin_, work, args.recordings, args.duration_s)
        problems = three_ways(bin_, work, files, "runs", [], "")
        if args.window_s > 0:
            wruns = os.path.join(work, "wruns")
            os.makedirs(wruns)
            wfiles = [f for f in files if os.path.basename(f) in
                      ("car-1.mcap", "car-2.mcap", "truncated.mcap")]
            for f in wfiles:
                os.symlink(os.path.join(work, f), os.path.join(wruns, os.path.basename(f)))
            wfiles = [os.path.join("wruns", os.path.basename(f)) for f in wfiles]
            problems += three_ways(bin_, work, wfiles, "wruns",
                                   ["--window-s", repr(args.window_s)], "windowed ")
        for pr in problems[:40]:
            print("  " + pr)
        if problems:
            print(f"fleet: FAILED ({len(problems)} differences)")
            return 1
        print("fleet: ok")
        return 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
