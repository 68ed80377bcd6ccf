#!/usr/bin/env python3
"""Cross-check `rigscope convert` against the established readers on the
public third-party files in tests/data/corpus/ (PROVENANCE.md there).

Three kinds, each compared value for value and timestamp for timestamp:

* dbc  (peer: cantools): every corpus DBC that cantools loads (strict, else
  `strict=False`, which is recorded) gets a candump -l log of deterministic
  frames written by python-can's `CanutilsLogWriter`: seeded random payloads,
  each multiplexor cycled through the values the DBC uses, at least
  --frames frames per file (every message at least twice as often as it has
  multiplexor values). A rig maps every signal (`signals = "all"`, or one
  explicit `[[channel]] dbc_signal = "Message.Signal"` table per signal with
  --dbc-channels explicit; `auto` asks the binary once whether it takes
  `signals = "all"`). `rigscope convert LOG --rig RIG --out x.mcap`, then
  `rigscope convert x.mcap --out x.csv` (time_ns,channel,value), against
  `Message.decode(data, decode_choices=False)` per frame (allow_truncated
  only where the strict call refuses, recorded): the same signals per frame,
  the same values (integers exactly, i.e. rigscope's f64 is the integer
  correctly rounded; floats to rel 1e-9), the same times. A DBC cantools
  refuses must be refused by rigscope too, with a message naming the file
  and a line.
* logs (peer: python-can): every ASC/BLF/TRC file (and candump .log and
  python-can CSV logs) under the corpus, read with `can.LogReader`; a DBC
  made with cantools holds one message per (id, extended) seen whose
  signals are the payload bytes (b0..b63, 8 bits, little endian), so the
  decoded values ARE the payload. Converted by extension, and once more
  renamed to .txt (content detection); compared frame for frame: count per
  id, payload bytes, times (one constant offset per file allowed: these
  formats store times relative to a start time; the remaining deviation
  must stay within --time-tol-ns because python-can keeps float seconds).
  Remote and error frames carry no signals: counted, not compared.
* wav  (peer: soundfile / libsndfile): every corpus WAV, one `[[channel]]`
  per WAV channel (`wav_channel`, `full_scale = 1.0`), against
  `soundfile.read(path, dtype='float64', always_2d=True)`: |diff| <= 1e-9,
  frame i at i/rate (to 1 ns). A file soundfile refuses must make rigscope
  exit non-zero naming the format.

It prints a summary per kind (files and values agreeing) and every
disagreement (file, what, rigscope's value, the peer's), and exits 1 when a
disagreement is not listed in KNOWN_DIFFERENCES below, 2 when the check
itself could not run (missing package, no binary), else 0.

    .ci/crosscheck                       # venv with the pinned peers, then this
    python3 .ci/corpus_crosscheck.py --bin target/release/rigscope [--kinds dbc,wav]
"""

import csv
import argparse
import fnmatch
import glob
import json
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import zlib
from collections import defaultdict

EXIT_DISAGREE = 1
EXIT_ERROR = 2

try:
    import can
    import cantools
    import numpy as np
    import soundfile
except ImportError as e:  # pragma: no cover - the venv of .ci/crosscheck has them
    print(f"corpus_crosscheck: missing package: {e}", file=sys.stderr)
    sys.exit(EXIT_ERROR)

# ---------------------------------------------------------------------------
# Known differences: (kind, file glob relative to the corpus, class, reason).
# A disagreement whose kind, file and class match an entry is reported but
# does not fail the check. Every entry says why the difference is accepted;
# an entry that no longer matches anything is listed as stale at the end
# (not a failure: the difference was fixed). Classes are the short words in
# brackets in the disagreement lines.
# ---------------------------------------------------------------------------
KNOWN_DIFFERENCES = [
    # Issue 10: "Add J1939 where the DBC declares it: match the PGN, ...
    # and record the source address". rigscope adds a channel
    # `Message.source_address` to every J1939 message; cantools decodes no
    # such signal. The value itself is checked against the frame id.
    ("dbc", "*", "j1939-source-address",
     "rigscope records the J1939 source address as its own channel; cantools has no such signal"),
    # cantools names signals and messages by their `SystemSignalLongSymbol`
    # / `SystemMessageLongSymbol` attributes (names over 32 characters);
    # rigscope names channels by the DBC's own short names. The values are
    # compared and agree.
    ("dbc", "*", "name",
     "rigscope names channels by the DBC's short names, cantools by the long-name attributes"),
    # Never silent (issue 10): a log from which no sample decodes exits 1.
    # These python-can test logs hold only remote or error frames, or
    # "standard" frames with 27-bit ids that rigscope rejects (never
    # truncates) and counts; python-can reads the frames as they are.
    ("logs", "python-can/test_CanErrorFrames.asc", "refused",
     "only error frames: no samples, so rigscope exits 1 (never silent)"),
    ("logs", "python-can/test_CanRemoteMessage.asc", "refused",
     "only remote frames: no samples, so rigscope exits 1 (never silent)"),
    ("logs", "python-can/test_CanFdRemoteMessage.asc", "refused",
     "only a remote frame: no samples, so rigscope exits 1 (never silent)"),
    ("logs", "python-can/test_CanErrorFrameExt.blf", "refused",
     "only error frames: no samples, so rigscope exits 1 (never silent)"),
    ("logs", "python-can/test_Can*Message*.blf", "refused",
     "standard frames with 27-bit ids (0x4444444) or FD objects claiming over 64 data bytes, rejected and counted: nothing decodes, exit 1"),
    # The DBC puts Signal1 past its message's declared length; cantools
    # loads it non-strict. rigscope decodes the signals that fit (none
    # here), counts the broken one per frame and, with no samples, exits 1
    # naming the signal (`Message1.Signal1: 300 frames too short`).
    ("dbc", "cantools/dbc/bad_message_length.dbc", "refused",
     "its only signal runs past the frame: counted per frame, no samples, exit 1 naming the signal"),
    # Malformed headers (a cut fmt chunk, no data chunk, 0 bits per sample):
    # there is no format to name; rigscope names the file and the defect.
    ("wav", "hound/fuzz/*", "refusal-message",
     "a malformed header has no format to name; the message names the file and the defect"),
    ("wav", "scipy/test-44100Hz-le-1ch-4bytes-*.wav", "refusal-message",
     "no data chunk: the message names the file and where it ends"),
]

