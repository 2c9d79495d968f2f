#!/usr/bin/env python3
"""What a session log would weigh in other layouts: reads a gustrig session in the per-tick
layout (schema v1 or v2, or a v3 session unpacked with `gustrig mcap unpack`), re-lays its
tick-rate data out in candidate encodings, compresses them as the writer
does (zstd, one chunk per second of log time), adds MCAP's uncompressed 16-byte message
index entry per message, and prints MB per hour of session for each.

It is the reasoning behind schema v2 and v3 (v3's columnar blocks measure about 40 MB/h on
the ten-minute plan, against 244 for v2):

    python3 tools/log_layout_study.py session.mcap

Needs the `mcap` and `zstandard` packages (pip). Estimates leave out the summary section
and attachments (well under 1 % of an hour's log).
"""

import json
import struct
import sys
from collections import defaultdict

import zstandard
from mcap.reader import make_reader

TICK_NS = 3_906_250
RECORD_HEADER = 31  # opcode, length, channel, sequence, log and publish time
INDEX_ENTRY = 16  # per message, per chunk: log time and offset, never compressed


def load(path):
    ticks, preds = {}, {}
    frames = {"rx": defaultdict(list), "tx": defaultdict(list)}
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages():
            if ch.topic == "/controller/tick":
                d = json.loads(m.data)
                ticks[d["tick"]] = d
            elif ch.topic == "/predictor/prediction":
                d = json.loads(m.data)
                preds[d["tick"]] = d
            elif ch.topic in ("/can/rx", "/can/tx"):
                d = json.loads(m.data)
                k = -(-m.log_time // TICK_NS)
                frames[ch.topic[5:]][k].extend(d.get("frames", [d]))
    return ticks, preds, frames["rx"], frames["tx"]


def frame_json(f):
    return json.dumps(f, separators=(",", ":"))


def frames_bin(fs, t0):
    out = b""
    for f in fs:
        out += struct.pack("<HHB", ((f["time_ns"] - t0) // 1000) & 0xFFFF, f["id"], f["dlc"])
        out += bytes.fromhex(f["data"])
    return out


def tick_bin(d, fl):
    v = d["values"]
    b = struct.pack("<QIBBB", d["tick"], d["segment"], d["recording"], d["saturated_mask"], d["fault_mask"])
    b += struct.pack("<" + fl * len(v), *v)
    b += bytes(min(a, 255) for a in d["sample_age_ticks"])
    b += struct.pack(
        "<" + fl * 6,
        d["airspeed_mps"], d["target_airspeed_mps"], d["drive_speed_rev_per_s"],
        d["cylinder_angle_rad"], d["gust_frequency_hz"], d["cmd_speed_rev_per_s"],
    )
    b += struct.pack("<BBBBHHI", d["drive_state"], d["cmd_enable"], d["cmd_quick_stop"],
                     d["cmd_counter"], d["frames_rx"], d["decode_errors"], d["overruns"])
    return b


def pred_bin(p, fl):
    if p is None:
        return b""
    vals = p["predicted"] + p["residual"] + [p["gust_angle_rad"]]
    return struct.pack("<QB", p["tick"], p["late"]) + struct.pack("<" + fl * len(vals), *vals)


def f32_json(p):
    q = dict(p)
    for k in ("predicted", "residual"):
        q[k] = [float("%.9g" % struct.unpack("<f", struct.pack("<f", x))[0]) for x in p[k]]
    q["gust_angle_rad"] = float("%.9g" % struct.unpack("<f", struct.pack("<f", p["gust_angle_rad"]))[0])
    return json.dumps(q, separators=(",", ":")).encode()


def measure(name, n_ticks, per_tick, level=3):
    cctx = zstandard.ZstdCompressor(level=level)
    total = n_msgs = seq = 0
    for c0 in range(0, n_ticks, 256):
        buf = bytearray()
        for k in range(c0, min(n_ticks, c0 + 256)):
            for ch, payload in per_tick(k):
                buf += struct.pack("<BQHIQQ", 5, len(payload) + 22, ch, seq, k * TICK_NS, k * TICK_NS)
                buf += payload
                seq += 1
                n_msgs += 1
        total += len(cctx.compress(bytes(buf))) + 60
    hours = n_ticks / 256 / 3600
    index = INDEX_ENTRY * n_msgs
    print(f"{name:46s} {n_msgs / n_ticks:5.2f} msg/tick  {(total + index) / hours / 1e6:7.1f} MB/h"
          f"  (index {index / hours / 1e6:5.1f})")


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: log_layout_study.py SESSION.mcap")
    ticks, preds, rx, tx = load(sys.argv[1])
    n = max(ticks) + 1
    if len(ticks) != n:
        sys.exit(f"{sys.argv[1]}: ticks are not contiguous ({len(ticks)} of {n})")

    def v1(k):
        out = [(1, frame_json(f).encode()) for f in rx[k]] + [(2, frame_json(f).encode()) for f in tx[k]]
        out.append((3, json.dumps(ticks[k], separators=(",", ":")).encode()))
        if k in preds:
            out.append((4, json.dumps(preds[k], separators=(",", ":")).encode()))
        return out

    def v2(k):
        out = []
        for ch, fs in ((1, rx[k]), (2, tx[k])):
            if fs:
                out.append((ch, ('{"frames":[' + ",".join(frame_json(f) for f in fs) + "]}").encode()))
        out.append((3, json.dumps(ticks[k], separators=(",", ":")).encode()))
        if k in preds:
            out.append((4, f32_json(preds[k])))
        return out

    def binary(fl):
        def per_tick(k):
            return [(1, frames_bin(rx[k], k * TICK_NS)), (2, frames_bin(tx[k], k * TICK_NS)),
                    (3, tick_bin(ticks[k], fl)), (4, pred_bin(preds.get(k), fl))]
        return per_tick

    def one_message(fl):
        def per_tick(k):
            return [(1, frames_bin(rx[k], k * TICK_NS) + frames_bin(tx[k], k * TICK_NS)
                     + tick_bin(ticks[k], fl) + pred_bin(preds.get(k), fl))]
        return per_tick

    def blocks(fl, every):
        def per_tick(k):
            out = [(3, tick_bin(ticks[k], fl))]
            if k % every == every - 1:
                span = range(k - every + 1, k + 1)
                out.append((4, b"".join(pred_bin(preds.get(j), fl) for j in span)))
                out.append((1, b"".join(frames_bin(rx[j], k * TICK_NS) for j in span)))
                out.append((2, b"".join(frames_bin(tx[j], k * TICK_NS) for j in span)))
            return out
        return per_tick

    print(f"{n} ticks ({n / 256:.1f} s of session); MB per hour of session:")
    measure("v1: JSON, one message per frame", n, v1)
    measure("v2: JSON, frames per tick, f32 predictions", n, v2)
    measure("binary per topic per tick, f64", n, binary("d"))
    measure("binary per topic per tick, f32", n, binary("f"))
    measure("binary, one message per tick, f32", n, one_message("f"))
    measure("binary ticks per tick, rest per 1/8 s, f32", n, blocks("f", 32))


if __name__ == "__main__":
    main()
