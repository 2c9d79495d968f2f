#!/usr/bin/env python3
"""Cross-check a gustrig session MCAP with the Python `mcap` package, an independent reader.

Reads SESSION with the `mcap` package twice (through the summary and chunk indexes, and
linearly from the first byte, CRCs validated both ways), and compares what it finds with
`gustrig mcap info --json`: the channel list (topic, message encoding, schema name and
encoding), message counts and time ranges per topic, attachments (with their media types)
and metadata, and that the header's library names gustrig. Also checks
that every schema is non-empty and every jsonschema-encoded schema parses as a JSON object,
and decodes every protobuf message with the `protobuf` package from the schema's own
FileDescriptorSet (as Foxglove does): schema-v3 blocks must tile the ticks without gap or
overlap, each with a per-tick column of `count` values. Exits 1 naming every mismatch, 2 on
usage errors.

Usage: python3 tools/mcap_interop.py SESSION.mcap [--gustrig BIN] [--info-of OTHER.mcap]

--info-of compares SESSION against gustrig's report of another file; it exists to show
that the check fails on a mismatch.
"""

import argparse
import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

try:
    from mcap.reader import NonSeekingReader, make_reader
except ImportError:
    sys.exit("mcap_interop: the Python `mcap` package is missing: python3 -m pip install mcap")


def protobuf_class(schema):
    """The message class a protobuf schema (a FileDescriptorSet) names, via the protobuf
    package alone."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def check_blocks(path):
    """Decodes the protobuf channels' messages; returns (ticks per topic, problems)."""
    problems, classes, spans = [], {}, {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.message_encoding != "protobuf":
                continue
            if schema.id not in classes:
                try:
                    classes[schema.id] = protobuf_class(schema)
                except Exception as e:  # descriptor errors have no common base
                    problems.append(f"{channel.topic}: schema {schema.name!r} unusable: {e}")
                    classes[schema.id] = None
            cls = classes[schema.id]
            if cls is None:
                continue
            try:
                b = cls.FromString(message.data)
            except Exception as e:
                problems.append(f"{channel.topic} at {message.log_time}: {e}")
                continue
            spans.setdefault(channel.topic, []).append((b.first_tick, b.count))
            for c in b.columns:
                if c.name == "tick":
                    # Values are cumsum(delta), twice for order 2 (gustrig's columns.rs).
                    v = list(c.delta)
                    for _ in range(max(c.order, 1)):
                        acc, out = 0, []
                        for d in v:
                            acc += d
                            out.append(acc)
                        v = out
                    if v != list(range(b.first_tick, b.first_tick + b.count)):
                        problems.append(f"{channel.topic} block at {b.first_tick}: tick column decodes to {v[:3]}...")
            per_tick = [c for c in b.columns if len(c.delta) == b.count]
            if not per_tick:
                problems.append(f"{channel.topic} block at tick {b.first_tick}: no column of {b.count} values")
    ticks = {}
    for topic, s in spans.items():
        s.sort()
        for (a, n), (b, _) in zip(s, s[1:]):
            if a + n != b:
                problems.append(f"{topic}: block at tick {a} ({n} ticks) is followed by one at {b}")
        ticks[topic] = sum(n for _, n in s)
    return ticks, problems


def python_view(path):
    """What the mcap package reads: channels by topic, counts, attachments, metadata."""
    problems = []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            return None, ["no summary section: not a finished session"]
        counts = Counter()
        times = {}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] += 1
            lo, hi = times.get(channel.topic, (message.log_time, message.log_time))
            times[channel.topic] = (min(lo, message.log_time), max(hi, message.log_time))
        attachments = []
        for a in reader.iter_attachments():
            attachments.append(a.name)
            # What the file is: a reader picks a viewer by it, so no rewrite may lose it.
            want = {".toml": "application/toml", ".dbc": "text/plain"}.get(Path(a.name).suffix)
            if want is not None and a.media_type != want:
                problems.append(f"attachment {a.name}: media type {a.media_type!r}, expected {want!r}")
        library = reader.get_header().library
        if not library.startswith("gustrig/"):
            problems.append(f"header library is {library!r}; expected gustrig/VERSION")
        metadata = {}
        for m in reader.iter_metadata():
            metadata.update(m.metadata)
    with open(path, "rb") as f:
        linear = Counter(
            channel.topic
            for _s, channel, _m in NonSeekingReader(f, validate_crcs=True).iter_messages()
        )
    if linear != counts:
        problems.append(f"indexed read counts {dict(counts)}, linear read {dict(linear)}")
    stats = summary.statistics
    if stats is not None:
        by_id = {summary.channels[i].topic: n for i, n in stats.channel_message_counts.items()}
        if stats.message_count != sum(counts.values()):
            problems.append(
                f"statistics say {stats.message_count} messages, "
                f"{sum(counts.values())} were read"
            )
        for topic, n in by_id.items():
            if counts[topic] != n:
                problems.append(f"{topic}: statistics say {n} messages, {counts[topic]} read")

    channels = {}
    for ch in summary.channels.values():
        schema = summary.schemas.get(ch.schema_id)
        if ch.topic in channels:
            problems.append(f"{ch.topic}: more than one channel")
        if schema is None:
            problems.append(f"{ch.topic}: no schema (schema id {ch.schema_id})")
            name, encoding, size = "", "", 0
        else:
            name, encoding, size = schema.name, schema.encoding, len(schema.data)
            if size == 0:
                problems.append(f"{ch.topic}: schema {name!r} is empty")
            if encoding == "jsonschema":
                try:
                    parsed = json.loads(schema.data)
                except (ValueError, UnicodeDecodeError) as e:
                    problems.append(f"{ch.topic}: schema {name!r} is not JSON: {e}")
                else:
                    if not isinstance(parsed, dict):
                        problems.append(f"{ch.topic}: schema {name!r} is not a JSON object")
        first, last = times.get(ch.topic, (None, None))
        channels[ch.topic] = {
            "message_encoding": ch.message_encoding,
            "schema": name,
            "schema_encoding": encoding,
            "schema_bytes": size,
            "messages": counts[ch.topic],
            "first_log_time_ns": first,
            "last_log_time_ns": last,
        }
    view = {
        "channels": channels,
        "messages": sum(counts.values()),
        "attachments": attachments,
        "metadata": metadata,
    }
    return view, problems