CLASS_HELP = {
    "value": "a signal's value differs",
    "missing": "the peer has a value rigscope does not",
    "extra": "rigscope has a value the peer does not",
    "time": "a frame's time differs",
    "refused": "rigscope refused a file the peer reads",
    "refused-named": "rigscope refused a file the peer reads, naming its format",
    "refusal-message": "both refuse, but rigscope's message lacks the file/line/format",
    "accepted": "rigscope accepted a file the peer refuses",
    "count": "frame or sample counts differ",
    "payload": "payload bytes differ",
    "duplicate": "rigscope gave a value twice for one frame",
    "name": "a channel named otherwise than cantools names the signal",
    "csv": "rigscope's long CSV has a row of more than three fields",
    "j1939-source-address": "rigscope's source-address channel of a J1939 message",
}

# The rig boilerplate rigscope needs on main (model and harvester tables);
# harmless where they are optional.
RIG_MODEL = """\
[model]
layout = "quarter-car"
drive = "direct"
m1_kg = 3.99
m2_kg = 1.59
k1_n_per_m = 9188.0
k2_n_per_m = 8666.0
c1_ns_per_m = 12.0
c2_ns_per_m = 50.0

[harvester]
bl_tm = 2.8
coil_resistance_ohm = 10.0
coil_inductance_h = 0.00415
load_resistance_ohm = 10.0
"""

T0_US = 1_700_000_000_000_000  # first frame time of generated logs, microseconds
STEP_US = 1000  # one frame a millisecond: every frame has its own time
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
FILE_LINE = re.compile(r"(line \d+|:\d+(:\d+)?\b)")


def q(s):
    """A TOML basic string."""
    return json.dumps(str(s), ensure_ascii=False)


class Report:
    """Disagreements and per-kind tallies."""

    def __init__(self, max_print):
        self.max_print = max_print
        self.items = []  # (kind, file, cls, what, rigscope, peer)
        self.tally = defaultdict(lambda: defaultdict(int))
        self.notes = defaultdict(list)
        self.used_known = set()

    def disagree(self, kind, file, cls, what, rig, peer):
        self.items.append((kind, file, cls, what, str(rig), str(peer)))

    def known(self, kind, file, cls):
        for i, (k, pattern, c, _reason) in enumerate(KNOWN_DIFFERENCES):
            if k == kind and c == cls and fnmatch.fnmatch(file, pattern):
                self.used_known.add(i)
                return KNOWN_DIFFERENCES[i][3]
        return None

    def print(self):
        unexplained = 0
        by_file = defaultdict(list)
        for it in self.items:
            by_file[(it[0], it[1])].append(it)
        print()
        print("== disagreements (file: [class] what: rigscope | peer)")
        if not by_file:
            print("none")
        for (kind, file), its in sorted(by_file.items()):
            classes = defaultdict(int)
            for it in its:
                classes[it[2]] += 1
            reasons = {c: self.known(kind, file, c) for c in classes}
            new = sum(n for c, n in classes.items() if reasons[c] is None)
            unexplained += new
            summary = ", ".join(f"{n} {c}" for c, n in sorted(classes.items()))
            print(f"{kind} {file}: {summary}")
            for c, r in sorted(reasons.items()):
                if r is not None:
                    print(f"    known ({c}): {r}")
            for it in its[: self.max_print]:
                print(f"    [{it[2]}] {it[3]}: {it[4]} | {it[5]}")
            if len(its) > self.max_print:
                print(f"    ... {len(its) - self.max_print} more")
        stale = [k for i, k in enumerate(KNOWN_DIFFERENCES)
                 if i not in self.used_known and k[0] in self.kinds]
        if stale:
            print()
            print("== known differences that did not occur (stale entries, or not run)")
            for k, pattern, c, reason in stale:
                print(f"    {k} {pattern} [{c}]: {reason}")
        return unexplained


def run(cmd, timeout=600):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def first_lines(text, n=3):
    lines = [l for l in text.strip().splitlines() if l.strip()]
    return " / ".join(lines[:n])[:400]


def convert_to_rows(binary, src, rig, work, stem, extra=()):
    """`convert src --rig rig --out stem.mcap`, then to CSV. Returns
    (ok, stderr, rows) with rows a list of (time_ns, channel, value)."""
    mcap = os.path.join(work, stem + ".mcap")
    csv_path = os.path.join(work, stem + ".csv")
    for p in (mcap, csv_path):
        if os.path.exists(p):
            os.remove(p)
    cmd = [binary, "convert", src, "--out", mcap] + (["--rig", rig] if rig else []) + list(extra)
    rc, _out, err = run(cmd)
    if rc != 0:
        return False, err, []
    rc, _out, err2 = run([binary, "convert", mcap, "--out", csv_path])
    if rc != 0:
        return False, "mcap -> csv: " + err2, []
    rows = []
    with open(csv_path, encoding="utf-8") as f:
        header = f.readline().strip()
        if header != "time_ns,channel,value":
            return False, f"unexpected CSV header {header!r}", []
        bad = None
        # rigscope quotes a field that holds a comma (RFC 4180), as
        # multiplexed group names (`MUX=0,3-5`) do: read it as a CSV reader.
        for fields in csv.reader(f):
            if len(fields) != 3 and bad is None:
                bad = ",".join(fields)
            t, ch, v = fields[0], ",".join(fields[1:-1]), fields[-1]
            rows.append((int(t), ch.rsplit("/", 1)[-1], float(v)))
    if bad is not None:
        # Parsed here as time, channel, value all the same, but a CSV
        # reader would not: reported by the caller.
        err = f"{CSV_COMMAS}: {bad[:120]}\n" + err
    return True, err, rows


CSV_COMMAS = "unquoted comma in a long-CSV channel name"


