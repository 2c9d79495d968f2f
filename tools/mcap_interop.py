#!/usr/bin/env python3
"""Cross-check a gustrig session MCAP with the Python `mcap` package, an independent reader.

Reads SESSION with the `mcap` package twice (through the summary and chunk indexes, and
linearly from the first byte, CRCs validated both ways), and compares what it finds with
`gustrig mcap info --json`: the channel list (topic, message encoding, schema name and
encoding), message counts and time ranges per topic, attachments (with their media types)
and metadata, and that the header's library names gustrig. Also checks
that every schema is non-empty and every jsonschema-encoded schema parses as a JSON object,
validates every JSON message against its channel's schema (`jsonschema`; every schema names
its required fields; one `foxglove.Log` line per event), and decodes every protobuf message with the `protobuf` package from the schema's own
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
            if cls is None or schema.name != "gustrig.Block":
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


def check_json_messages(path):
    """Validates every JSON message against the JSON schema its channel carries (as a
    Foxglove user's tooling would); every schema must name its required fields. Returns
    (messages validated per topic, problems)."""
    import jsonschema

    problems, validators, counts = [], {}, Counter()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.message_encoding != "json":
                continue
            if schema.id not in validators:
                try:
                    parsed = json.loads(schema.data)
                    # The draft the schema's own `$schema` names (gustrig: draft 7).
                    cls = jsonschema.validators.validator_for(parsed)
                    cls.check_schema(parsed)
                    validators[schema.id] = cls(parsed)
                    if not parsed.get("required"):
                        problems.append(f"{channel.topic}: schema {schema.name!r} names no required fields")
                except Exception as e:
                    problems.append(f"{channel.topic}: schema {schema.name!r} unusable: {e}")
                    validators[schema.id] = None
            v = validators[schema.id]
            if v is None:
                continue
            try:
                doc = json.loads(message.data)
            except ValueError as e:
                problems.append(f"{channel.topic} at {message.log_time}: not JSON: {e}")
                continue
            errors = list(v.iter_errors(doc))
            if errors and len([p for p in problems if p.startswith(channel.topic)]) < 5:
                problems.append(f"{channel.topic} at {message.log_time}: {errors[0].message}")
            counts[channel.topic] += 1
    return counts, problems


def check_signals(path, metadata):
    """Decodes `/controller/signals` with its own descriptor and resolves the message paths a
    Foxglove user plots, `/controller/signals.CHANNEL.measured` and `.predicted` for every
    channel the session names. Returns (messages, paths resolved, problems)."""
    problems, cls, n = [], None, 0
    channels = [c for c in metadata.get("signal_channels", "").split(",") if c]
    seen = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
            topics=["/controller/signals"], log_time_order=False
        ):
            if cls is None:
                if schema.encoding != "protobuf" or schema.name != "gustrig.Signals":
                    return 0, 0, [f"/controller/signals: schema {schema.name!r} ({schema.encoding})"]
                cls = protobuf_class(schema)
                for ch in channels:
                    if ch not in cls.DESCRIPTOR.fields_by_name:
                        problems.append(f"/controller/signals.{ch}: not a field of the schema")
            m = cls.FromString(message.data)
            n += 1
            for ch in channels:
                if ch not in cls.DESCRIPTOR.fields_by_name or not m.HasField(ch):
                    continue
                v = getattr(m, ch)
                for leaf in ("measured", "predicted", "residual"):
                    if v.HasField(leaf):
                        seen[f"{ch}.{leaf}"] = True
    v = metadata.get("session_schema_version", "0")
    version = int(v) if v.isdigit() else 0
    if version >= 4 and n == 0 and channels:
        problems.append("/controller/signals: no message")
    want = [f"{c}.{leaf}" for c in channels for leaf in ("measured", "predicted")]
    for p in want:
        if n and p not in seen:
            problems.append(f"message path /controller/signals.{p} never resolves to a value")
    return n, len([p for p in want if p in seen]), problems


def layout_paths(layout_file):
    """Every topic and message path a Foxglove layout reads: (panel, topic, fields)."""
    doc = json.loads(Path(layout_file).read_text())
    out = []
    for panel, cfg in doc.get("configById", {}).items():
        values = [p["value"] for p in cfg.get("paths", []) if "value" in p]
        values += [cfg[k] for k in ("topicToRender", "topicPath") if cfg.get(k)]
        for v in values:
            topic, _, rest = v.partition(".")
            out.append((panel, topic, [f for f in rest.split(".") if f]))
    return out


def check_layout(path, layout_file):
    """Each of the layout's paths names a topic of the session and resolves to a value in at
    least one of its messages. Returns (paths checked, problems)."""
    wanted = layout_paths(layout_file)
    topics = {t for _, t, _ in wanted}
    found, classes, present = set(), {}, set()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
            topics=sorted(topics), log_time_order=False
        ):
            found.add(channel.topic)
            if channel.message_encoding == "protobuf":
                if schema.id not in classes:
                    classes[schema.id] = protobuf_class(schema)
                m = classes[schema.id].FromString(message.data)
            else:
                m = json.loads(message.data)
            for i, (_, topic, fields) in enumerate(wanted):
                if topic != channel.topic or i in present:
                    continue
                v, ok = m, True
                for name in fields:
                    if isinstance(v, dict):
                        ok = name in v
                        v = v.get(name)
                    elif hasattr(v, "DESCRIPTOR") and name in v.DESCRIPTOR.fields_by_name:
                        fd = v.DESCRIPTOR.fields_by_name[name]
                        ok = v.HasField(name) if fd.has_presence else True
                        v = getattr(v, name)
                    else:
                        ok = False
                    if not ok:
                        break
                if ok:
                    present.add(i)
    problems = []
    for i, (panel, topic, fields) in enumerate(wanted):
        shown = topic + "".join("." + f for f in fields)
        if topic not in found:
            problems.append(f"layout {panel}: {shown}: the session has no message on {topic}")
        elif i not in present:
            problems.append(f"layout {panel}: {shown} resolves in no message")
    return len(wanted), problems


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
    ap.add_argument("--layout", type=Path, help="also resolve every path of this Foxglove layout")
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
        try:
            validated, more = check_json_messages(a.session)
        except ImportError:
            validated, more = {}, ["the Python `jsonschema` package is missing: python3 -m pip install jsonschema"]
        problems += more
        try:
            n_signals, n_paths, more = check_signals(a.session, py["metadata"])
        except ImportError:
            n_signals, n_paths, more = 0, 0, ["the Python `protobuf` package is missing"]
        problems += more
        n_layout = 0
        if a.layout is not None:
            n_layout, more = check_layout(a.session, a.layout)
            problems += more
        if py["channels"].get("/controller/events", {}).get("messages", 0) != py["channels"].get(
            "/controller/log", {}
        ).get("messages", 0):
            problems.append("/controller/log does not carry one foxglove.Log line per event")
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
    print(
        f"  {sum(validated.values())} JSON messages on {len(validated)} topics valid against "
        "their channels' schemas"
    )
    if n_layout:
        print(f"  layout {a.layout.name}: all {n_layout} topics and message paths resolve")
    if n_signals:
        print(
            f"  /controller/signals: {n_signals} messages decode; {n_paths} message paths "
            "(CHANNEL.measured, CHANNEL.predicted) resolve"
        )
    for topic, n in sorted(blocks.items()):
        print(f"  {topic}: protobuf blocks decode with the protobuf package, {n} ticks without gaps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
