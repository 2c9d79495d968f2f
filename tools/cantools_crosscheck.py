#!/usr/bin/env python3
"""Cross-check the Rust CAN decoder against cantools, an independent DBC codec.

Runs the `decode_vectors` example of gustrig-frames, which prints one JSON
line per frame with the physical values the Rust decoder produced, decodes
the same bytes with cantools from firmware-interfaces/gustrig.dbc, and
compares every signal. Exits non-zero on any mismatch.

Usage: python3 tools/cantools_crosscheck.py
"""

import importlib
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DBC = ROOT / "firmware-interfaces" / "gustrig.dbc"

# Values must agree to this relative precision, or to this fraction of one
# LSB near zero. Both tools compute raw * factor + offset in doubles, so any
# real packing or scaling bug is a whole LSB or more.
REL_TOL = 1e-9
LSB_TOL = 1e-6


def ensure_cantools():
    try:
        return importlib.import_module("cantools")
    except ImportError:
        subprocess.run(
            [sys.executable, "-m", "pip", "install", "--quiet", "cantools"],
            check=True,
        )
        importlib.invalidate_caches()
        return importlib.import_module("cantools")


def rust_vectors():
    out = subprocess.run(
        ["cargo", "run", "-q", "-p", "gustrig-frames", "--example", "decode_vectors"],
        cwd=ROOT,
        check=True,
        stdout=subprocess.PIPE,
        text=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def compare(db, vector):
    """Returns a list of problems with one vector (empty when it agrees)."""
    problems = []
    frame_id = vector["id"]
    data = bytes.fromhex(vector["data"])
    msg = db.get_message_by_frame_id(frame_id)
    if msg.name != vector["name"]:
        problems.append(f"name {vector['name']} vs DBC {msg.name}")
    decoded = msg.decode(data, decode_choices=False, scaling=True)
    rust = vector["signals"]
    if set(decoded) != set(rust):
        problems.append(
            f"signal sets differ: only Rust {sorted(set(rust) - set(decoded))}, "
            f"only cantools {sorted(set(decoded) - set(rust))}"
        )
    for sig in msg.signals:
        if sig.name not in rust or sig.name not in decoded:
            continue
        a, b = float(rust[sig.name]), float(decoded[sig.name])
        tol = max(REL_TOL * max(abs(a), abs(b)), LSB_TOL * abs(sig.scale))
        if abs(a - b) > tol:
            problems.append(f"{sig.name}: Rust {a!r}, cantools {b!r}")
    return problems


def main():
    cantools = ensure_cantools()
    db = cantools.database.load_file(str(DBC))
    vectors = rust_vectors()
    if not vectors:
        print("cantools crosscheck: the example printed no vectors", file=sys.stderr)
        return 1
    covered = {v["name"] for v in vectors}
    missing = sorted({m.name for m in db.messages} - covered)
    passed = failed = 0
    for vector in vectors:
        problems = compare(db, vector)
        if problems:
            failed += 1
            print(
                f"MISMATCH {vector['name']} ({vector['id']:#05x}) data {vector['data']}:",
                file=sys.stderr,
            )
            for p in problems:
                print(f"  {p}", file=sys.stderr)
        else:
            passed += 1
    if missing:
        failed += len(missing)
        print(f"no vectors for DBC messages: {', '.join(missing)}", file=sys.stderr)
    print(f"cantools crosscheck: {passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