def csv_check(kind, rel, err, rep):
    """One [csv] disagreement per file whose long CSV has more than three
    fields in a row (a channel or group name with a comma, not quoted)."""
    if err.startswith(CSV_COMMAS):
        rep.disagree(kind, rel, "csv", "MCAP -> CSV row", err.split("\n", 1)[0][len(CSV_COMMAS) + 2:],
                     "3 fields: time_ns,channel,value")


def same_value(rig, peer):
    """(agree, exact-as-integer)."""
    if isinstance(peer, bool):
        peer = int(peer)
    if isinstance(peer, int):
        return rig == float(peer)
    peer = float(peer)
    if math.isnan(peer) or math.isnan(rig):
        return math.isnan(peer) and math.isnan(rig)
    if math.isinf(peer) or math.isinf(rig):
        return peer == rig
    return math.isclose(rig, peer, rel_tol=1e-9, abs_tol=1e-12)


# ---------------------------------------------------------------------------
# DBC
# ---------------------------------------------------------------------------

def set_bits(data, start, length, byte_order, raw):
    """Writes `raw` into a signal's bits, DBC conventions (Intel runs up from
    its LSB start bit; Motorola starts at its MSB and saws down a byte, then
    on to the next byte's bit 7)."""
    if byte_order == "little_endian":
        positions = [start + i for i in range(length)]  # LSB first
        bits = [(raw >> i) & 1 for i in range(length)]
    else:
        positions, pos = [], start
        for _ in range(length):
            positions.append(pos)
            pos = pos + 15 if pos % 8 == 0 else pos - 1
        bits = [(raw >> (length - 1 - i)) & 1 for i in range(length)]  # MSB first
    for pos, bit in zip(positions, bits):
        byte, b = divmod(pos, 8)
        if byte >= len(data):
            continue
        data[byte] = (data[byte] & ~(1 << b)) | (bit << b)


def mux_plan(msg):
    """[(multiplexor signal, [ids the DBC uses])], outer multiplexors first."""
    plan = []
    for sig in msg.signals:
        if not sig.is_multiplexer:
            continue
        ids = sorted({i for s in msg.signals if s.multiplexer_signal == sig.name
                      for i in (s.multiplexer_ids or [])})
        if ids:
            plan.append((sig, ids))
    plan.sort(key=lambda p: p[0].multiplexer_signal is not None)
    return plan


def frame_length(msg):
    n = msg.length
    if n > 8 or msg.is_fd:
        n = next(L for L in FD_LENGTHS if L >= n)
    return n


def peer_decode(msg, data):
    """cantools' decode: ({signal: value}, how). Where
    cantools cannot unpack the message as a whole (overlapping signals, a
    signal past the message's length: files it loads only with
    strict=False), each signal is decoded alone by cantools (a message of
    the same length holding that signal only); a signal that does not
    decode alone has no value (rigscope must count it, not invent one)."""
    try:
        return msg.decode(data, decode_choices=False), "strict"
    except Exception:
        pass
    try:
        return msg.decode(data, decode_choices=False, allow_truncated=True), "truncated"
    except Exception:
        pass
    out = {}
    for sig in msg.signals:  # multiplexors come before what they select
        if sig.multiplexer_signal is not None:
            mux = out.get(sig.multiplexer_signal)
            if mux is None or mux not in (sig.multiplexer_ids or []):
                continue
        alone = cantools.database.can.Message(
            frame_id=msg.frame_id, name=msg.name, length=msg.length, strict=False,
            is_extended_frame=msg.is_extended_frame,
            signals=[cantools.database.can.Signal(sig.name, sig.start, sig.length, sig.byte_order,
                                                  sig.is_signed, conversion=sig.conversion)])
        try:
            out.update(alone.decode(data, decode_choices=False))
        except Exception:
            continue
    return out, "per-signal"  # {} when no signal decodes alone


