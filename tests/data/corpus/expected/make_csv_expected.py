#!/usr/bin/env python3
"""Expected values for the corpus CSV files, from Python's csv module.

scipy/GLB.Ts+dSST.csv (NASA GISTEMP global means, a test file of SciPy)
has a title line before its header (read as pandas' skiprows=1 would) and
`***` for months not yet measured. A row counts when its time (Year) and
every other field parse as floats, as rigscope's `fields = "all"` reads
it; the others are listed by their line number in the file without the
title line. Writes expected/csv/GLB.Ts+dSST.json with the channel names,
the rows kept, the rejected line numbers, and per column the fsum of the
values and the first and last row.

Run from the repository root:
    python3 tests/data/corpus/expected/make_csv_expected.py
"""
import csv
import json
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.dirname(HERE)


def number(text):
    try:
        return float(text)
    except ValueError:
        return None


def main():
    path = os.path.join(CORPUS, "scipy", "GLB.Ts+dSST.csv")
    with open(path, newline="") as f:
        lines = f.read().splitlines()[1:]  # skiprows=1: the title line
    rows = list(csv.reader(lines))
    header, data = rows[0], rows[1:]
    kept, rejected = [], []
    for n, row in enumerate(data, start=2):
        values = [number(v) for v in row]
        if len(row) != len(header) or any(v is None for v in values):
            rejected.append(n)
        else:
            kept.append(values)
    cols = list(zip(*kept))
    out = {
        "file": "scipy/GLB.Ts+dSST.csv",
        "reader": "python csv module, float()",
        "skip_lines": 1,
        "time": header[0],
        "channels": header[1:],
        "rows": len(kept),
        "rejected_lines": rejected,
        "time_s": [cols[0][0], cols[0][-1]],
        "sum": [math.fsum(c) for c in cols[1:]],
        "first": list(kept[0][1:]),
        "last": list(kept[-1][1:]),
    }
    os.makedirs(os.path.join(HERE, "csv"), exist_ok=True)
    with open(os.path.join(HERE, "csv", "GLB.Ts+dSST.json"), "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"{len(kept)} rows, rejected lines {rejected}")


if __name__ == "__main__":
    main()
