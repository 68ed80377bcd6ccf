#!/usr/bin/env python3
"""Expected values for every corpus WAV, from soundfile (libsndfile).

For each file under tests/data/corpus/{hound,hound/fuzz,scipy}, writes
expected/wav/<folder>__<file>.json with what
soundfile.read(path, dtype='float64', always_2d=True) returns: the shape,
the rate, the first and last 32 frames per channel, and per channel the
exactly rounded sum (math.fsum) and sum of squares. For a file soundfile
refuses, the JSON holds its error message instead ("refused").

Run from the repository root:
    pip install soundfile numpy
    python3 tests/data/corpus/expected/make_wav_expected.py
"""
import glob
import json
import math
import os

import soundfile

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.dirname(HERE)
EDGE = 32


def expected(path):
    try:
        info = soundfile.info(path)
        data, rate = soundfile.read(path, dtype="float64", always_2d=True)
    except Exception as e:  # soundfile raises LibsndfileError, RuntimeError
        return {"refused": str(e).replace(path, "<file>")}
    frames, channels = data.shape
    cols = [data[:, c].tolist() for c in range(channels)]
    return {
        "reader": f"soundfile {soundfile.__version__} ({soundfile.__libsndfile_version__})",
        "format": info.format,
        "subtype": info.subtype,
        "endian": info.endian,
        "rate_hz": rate,
        "frames": frames,
        "channels": channels,
        "first": [c[:EDGE] for c in cols],
        "last": [c[-EDGE:] if frames > EDGE else c[:] for c in cols],
        "sum": [math.fsum(c) for c in cols],
        "sum_squares": [math.fsum(v * v for v in c) for c in cols],
    }


def main():
    out = os.path.join(HERE, "wav")
    os.makedirs(out, exist_ok=True)
    paths = sorted(
        glob.glob(os.path.join(CORPUS, "hound", "*.wav"))
        + glob.glob(os.path.join(CORPUS, "hound", "fuzz", "*.wav"))
        + glob.glob(os.path.join(CORPUS, "scipy", "*.wav"))
    )
    for path in paths:
        rel = os.path.relpath(path, CORPUS)
        e = {"file": rel, **expected(path)}
        name = rel.replace(os.sep, "__") + ".json"
        with open(os.path.join(out, name), "w") as f:
            json.dump(e, f, indent=1)
            f.write("\n")
        print(rel, e.get("refused") or f"{e['frames']}x{e['channels']} {e['subtype']}")


if __name__ == "__main__":
    main()