def dbc_frames(db, path, nframes, seed):
    """[(time_ns, msg, data, expected or None, how)] in time order."""
    msgs = [m for m in db.messages if m.signals and not m.is_container]
    if not msgs:
        return []
    per = {}
    for m in msgs:
        combos = 1
        for _sig, ids in mux_plan(m):
            combos = max(combos, len(ids))
        per[m.name] = max(2 * combos, -(-nframes // len(msgs)))
    rng = random.Random(seed ^ zlib.crc32(os.path.basename(path).encode()))
    schedule = []
    k = 0
    while any(per.values()):
        for m in msgs:
            if per[m.name]:
                schedule.append((m, k))
                per[m.name] -= 1
        k += 1
    out = []
    for i, (m, k) in enumerate(schedule):
        n = frame_length(m)
        for attempt in range(8):
            data = bytearray(rng.getrandbits(8) for _ in range(n))
            for j, (sig, ids) in enumerate(mux_plan(m)):
                set_bits(data, sig.start, sig.length, sig.byte_order, ids[(k + j + attempt) % len(ids)])
            expected, how = peer_decode(m, bytes(data))
            if expected is not None:
                break
        t_ns = (T0_US + i * STEP_US) * 1000
        out.append((t_ns, m, bytes(data), expected, how))
    return out


def write_candump(frames, log):
    with can.CanutilsLogWriter(log, channel="vcan0") as w:
        for t_ns, m, data, _exp, _how in frames:
            w.on_message_received(can.Message(
                timestamp=t_ns / 1e9, arbitration_id=m.frame_id,
                is_extended_id=m.is_extended_frame or m.frame_id > 0x7FF,
                is_fd=len(data) > 8 or bool(m.is_fd), data=data, check=False))
    # The log keeps microseconds: the times rigscope must give back.
    times = []
    with open(log, encoding="ascii") as f:
        for line in f:
            s, frac = line[1:line.index(")")].split(".")
            times.append(int(s) * 1_000_000_000 + int(frac.ljust(9, "0")))
    return times


def rig_text(name, source, channels):
    parts = [f"name = {q(name)}", 'description = "corpus cross-check"', "", RIG_MODEL, source]
    parts += channels
    return "\n".join(parts) + "\n"


def dbc_source(log, dbc, fmt, all_signals, source_name="can"):
    lines = ["[[source]]", f"name = {q(source_name)}", 'kind = "file"', f"path = {q(log)}"]
    if fmt:
        lines.append(f"format = {q(fmt)}")
    lines += [f"dbc = {q(dbc)}", 'pacing = "max"']
    if all_signals:
        lines.append('signals = "all"')
    return "\n".join(lines) + "\n"


def can_source(dbc, all_signals, source_name="can"):
    lines = ["[[source]]", f"name = {q(source_name)}", 'kind = "can"', 'interface = "can0"', f"dbc = {q(dbc)}"]
    if all_signals:
        lines.append('signals = "all"')
    return "\n".join(lines) + "\n"


def explicit_channels(signal_names, units, aliases=None):
    """One [[channel]] per signal, named as cantools names it, mapped to
    the name the DBC file gives it (`aliases`, where the two differ)."""
    out = []
    for full in signal_names:
        out.append("[[channel]]\n"
                   f"name = {q(full)}\nquantity = \"signal\"\nunit = {q(units.get(full, ''))}\n"
                   f"dbc_signal = {q((aliases or {}).get(full, full))}\n")
    return out


def regex_signals(path):
    """Message.Signal names of a DBC cantools cannot load (for its rig)."""
    names, msg = [], None
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            m = re.match(r"\s*BO_\s+\d+\s+(\w+)\s*:", line)
            if m:
                msg = m.group(1)
                continue
            s = re.match(r"\s*SG_\s+(\w+)", line)
            if s and msg:
                names.append(f"{msg}.{s.group(1)}")
    return list(dict.fromkeys(names))


def short_names(path, db):
    """{cantools "Message.Signal": the file's own "Message.Signal"}: they
    differ where the DBC gives `SystemMessageLongSymbol` /
    `SystemSignalLongSymbol` attributes, which cantools applies."""
    with open(path, encoding="utf-8", errors="replace") as f:
        text = f.read()
    msg_short = {int(i) & 0x1FFFFFFF: n for i, n in re.findall(r"(?m)^\s*BO_\s+(\d+)\s+(\w+)\s*:", text)}
    sig_short = {(int(i) & 0x1FFFFFFF, long): short for i, short, long in re.findall(
        r'BA_\s+"SystemSignalLongSymbol"\s+SG_\s+(\d+)\s+(\w+)\s+"([^"]*)"', text)}
    out = {}
    for m in db.messages:
        short_msg = msg_short.get(m.frame_id, m.name)
        for s in m.signals:
            out[f"{m.name}.{s.name}"] = f"{short_msg}.{sig_short.get((m.frame_id, s.name), s.name)}"
    return out


def probe_signals_all(binary, work):
    """Does this build take `signals = "all"`? One tiny DBC and log."""
    dbc = os.path.join(work, "probe.dbc")
    log = os.path.join(work, "probe.log")
    with open(dbc, "w") as f:
        f.write('VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_:\n\nBO_ 291 Probe: 8 Vector__XXX\n'
                ' SG_ Sig : 0|8@1+ (1,0) [0|0] "" Vector__XXX\n')
    with open(log, "w") as f:
        f.write("(1700000000.000000) vcan0 123#0102030405060708\n")
    rig = os.path.join(work, "probe.toml")
    with open(rig, "w") as f:
        f.write(rig_text("probe", dbc_source(log, dbc, "candump", True), []))
    ok, err, rows = convert_to_rows(binary, log, rig, work, "probe")
    return ok and rows == [(1_700_000_000_000_000_000, "Probe.Sig", 1.0)], err


def check_dbc(path, rel, args, rep, work):
    tally = rep.tally["dbc"]
    tally["files"] += 1
    mode = "strict"
    try:
        db = cantools.database.load_file(path)
    except Exception:
        try:
            db = cantools.database.load_file(path, strict=False)
            mode = "non-strict"
        except Exception as e:
            db, mode, peer_err = None, "refused", f"{type(e).__name__}: {e}"
    stem = re.sub(r"\W", "_", rel)
    log = os.path.join(work, stem + ".log")
    rig = os.path.join(work, stem + ".toml")
    if db is None:
        # cantools refuses: rigscope must refuse too, naming the file and a line.
        names = regex_signals(path)
        with open(log, "w") as f:
            f.write("(1700000000.000000) vcan0 123#0102030405060708\n")
        chans = [] if args.signals_all else explicit_channels(names, {})
        with open(rig, "w") as f:
            f.write(rig_text(stem, dbc_source(log, path, "candump", args.signals_all), chans))
        ok, err, rows = convert_to_rows(args.bin, log, rig, work, stem)
        tally["peer refuses"] += 1
        if ok:
            rep.disagree("dbc", rel, "accepted", "DBC cantools refuses", f"exit 0, {len(rows)} values",
                         first_lines(peer_err, 1))
        elif os.path.basename(path) in err and FILE_LINE.search(err):
            tally["files agreeing"] += 1
            tally["both refuse"] += 1
        else:
            rep.disagree("dbc", rel, "refusal-message", "refused without naming file and line",
                         first_lines(err), first_lines(peer_err, 1))
        return
    tally[f"cantools {mode}"] += 1
    frames = dbc_frames(db, path, args.frames, args.seed)
    if not frames:
        tally["no signals (skipped)"] += 1
        rep.notes["dbc"].append(f"{rel}: no signals to decode")
        return
    times = write_candump(frames, log)
    if times != [f[0] for f in frames]:
        raise RuntimeError(f"{rel}: python-can wrote other times than asked")
    names, units = signal_names(db)
    aliases = {k: v for k, v in short_names(path, db).items() if k != v}
    chans = [] if args.signals_all else explicit_channels(names, units, aliases)
    with open(rig, "w") as f:
        f.write(rig_text(stem, dbc_source(log, path, "candump", args.signals_all), chans))
    ok, err, rows = convert_to_rows(args.bin, log, rig, work, stem)
    if not ok:
        tally["rigscope refuses"] += 1
        names = "names" if os.path.basename(path) in err and FILE_LINE.search(err) else "does not name"
        rep.disagree("dbc", rel, "refused", f"convert (the message {names} the file and a line)",
                     first_lines(err), f"cantools loads ({mode})")
        return
    csv_check("dbc", rel, err, rep)
    compare_dbc(frames, rows, rel, rep, aliases)


def compare_dbc(frames, rows, rel, rep, aliases):
    """frames: [(time_ns, message, data, cantools' values or None, how)];
    rows: rigscope's (time_ns, "Message.Signal", value). Frames are matched
    by (time, message): a real log may hold several frames at one time."""
    tally = rep.tally["dbc"]
    # A channel named by the DBC's short name where cantools uses the long
    # one: one [name] disagreement per signal, then compared by value.
    long_of = {v: k for k, v in aliases.items()}
    named = set()
    got = defaultdict(dict)
    for t, ch, v in rows:
        if ch in long_of and ch not in named:
            named.add(ch)
            rep.disagree("dbc", rel, "name", "channel name (the DBC's long-name attribute)", ch, long_of[ch])
        ch = long_of.get(ch, ch)
        key = (t, ch.split(".", 1)[0])
        if ch in got[key]:
            rep.disagree("dbc", rel, "duplicate", f"t={t} {ch}", v, got[key][ch])
        got[key][ch] = v
    file_ok = True
    wanted = set()
    for t, m, data, expected, how in frames:
        key = (t, m.name)
        if key in wanted:
            tally["frames of one message at one time (skipped)"] += 1
            continue
        wanted.add(key)
        tally["frames"] += 1
        if expected is None:
            tally["frames cantools cannot decode (skipped)"] += 1
            continue
        if how != "strict":
            tally[f"frames decoded {how} by cantools"] += 1
        have = got.get(key, {})
        frame_ok = True
        for sig, pv in expected.items():
            full = f"{m.name}.{sig}"
            tally["values"] += 1
            if full not in have:
                rep.disagree("dbc", rel, "missing", f"t={t} {m.frame_id:#x} {full} (data {data.hex()})",
                             "-", pv)
                frame_ok = False
            elif not same_value(have[full], pv):
                rep.disagree("dbc", rel, "value", f"t={t} {full} (data {data.hex()})", have[full], pv)
                frame_ok = False
            else:
                tally["values agreeing"] += 1
        for full, v in have.items():
            sig = full.split(".", 1)[-1]
            if sig in expected:
                continue
            if sig == "source_address" and not any(s.name == sig for s in m.signals):
                # rigscope's own channel on a J1939 message (issue 10): the
                # id's low byte (the frames carry the DBC's id).
                if v != float(m.frame_id & 0xFF):
                    rep.disagree("dbc", rel, "value", f"t={t} {full} (id {m.frame_id:#x})", v,
                                 m.frame_id & 0xFF)
                    frame_ok = False
                    continue
                rep.disagree("dbc", rel, "j1939-source-address", f"t={t} {full} (id {m.frame_id:#x})",
                             v, "-")
                tally["J1939 source-address values (not in the DBC)"] += 1
                continue
            rep.disagree("dbc", rel, "extra", f"t={t} {full} (data {data.hex()})", v, "-")
            frame_ok = False
        tally["frames agreeing"] += frame_ok
        file_ok &= frame_ok
    for key in sorted(set(got) - wanted)[:50]:
        rep.disagree("dbc", rel, "extra", f"rows of {key[1]} at t={key[0]}, no frame then", len(got[key]), "-")
        file_ok = False
    tally["files agreeing"] += file_ok


def real_logs(corpus):
    """(log, dbc) pairs of folders holding a DBC beside candump logs (a
    real vehicle's bus with its author's DBC)."""
    pairs = []
    for d in sorted(glob.glob(os.path.join(corpus, "*", ""))):
        dbcs = sorted(glob.glob(os.path.join(d, "*.dbc")))
        logs = sorted(glob.glob(os.path.join(d, "*.log")))
        if len(dbcs) == 1:
            pairs += [(log, dbcs[0]) for log in logs]
    return pairs


def check_real_log(log, dbc, rel, args, rep, work):
    """A real candump log with its DBC: python-can reads the frames,
    cantools decodes each (`db.decode_message(id, data)`), rigscope converts
    the log with a rig mapping every signal."""
    tally = rep.tally["dbc"]
    tally["real logs"] += 1
    try:
        db = cantools.database.load_file(dbc)
    except Exception:
        db = cantools.database.load_file(dbc, strict=False)
    frames = []
    for msg in can.LogReader(log):
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        try:
            m = db.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            tally["real-log frames of ids not in the DBC"] += 1
            continue
        if msg.is_extended_id != m.is_extended_frame:
            tally["real-log frames whose extended flag differs from the DBC's"] += 1
        try:
            expected = db.decode_message(msg.arbitration_id, bytes(msg.data), decode_choices=False)
            how = "strict"
        except Exception:
            expected, how = peer_decode(m, bytes(msg.data))
        frames.append((round(msg.timestamp * 1e6) * 1000, m, bytes(msg.data), expected, how))
    stem = re.sub(r"\W", "_", rel)
    rig = os.path.join(work, stem + ".toml")
    names, units = signal_names(db)
    aliases = {k: v for k, v in short_names(dbc, db).items() if k != v}
    chans = [] if args.signals_all else explicit_channels(names, units, aliases)
    with open(rig, "w") as f:
        f.write(rig_text(stem, dbc_source(log, dbc, "candump", args.signals_all), chans))
    ok, err, rows = convert_to_rows(args.bin, log, rig, work, stem)
    if not ok:
        rep.disagree("dbc", rel, "refused", "convert", first_lines(err), f"python-can reads {len(frames)} frames")
        return
    csv_check("dbc", rel, err, rep)
    compare_dbc(frames, rows, rel, rep, aliases)


def signal_names(db):
    units, names = {}, []
    for m in db.messages:
        for s in m.signals:
            full = f"{m.name}.{s.name}"
            if full not in units:
                names.append(full)
                units[full] = s.unit or ""
    return names, units


# ---------------------------------------------------------------------------
# CAN logs
# ---------------------------------------------------------------------------

LOG_FORMATS = {".asc": "asc", ".blf": "blf", ".trc": "trc", ".log": "candump", ".csv": "python-can-csv"}


def log_files(corpus):
    out = []
    for p in sorted(glob.glob(os.path.join(corpus, "**", "*"), recursive=True)):
        ext = os.path.splitext(p)[1].lower()
        if ext not in LOG_FORMATS or not os.path.isfile(p):
            continue
        if ext == ".csv":
            with open(p, errors="replace") as f:
                if not f.readline().startswith("timestamp,arbitration_id"):
                    continue
        out.append(p)
    return out


def asc_relative(path):
    with open(path, errors="replace") as f:
        head = "".join(f.readline() for _ in range(5))
    return re.search(r"(?im)^\s*base\s+\w+\s+timestamps\s+relative", head) is not None


def key_name(arb, ext):
    return f"F{arb:08X}x" if ext else f"F{arb:03X}s"


def check_log(path, rel, args, rep, work):
    tally = rep.tally["logs"]
    tally["files"] += 1
    ext = os.path.splitext(path)[1].lower()
    fmt = LOG_FORMATS[ext]
    try:
        msgs = list(can.LogReader(path))
    except Exception as e:
        tally["python-can refuses"] += 1
        rep.notes["logs"].append(f"{rel}: python-can refuses ({type(e).__name__}: {e}); not compared")
        return
    if ext == ".asc" and asc_relative(path):
        # `timestamps relative`: each time is the delta to the event before
        # (Vector's meaning, and rigscope's); python-can 4.6.1 returns the
        # deltas as they are, so the peer's times are their running sum.
        total = 0.0
        for m in msgs:
            total += m.timestamp
            m.timestamp = total
        rep.notes["logs"].append(f"{rel}: `timestamps relative`: python-can's deltas summed")
    data_frames = [m for m in msgs if not m.is_error_frame and not m.is_remote_frame]
    tally["remote/error frames (not compared)"] += len(msgs) - len(data_frames)
    # python-can's synthetic BLF files hold "standard" frames with 27-bit
    # ids: no DBC can name them (cantools refuses to write one), so they
    # are not compared.
    impossible = [m for m in data_frames if not m.is_extended_id and m.arbitration_id > 0x7FF]
    if impossible:
        tally["frames with a standard id above 0x7FF (not compared)"] += len(impossible)
        rep.notes["logs"].append(f"{rel}: {len(impossible)} standard frames with ids above 0x7FF "
                                 f"(e.g. {impossible[0].arbitration_id:#x}) not compared")
        data_frames = [m for m in data_frames if m not in impossible]
    lengths = {}
    for m in data_frames:
        k = (m.arbitration_id, bool(m.is_extended_id))
        lengths[k] = max(lengths.get(k, 0), len(m.data))
    dbmsgs = []
    for (arb, ext_id), n in sorted(lengths.items()):
        sigs = [cantools.database.can.Signal(f"b{i}", 8 * i, 8) for i in range(max(n, 1))]
        dbmsgs.append(cantools.database.can.Message(
            frame_id=arb, name=key_name(arb, ext_id), length=max(n, 1), signals=sigs,
            is_extended_frame=ext_id, is_fd=n > 8, strict=False))
    stem = re.sub(r"\W", "_", rel)
    dbc = os.path.join(work, stem + ".dbc")
    with open(dbc, "w") as f:
        f.write(cantools.database.can.Database(dbmsgs, strict=False).as_dbc_string())
    names = [f"{m.name}.{s.name}" for m in dbmsgs for s in m.signals]
    chans = [] if args.signals_all else explicit_channels(names, {})
    txt = os.path.join(work, stem + ".txt")
    shutil.copyfile(path, txt)
    runs = [("by extension", path, fmt), ("renamed .txt", txt, None)]
    agreeing = 0
    for label, src, f in runs:
        rig = os.path.join(work, f"{stem}_{label[:2]}.toml")
        with open(rig, "w") as fh:
            fh.write(rig_text(stem, dbc_source(src, dbc, f, args.signals_all, "log"), chans))
        ok, err, rows = convert_to_rows(args.bin, src, rig, work, f"{stem}_{label[:2]}")
        if not ok and f is None and re.search(r"\.toml:\d+:\d+: .*format", err):
            # This build's rig files want a `format` for a .txt path: the
            # rig names the DBC on a CAN source instead, and `convert` alone
            # must recognise the log.
            tally["renamed .txt runs with the DBC on a CAN source (rig refused a path without format)"] += 1
            with open(rig, "w") as fh:
                fh.write(rig_text(stem, can_source(dbc, args.signals_all), chans))
            ok, err, rows = convert_to_rows(args.bin, src, rig, work, f"{stem}_{label[:2]}")
        what = f"{label}"
        tally[f"runs ({label})"] += 1
        if not ok:
            rep.disagree("logs", rel, "refused", what, first_lines(err), f"python-can reads {len(msgs)} frames")
            continue
        if compare_log(data_frames, rows, rel, label, args, rep):
            tally[f"runs agreeing ({label})"] += 1
            agreeing += 1
    tally["files agreeing"] += agreeing == len(runs)
    tally["frames"] += len(data_frames)


def compare_log(peer, rows, rel, label, args, rep):
    tally = rep.tally["logs"]
    frames = defaultdict(dict)  # (t, message) -> {b_i: value}
    for t, ch, v in rows:
        msg, _, sig = ch.partition(".")
        frames[(t, msg)][sig] = v
    rig_by_key = defaultdict(list)
    for (t, msg), sigs in frames.items():
        rig_by_key[msg].append((t, sigs))
    for v in rig_by_key.values():
        v.sort(key=lambda x: x[0])
    peer_by_key = defaultdict(list)
    for m in peer:
        peer_by_key[key_name(m.arbitration_id, bool(m.is_extended_id))].append(
            (round(m.timestamp * 1e9), bytes(m.data)))
    ok = True
    if not frames or not peer:
        if len(peer) != len(frames):
            rep.disagree("logs", rel, "count", f"{label}: data frames", len(frames), len(peer))
        return not peer and not frames
    # The one constant offset: the median over the frames paired per id
    # (robust to a missing frame; python-can's float seconds are off by up
    # to a few hundred ns, so the deviation is checked against a tolerance).
    diffs = sorted(rt - pt for key in peer_by_key
                   for (pt, _), (rt, _) in zip(peer_by_key[key], rig_by_key.get(key, [])))
    offset = diffs[len(diffs) // 2] if diffs else 0
    max_dev = 0
    for key in sorted(set(peer_by_key) | set(rig_by_key)):
        p, r = peer_by_key.get(key, []), rig_by_key.get(key, [])
        if len(p) != len(r):
            rep.disagree("logs", rel, "count", f"{label}: frames of {key}", len(r), len(p))
            ok = False
        for (pt, pdata), (rt, sigs) in zip(p, r):
            dev = rt - pt - offset
            max_dev = max(max_dev, abs(dev))
            if abs(dev) > args.time_tol_ns:
                rep.disagree("logs", rel, "time", f"{label}: {key} frame at peer t={pt} ns (offset {offset})",
                             rt, pt + offset)
                ok = False
            rdata = [sigs.get(f"b{i}") for i in range(len(pdata))]
            extra = sorted(s for s in sigs if not (s.startswith("b") and int(s[1:]) < len(pdata)))
            if rdata != [float(b) for b in pdata] or extra:
                shown = "".join("--" if v is None else f"{int(v):02x}" for v in rdata)
                rep.disagree("logs", rel, "payload", f"{label}: {key} at t={pt}",
                             shown + (f" +{','.join(extra)}" if extra else ""), pdata.hex())
                ok = False
            else:
                tally["frames agreeing"] += 1
                tally["values agreeing"] += len(pdata)
            tally["values"] += len(pdata)  # payload bytes, counted per run
    rep.notes["logs"].append(f"{rel} ({label}): time offset {offset} ns, max deviation {max_dev} ns")
    return ok


# ---------------------------------------------------------------------------
# WAV
# ---------------------------------------------------------------------------

WAVE_TAGS = {1: "pcm", 3: "float", 6: "a-law", 7: "u-law", 0xFFFE: "extensible"}
FORMAT_NAMES = {
    "rf64": r"rf64",
    "rifx": r"rifx|big[- ]endian",
    "u-law": r"[uµ]-?law|mu-?law|g\.?711",
    "a-law": r"a-?law|g\.?711",
}


def wav_header(path):
    """The container tag, format tag (the subformat's for EXTENSIBLE), bits
    per sample and block alignment, as far as the header can be read."""
    with open(path, "rb") as f:
        head = f.read(4096)
    info = {"tag": head[:4].decode("latin-1")}
    endian = "big" if info["tag"] == "RIFX" else "little"
    pos = 12
    while pos + 8 <= len(head):
        cid, size = head[pos:pos + 4], int.from_bytes(head[pos + 4:pos + 8], endian)
        if cid == b"fmt " and pos + 8 + size > os.path.getsize(path):
            break  # a fmt chunk cut short: there is no format to name
        if cid == b"fmt " and pos + 24 <= len(head):
            body = head[pos + 8:pos + 8 + size]
            tag = int.from_bytes(body[0:2], endian)
            if tag == 0xFFFE and len(body) >= 26:
                tag = int.from_bytes(body[24:26], endian)
            info.update(fmt=WAVE_TAGS.get(tag, f"format tag {tag:#x}"),
                        bits=int.from_bytes(body[14:16], endian),
                        align=int.from_bytes(body[12:14], endian),
                        channels=int.from_bytes(body[2:4], endian))
            break
        pos += 8 + size + (size & 1)
    return info


def format_pattern(info):
    """What a message must say to name this file's format: the container
    (RF64, RIFX), the encoding (u-law, A-law, an unknown format tag) or an
    odd sample width; None for an ordinary PCM/float layout."""
    if info["tag"] in ("RF64", "RIFX"):
        return FORMAT_NAMES[info["tag"].lower()]
    fmt = info.get("fmt")
    if fmt in FORMAT_NAMES:
        return FORMAT_NAMES[fmt]
    if fmt is not None and fmt.startswith("format tag"):
        return re.escape(fmt.split()[-1]) + r"|format tag|wave format"
    bits = info.get("bits")
    if bits is not None and (bits % 8 or (fmt == "pcm" and bits > 32)):
        return rf"\b{bits}[- ]?bits?\b"
    return None


def names_format(err, info, path):
    """Does the message name the format (the file's own name, which often
    does, does not count)?"""
    err = err.replace(path, "<file>").replace(os.path.basename(path), "<file>")
    pattern = format_pattern(info)
    return bool(re.search(pattern or r"\bwav\b", err, re.IGNORECASE))


def check_wav(path, rel, args, rep, work):
    tally = rep.tally["wav"]
    tally["files"] += 1
    try:
        data, rate = soundfile.read(path, dtype="float64", always_2d=True)
        peer_err = None
    except Exception as e:
        data, rate, peer_err = None, None, f"{type(e).__name__}: {e}"
    nch = data.shape[1] if data is not None else 1
    stem = re.sub(r"\W", "_", rel)
    rig = os.path.join(work, stem + ".toml")
    chans = [f"[[channel]]\nname = \"ch{i}\"\nquantity = \"signal\"\nunit = \"1\"\n"
             f"wav_channel = {i}\nfull_scale = 1.0\n" for i in range(nch)]
    with open(rig, "w") as f:
        f.write(rig_text(stem, "", chans))
    ok, err, rows = convert_to_rows(args.bin, path, rig, work, stem)
    if peer_err is not None:
        tally["soundfile refuses"] += 1
        if ok and rows:
            rep.disagree("wav", rel, "accepted", "WAV soundfile refuses", f"exit 0, {len(rows)} values",
                         first_lines(peer_err, 1))
        elif ok:
            rep.disagree("wav", rel, "accepted", "WAV soundfile refuses", "exit 0, no values",
                         first_lines(peer_err, 1))
        elif names_format(err, wav_header(path), path):
            tally["files agreeing"] += 1
            tally["both refuse"] += 1
        else:
            rep.disagree("wav", rel, "refusal-message", "refused without naming the format",
                         first_lines(err), first_lines(peer_err, 1))
        return
    if not ok:
        info = wav_header(path)
        cls = "refused-named" if format_pattern(info) and names_format(err, info, path) else "refused"
        rep.disagree("wav", rel, cls, "convert", first_lines(err),
                     f"soundfile reads {data.shape[0]} frames x {nch} at {rate} Hz")
        tally["rigscope refuses"] += 1
        return
    got = defaultdict(dict)
    for t, ch, v in rows:
        got[ch][t] = v
    file_ok = True
    max_dt = 0
    frames = data.shape[0]
    for c in range(nch):
        series = got.get(f"ch{c}", {})
        times = sorted(series)
        if len(times) != frames:
            rep.disagree("wav", rel, "count", f"frames of channel {c}", len(times), frames)
            file_ok = False
        bad = 0
        for i, t in enumerate(times[:frames]):
            want_t = i * 1_000_000_000 / rate
            max_dt = max(max_dt, abs(t - want_t))
            v, pv = series[t], float(data[i, c])
            tally["values"] += 1
            if abs(t - want_t) > 1.0:
                rep.disagree("wav", rel, "time", f"channel {c} frame {i}", t, want_t)
                file_ok = False
            if not abs(v - pv) <= 1e-9:
                bad += 1
                if bad <= 5:
                    rep.disagree("wav", rel, "value", f"channel {c} frame {i}", repr(v), repr(pv))
                file_ok = False
            else:
                tally["values agreeing"] += 1
        if bad > 5:
            rep.disagree("wav", rel, "value", f"channel {c}: {bad - 5} more frames differ", "", "")
    rep.notes["wav"].append(f"{rel}: {frames} frames x {nch} at {rate} Hz, max time deviation {max_dt:.3g} ns")
    tally["files agreeing"] += file_ok


# ---------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", required=True, help="the rigscope release binary")
    ap.add_argument("--corpus", default=os.path.join(os.path.dirname(__file__), "..", "tests", "data", "corpus"))
    ap.add_argument("--kinds", default="dbc,logs,wav")
    ap.add_argument("--only", default="", help="only files whose corpus path contains this")
    ap.add_argument("--dbc-channels", choices=["auto", "all", "explicit"], default="auto",
                    help='rig channels from `signals = "all"` or explicit [[channel]] tables '
                         '(auto: "all" when this build takes it)')
    ap.add_argument("--frames", type=int, default=300, help="least frames per DBC file")
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--time-tol-ns", type=int, default=1000,
                    help="CAN logs: deviation from the constant offset allowed (python-can keeps float seconds)")
    ap.add_argument("--max-print", type=int, default=12, help="disagreement lines shown per file")
    ap.add_argument("--keep", help="keep the generated logs, rigs and CSVs in this directory")
    args = ap.parse_args()
    args.bin = os.path.abspath(args.bin)
    corpus = os.path.abspath(args.corpus)
    if not os.access(args.bin, os.X_OK):
        print(f"corpus_crosscheck: no binary at {args.bin}", file=sys.stderr)
        return EXIT_ERROR
    work = os.path.abspath(args.keep) if args.keep else tempfile.mkdtemp(prefix="rigscope-corpus-")
    os.makedirs(work, exist_ok=True)
    rep = Report(args.max_print)
    kinds = args.kinds.split(",")
    rep.kinds = kinds
    version = run([args.bin, "--version"])[1].strip()
    print(f"corpus cross-check: {version} ({args.bin}); cantools {cantools.__version__}, "
          f"python-can {can.__version__}, soundfile {soundfile.__version__} "
          f"(libsndfile {soundfile.__libsndfile_version__}), numpy {np.__version__}")
    try:
        if "dbc" in kinds or "logs" in kinds:
            if args.dbc_channels == "auto":
                args.signals_all, why = probe_signals_all(args.bin, work)
                print('DBC channels: signals = "all"' if args.signals_all else
                      f'DBC channels: explicit [[channel]] tables (signals = "all" refused: {first_lines(why, 1)})')
            else:
                args.signals_all = args.dbc_channels == "all"
        def rel(p):
            return os.path.relpath(p, corpus)
        if "dbc" in kinds:
            paths = sorted(glob.glob(os.path.join(corpus, "cantools", "dbc", "*"))
                           + glob.glob(os.path.join(corpus, "opendbc", "*.dbc")))
            for p in paths:
                if p.lower().endswith(".dbc") and args.only in rel(p):
                    check_dbc(p, rel(p), args, rep, work)
            for log, dbc in real_logs(corpus):
                if args.only in rel(log):
                    check_real_log(log, dbc, rel(log), args, rep, work)
        if "logs" in kinds:
            for p in log_files(corpus):
                if args.only in rel(p):
                    check_log(p, rel(p), args, rep, work)
        if "wav" in kinds:
            for p in sorted(glob.glob(os.path.join(corpus, "**", "*.wav"), recursive=True)):
                if args.only in rel(p):
                    check_wav(p, rel(p), args, rep, work)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print()
    print("== summary (per kind)")
    for kind in kinds:
        t = rep.tally[kind]
        if not t:
            continue
        print(f"{kind}: {t['files agreeing']} of {t['files']} files agree, "
              f"{t['values agreeing']} of {t['values']} values agree")
        print("    " + ", ".join(f"{k} {v}" for k, v in t.items()))
        for n in rep.notes[kind]:
            print(f"    {n}")
    unexplained = rep.print()
    print()
    known = len(rep.items) - unexplained
    print(f"corpus cross-check: {len(rep.items)} disagreements, {known} of them known, {unexplained} unexplained")
    return EXIT_DISAGREE if unexplained else 0


if __name__ == "__main__":
    sys.exit(main())