def gustrig_view(binary, path):
    out = subprocess.run(
        [str(binary), "mcap", "info", str(path), "--json"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    if out.returncode != 0:
        sys.exit(f"mcap_interop: gustrig mcap info failed ({out.returncode}): {out.stderr}")
    return json.loads(out.stdout)


def compare(py, rs):
    """Every difference between the two views, as sentences."""
    problems = []
    rs_channels = {}
    for c in rs["channels"]:
        if c["topic"] in rs_channels:
            problems.append(f"gustrig lists {c['topic']} twice")
        rs_channels[c["topic"]] = c
    for topic in sorted(set(py["channels"]) | set(rs_channels)):
        p, r = py["channels"].get(topic), rs_channels.get(topic)
        if p is None or r is None:
            who = "gustrig" if p is None else "the mcap package"
            problems.append(f"{topic}: only {who} lists this channel")
            continue
        for key, want in p.items():
            if r.get(key) != want:
                problems.append(f"{topic}: {key} is {r.get(key)!r} for gustrig, {want!r} for mcap")
    if rs["messages"] != py["messages"]:
        problems.append(f"messages: gustrig {rs['messages']}, mcap {py['messages']}")
    if sorted(rs["attachments"]) != sorted(py["attachments"]):
        problems.append(f"attachments: gustrig {rs['attachments']}, mcap {py['attachments']}")
    if rs["metadata"] != py["metadata"]:
        keys = sorted(set(rs["metadata"]) | set(py["metadata"]))
        diff = [k for k in keys if rs["metadata"].get(k) != py["metadata"].get(k)]
        problems.append(f"metadata differs in {diff}")
    version = py["metadata"].get("session_schema_version")
    if version is None or str(rs.get("session_schema_version")) != version:
        problems.append(
            f"session schema version: gustrig {rs.get('session_schema_version')!r}, "
            f"metadata {version!r}"
        )
    return problems


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("session", type=Path)
    ap.add_argument("--gustrig", type=Path, default=ROOT / "target" / "release" / "gustrig")
    ap.add_argument("--info-of", type=Path, help="compare with gustrig's view of this file")
    a = ap.parse_args()
    if not a.session.is_file():
        ap.error(f"{a.session}: no such file")
    try:
        py, problems = python_view(a.session)
    except Exception as e:  # the package's errors have no common base worth naming here
        py, problems = None, [f"the mcap package cannot read it: {type(e).__name__}: {e}"]
    blocks = {}
    if py is not None:
        problems += compare(py, gustrig_view(a.gustrig, a.info_of or a.session))
        try:
            blocks, more = check_blocks(a.session)
        except ImportError:
            more = ["the Python `protobuf` package is missing: python3 -m pip install protobuf"]
        problems += more
        tick_counts = set(blocks.values())
        if len(tick_counts) > 1:
            problems.append(f"block topics cover different numbers of ticks: {blocks}")
    if problems:
        print(f"mcap interop: FAIL for {a.session}", file=sys.stderr)
        for p in problems:
            print(f"  {p}", file=sys.stderr)
        return 1
    print(
        f"mcap interop: {a.session.name}: {len(py['channels'])} channels, "
        f"{py['messages']} messages, {len(py['attachments'])} attachments and "
        f"{len(py['metadata'])} metadata entries agree with gustrig mcap info"
    )
    for topic, n in sorted(blocks.items()):
        print(f"  {topic}: protobuf blocks decode with the protobuf package, {n} ticks without gaps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
