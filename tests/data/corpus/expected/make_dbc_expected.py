#!/usr/bin/env python3
"""Expected decodes of the corpus DBC files, made with cantools.

For every DBC under tests/data/corpus/cantools/dbc and tests/data/corpus/opendbc
this writes tests/data/corpus/expected/dbc/<dir>__<name>.json: whether cantools
loads it (strict=False: overlapping signals are allowed, as rigscope allows
them), and for a set of frames per message (deterministic pseudo-random
payloads; multiplexor values cycled through the values cantools' signal tree
declares; one frame one byte short) the dict of
`Message.decode(data, decode_choices=False, allow_truncated=...)`, keyed
"Message.Signal". J1939 messages (cantools protocol 'j1939', or the network's
ProtocolType "J1939", extended ids only) get a random priority, source
address and (PDU1) destination, are decoded as the last message with that
PGN, and carry "<Message>.source_address". A frame cantools refuses records
its error instead. The text is read as rigscope reads it: UTF-8, else
Windows-1252. Run from the repository root:

    pip install cantools==45.1.0
    python3 tests/data/corpus/expected/make_dbc_expected.py
"""
import glob
import json
import math
import os
import random
import zlib

import cantools

ROOT = os.path.join(os.path.dirname(__file__), '..')
OUT = os.path.join(os.path.dirname(__file__), 'dbc')
RANDOM_FRAMES = 2
MAX_MUX_FRAMES = 12


def read_text(path):
    raw = open(path, 'rb').read()
    if raw.startswith(b'\xef\xbb\xbf'):
        raw = raw[3:]
    try:
        return raw.decode('utf-8'), 'utf-8'
    except UnicodeDecodeError:
        # cp1252 with the five undefined bytes as the C1 controls (WHATWG).
        return ''.join(bytes([b]).decode('cp1252') if b not in (0x81, 0x8D, 0x8F, 0x90, 0x9D)
                       else chr(b) for b in raw), 'cp1252'


def set_bits(data, sig, raw):
    """Writes `raw` into the signal's bits (DBC numbering)."""
    n = sig.length
    raw &= (1 << n) - 1
    if sig.byte_order == 'little_endian':
        for i in range(n):
            bit = sig.start + i
            if bit // 8 >= len(data):
                return
            if raw >> i & 1:
                data[bit // 8] |= 1 << (bit % 8)
            else:
                data[bit // 8] &= ~(1 << (bit % 8)) & 0xFF
    else:
        msb = 8 * (sig.start // 8) + (7 - sig.start % 8)
        for i in range(n):
            k = msb + i
            if k // 8 >= len(data):
                return
            v = raw >> (n - 1 - i) & 1
            mask = 1 << (7 - k % 8)
            data[k // 8] = (data[k // 8] | mask) if v else (data[k // 8] & ~mask & 0xFF)


def mux_pairs(tree):
    """How many (multiplexor, value) choices a signal tree has."""
    n = 0
    for node in tree:
        if isinstance(node, dict):
            for children in node.values():
                for sub in children.values():
                    n += 1 + mux_pairs(sub)
    return n


def mux_path(tree, k):
    """The k-th complete choice of values: every multiplexor the choice
    reaches gets a value, cycling with k."""
    path = []
    for node in tree:
        if isinstance(node, dict):
            for mux, children in node.items():
                values = sorted(children)
                value = values[k % len(values)]
                path.append((mux, value))
                path.extend(mux_path(children[value], k // len(values) + k))
    return path


def force(msg, data, path):
    for mux, value in path:
        sig = msg.get_signal_by_name(mux)
        if sig.conversion.is_float:
            continue
        scale, offset = sig.conversion.scale, sig.conversion.offset
        raw = (value - offset) / scale if scale else value
        if raw != int(raw):
            continue
        raw = int(raw)
        if raw < 0:
            raw += 1 << sig.length
        set_bits(data, sig, raw)


def jsonable(v):
    if isinstance(v, float) and (math.isnan(v) or math.isinf(v)):
        return repr(v)
    if isinstance(v, (int, float)):
        return v
    return float(v)


def protocol_is_j1939(db):
    attrs = db.dbc.attributes if db.dbc else {}
    if 'ProtocolType' in attrs:
        return str(attrs['ProtocolType'].value).upper() == 'J1939'
    defs = db.dbc.attribute_definitions if db.dbc else {}
    if 'ProtocolType' in defs:
        return str(defs['ProtocolType'].default_value).upper() == 'J1939'
    return False


def pgn(frame_id):
    pf = (frame_id >> 16) & 0xFF
    high = (frame_id >> 16) & 0x3FF
    return (high << 8) | ((frame_id >> 8) & 0xFF) if pf >= 240 else high << 8


def frames_for(db, msg, net_j1939, rng):
    j1939 = msg.is_extended_frame and (msg.protocol == 'j1939' or net_j1939)
    count = max(RANDOM_FRAMES, min(mux_pairs(msg.signal_tree), MAX_MUX_FRAMES))
    out = []
    for k in range(count + 1):
        data = bytearray(rng.getrandbits(8) for _ in range(msg.length))
        force(msg, data, mux_path(msg.signal_tree, k))
        short = k == count
        if short:
            if msg.length == 0:
                break
            data = data[:-1]
        frame_id = msg.frame_id
        if j1939:
            frame_id = (frame_id & ~(0x7 << 26) & ~0xFF) | rng.randrange(8) << 26 | rng.randrange(256)
            if (frame_id >> 16) & 0xFF < 240:
                frame_id = (frame_id & ~0xFF00) | rng.randrange(256) << 8
        out.append((frame_id, bytes(data), short, j1939))
    return out


def decode(db, frame_id, extended, data, short, j1939, by_pgn):
    if j1939:
        msg = by_pgn[pgn(frame_id)]
    else:
        msg = db.get_message_by_frame_id(frame_id, force_extended_id=extended)
    decoded = msg.decode(data, decode_choices=False, allow_truncated=short)
    signals = {f'{msg.name}.{k}': jsonable(v) for k, v in decoded.items()}
    if j1939:
        signals[f'{msg.name}.source_address'] = frame_id & 0xFF
    return signals


def one(path):
    rel = os.path.relpath(path, ROOT)
    text, encoding = read_text(path)
    result = {'file': rel, 'encoding': encoding, 'cantools_error': None, 'frames': []}
    try:
        db = cantools.database.load_string(text, database_format='dbc', strict=False)
    except Exception as e:  # noqa: BLE001 - any refusal is recorded
        result['cantools_error'] = str(e)
        return result
    net_j1939 = protocol_is_j1939(db)
    by_pgn = {}
    for msg in db.messages:
        if msg.is_extended_frame and (msg.protocol == 'j1939' or net_j1939):
            by_pgn[pgn(msg.frame_id)] = msg
    for msg in db.messages:
        rng = random.Random(zlib.crc32(f'{rel}/{msg.name}'.encode()))
        for frame_id, data, short, j1939 in frames_for(db, msg, net_j1939, rng):
            frame = {'id': frame_id, 'extended': msg.is_extended_frame, 'data': data.hex()}
            try:
                frame['signals'] = decode(db, frame_id, msg.is_extended_frame, data, short, j1939, by_pgn)
            except Exception as e:  # noqa: BLE001
                frame['error'] = str(e)
            result['frames'].append(frame)
    return result


def main():
    os.makedirs(OUT, exist_ok=True)
    files = sorted(glob.glob(os.path.join(ROOT, 'cantools/dbc/*'))
                   + glob.glob(os.path.join(ROOT, 'opendbc/*.dbc')))
    for path in files:
        if not path.lower().endswith('.dbc'):
            continue
        result = one(path)
        name = os.path.relpath(path, ROOT).replace('/', '__').rsplit('.', 1)[0] + '.json'
        with open(os.path.join(OUT, name), 'w') as f:
            f.write('{"file": %s, "encoding": %s, "cantools_error": %s, "frames": [\n' % (
                json.dumps(result['file']), json.dumps(result['encoding']),
                json.dumps(result['cantools_error'])))
            f.write(',\n'.join(json.dumps(fr, sort_keys=True) for fr in result['frames']))
            f.write('\n]}\n')
        n_err = sum('error' in fr for fr in result['frames'])
        print(f"{name}: {len(result['frames'])} frames, {n_err} refused"
              + (f", cantools: {result['cantools_error'][:60]}" if result['cantools_error'] else ''))


if __name__ == '__main__':
    main()
