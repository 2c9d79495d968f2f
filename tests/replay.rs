//! End-to-end: replay of a virtual-rig session reproduces the logged TickRecords and
//! predictions bit for bit; with a changed rig it reports old vs new prediction and measured,
//! and the file it writes no longer verifies against the recorded rig (exit 1 naming the tick).

mod common;
use common::gustrig;

const PLAN: &str = r#"
[plan]
name = "replay"
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [12.5]
settle_s = 2.0
record_s = 2.0
"#;

#[test]
fn replay_verifies_and_reruns_with_another_model() {
    let dir = std::env::temp_dir().join(format!("gustrig-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN).expect("plan");
    let session = dir.join("s.mcap");
    let s = session.to_str().expect("utf8");
    let o = gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--out",
        s,
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let o = gustrig(&["replay", s, "--verify"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("bit for bit"));

    // Another model: coupled damping and a stiffer support in the predictor.
    let rig = std::fs::read_to_string("rig-config/duke-hale.toml").expect("rig");
    let changed = rig.replace("damping_model = \"paper\"", "damping_model = \"coupled\"");
    assert_ne!(rig, changed, "the rig file names its damping model");
    let over = dir.join("coupled.toml");
    std::fs::write(&over, changed).expect("override");
    let new = dir.join("new.mcap");
    let o = gustrig(&[
        "replay",
        s,
        "--rig",
        over.to_str().expect("utf8"),
        "--out",
        new.to_str().expect("utf8"),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("harmonic 12.5 Hz") && out.contains("tip_flap_accel_mps2"),
        "{out}"
    );

    let o = gustrig(&["replay", new.to_str().expect("utf8"), "--verify"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("differs at tick") && err.contains("prediction"),
        "{err}"
    );

    // --verify with an override is a contradiction: bad input.
    let o = gustrig(&[
        "replay",
        s,
        "--verify",
        "--rig",
        over.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn replay_of_a_missing_or_garbage_file_is_bad_input() {
    let dir = std::env::temp_dir().join(format!("gustrig-replay-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").expect("junk");
    for f in [junk.to_str().expect("utf8"), "no/such/session.mcap"] {
        let o = gustrig(&["replay", f, "--verify"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{f}: {err}");
        assert!(!err.contains("panicked"));
    }
}

/// Copies a session, editing its metadata and messages on the way: how a file from another
/// build looks to this one.
fn rewrite(
    src: &std::path::Path,
    dst: &std::path::Path,
    meta: impl FnOnce(&mut std::collections::BTreeMap<String, String>),
    mut edit: impl FnMut(&str, &mut serde_json::Value) -> bool,
) {
    use gustrig_telemetry::{SessionInfo, SessionWriter, Topic};
    // Unpacked to per-tick JSON, edited, written back per tick (readers take both layouts).
    let s = gustrig_session::read_session(src).expect("read session");
    let mut info = SessionInfo {
        entries: s.metadata.clone(),
        // Copied messages keep their log times.
        log_time_origin_unix_ns: None,
    };
    meta(&mut info.entries);
    let mut w = SessionWriter::create_per_tick(dst, &info).expect("create");
    for (name, data) in &s.attachments {
        w.attach(name, "application/octet-stream", data)
            .expect("attach");
    }
    let mut all: Vec<(u64, Topic, Vec<u8>)> = Vec::new();
    for topic in Topic::SOURCES {
        for (t, d) in s.topic(topic.name()) {
            if topic == Topic::Signals {
                // Protobuf, for viewing only: copied as it is.
                all.push((*t, topic, d.clone()));
                continue;
            }
            let mut v: serde_json::Value = serde_json::from_slice(d).expect("JSON message");
            let data = if edit(topic.name(), &mut v) {
                serde_json::to_vec(&v).expect("serialise")
            } else {
                d.clone()
            };
            all.push((*t, topic, data));
        }
    }
    all.sort_by_key(|(t, _, _)| *t);
    for (t, topic, d) in &all {
        w.write(*topic, *t, d).expect("write");
    }
    w.finish().expect("finish");
}

/// Adds `by` to field `key` (index `i` if it is an array) of the message at tick 300.
fn nudge(v: &mut serde_json::Value, key: &str, i: Option<usize>, by: f64) -> bool {
    if v["tick"].as_u64() != Some(300) {
        return false;
    }
    let x = match i {
        Some(i) => &mut v[key][i],
        None => &mut v[key],
    };
    let old = x.as_f64().expect("a number");
    *x = serde_json::json!(old + by);
    true
}

/// --verify on a file from other model numerics (or from before they were recorded): the
/// TickRecords must still match bit for bit, the predictions are compared by size of
/// difference and the reason is given; under the same numerics any prediction bit counts.
#[test]
fn verify_compares_predictions_bitwise_only_under_the_same_model_numerics() {
    let dir = common::scratch("replay-numerics");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN).expect("plan");
    let session = dir.join("s.mcap");
    let s = session.to_str().expect("utf8");
    let o = gustrig(&["run", "--plan", plan.to_str().expect("utf8"), "--out", s]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let key = gustrig_session::MODEL_NUMERICS_KEY;
    let running = gustrig_model::numerics_identity();
    let m = gustrig_telemetry::read_summary(&session).expect("summary");
    assert_eq!(
        m.metadata.get(key),
        Some(&running),
        "runs record their numerics"
    );

    let tip = 2;
    let other = dir.join("other-numerics.mcap");
    rewrite(
        &session,
        &other,
        |m| {
            m.insert(key.into(), "gustrig-model numerics 0 (test)".into());
        },
        // Well above the grid the log stores predictions on (7.8e-5 m/s², 1/64 of the LSB).
        |topic, v| topic == "/predictor/prediction" && nudge(v, "predicted", Some(tip), 1e-3),
    );
    let o = gustrig(&["replay", other.to_str().expect("utf8"), "--verify"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("TickRecords identical to the log, bit for bit"),
        "{out}"
    );
    assert!(
        out.contains("not compared bit for bit") && out.contains("numerics 0 (test)"),
        "{out}"
    );
    let line = |name: &str| {
        out.lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap_or_else(|| panic!("no line for {name}: {out}"))
            .to_string()
    };
    let largest = |name: &str| -> f64 {
        line(name)
            .split_whitespace()
            .nth(1)
            .and_then(|x| x.parse().ok())
            .unwrap_or_else(|| panic!("no number in {}", line(name)))
    };
    let d = largest("tip_flap_accel_mps2");
    assert!((d - 1e-3).abs() < 2e-6, "tip difference {d}: {out}");
    // The other channels were left alone: the same numerics really reproduce them exactly.
    for name in [
        "root_displacement_m",
        "midspan_flap_accel_mps2",
        "tip_lag_accel_mps2",
    ] {
        assert_eq!(largest(name), 0.0, "{out}");
    }

    let unrecorded = dir.join("unrecorded.mcap");
    rewrite(
        &session,
        &unrecorded,
        |m| {
            m.remove(key);
        },
        |_, _| false,
    );
    let o = gustrig(&["replay", unrecorded.to_str().expect("utf8"), "--verify"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("records no model numerics identity"), "{out}");

    // Same numerics: one changed prediction bit fails.
    let same = dir.join("same-numerics.mcap");
    rewrite(
        &session,
        &same,
        |_| {},
        |topic, v| topic == "/predictor/prediction" && nudge(v, "predicted", Some(tip), 1e-9),
    );
    let o = gustrig(&["replay", same.to_str().expect("utf8"), "--verify"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("differs at tick 300") && err.contains("prediction"),
        "{err}"
    );

    // Other numerics: a changed TickRecord still fails.
    let tick = dir.join("tick-changed.mcap");
    rewrite(
        &session,
        &tick,
        |m| {
            m.insert(key.into(), "gustrig-model numerics 0 (test)".into());
        },
        |topic, v| topic == "/controller/tick" && nudge(v, "airspeed_mps", None, 1e-9),
    );
    let o = gustrig(&["replay", tick.to_str().expect("utf8"), "--verify"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("differs at tick 300") && err.contains("TickRecord airspeed_mps"),
        "{err}"
    );
}

/// A damaged block (a well-formed MCAP message whose protobuf is cut short, or whose column
/// lies about its length) is bad input to every reader: exit 2 naming the file, topic, log
/// time and what is wrong; never a panic.
#[test]
fn a_damaged_block_is_bad_input_naming_topic_time_and_column() {
    use gustrig_telemetry::{Block, SessionInfo, SessionWriter, Topic, read_messages};
    let dir = common::scratch("replay-damaged-block");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN).expect("plan");
    let session = dir.join("s.mcap");
    let o = gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--out",
        session.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = read_messages(&session).expect("raw messages");
    for (case, damage) in [
        (
            "truncated",
            &(|d: &mut Vec<u8>| d.truncate(d.len() / 2)) as &dyn Fn(&mut Vec<u8>),
        ),
        ("short column", &|d: &mut Vec<u8>| {
            let mut b = Block::decode(d).expect("block");
            b.count += 1;
            *d = b.encode();
        }),
    ] {
        let bad = dir.join(format!("{}.mcap", case.replace(' ', "-")));
        let mut w = SessionWriter::create(
            &bad,
            &SessionInfo {
                entries: s.metadata.clone(),
                // Copied messages keep their log times.
                log_time_origin_unix_ns: None,
            },
        )
        .expect("create");
        for (n, d) in &s.attachments {
            w.attach(n, "application/octet-stream", d).expect("attach");
        }
        let mut damaged_at = None;
        for topic in Topic::SOURCES {
            for (i, (t, d)) in s.topic(topic.name()).iter().enumerate() {
                let mut d = d.clone();
                if topic == Topic::Tick && i == 2 {
                    damage(&mut d);
                    damaged_at = Some(*t);
                }
                w.write(topic, *t, &d).expect("write");
            }
        }
        w.finish().expect("finish");
        let at = damaged_at.expect("the session has three tick blocks");
        for cmd in [&["replay", "--verify"][..], &["report", "--out"][..]] {
            let mut args = vec![cmd[0], bad.to_str().expect("utf8")];
            let out_dir = dir.join(format!("report-{}", case.replace(' ', "-")));
            if cmd[0] == "report" {
                args.extend([cmd[1], out_dir.to_str().expect("utf8")]);
            } else {
                args.push(cmd[1]);
            }
            let o = gustrig(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{case}, {}: {err}", cmd[0]);
            assert!(
                err.contains("/controller/tick")
                    && err.contains(&format!("{at} ns"))
                    && err.contains("block"),
                "{case}, {}: {err}",
                cmd[0]
            );
            assert!(!err.contains("panicked"), "{err}");
        }
    }
}

/// `replay --verify` counts what it compared: a session whose predictions are all missing
/// (here: rewritten without its prediction topic) does not verify.
#[test]
fn a_session_without_predictions_does_not_verify() {
    let dir = std::env::temp_dir().join(format!("gustrig-replay-nopred-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN).expect("plan");
    let session = dir.join("s.mcap");
    let _ = std::fs::remove_file(&session);
    let o = gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--out",
        session.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = gustrig(&["replay", session.to_str().expect("utf8"), "--verify"]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{said}");
    assert!(said.contains("predictions identical"), "{said}");
    // The same session without its predictions.
    let s = gustrig_session::read_session(&session).expect("read");
    let stripped = dir.join("stripped.mcap");
    let _ = std::fs::remove_file(&stripped);
    let info = gustrig_telemetry::SessionInfo {
        entries: s.metadata.clone(),
        // Copied messages keep their log times.
        log_time_origin_unix_ns: None,
    };
    let mut w = gustrig_telemetry::SessionWriter::create_per_tick(&stripped, &info).expect("w");
    for (n, d) in &s.attachments {
        w.attach(n, "application/octet-stream", d).expect("attach");
    }
    for topic in gustrig_telemetry::Topic::SOURCES {
        if topic == gustrig_telemetry::Topic::Prediction {
            continue;
        }
        for (t, d) in s.topic(topic.name()) {
            w.write(topic, *t, d).expect("write");
        }
    }
    w.finish().expect("finish");
    let o = gustrig(&["replay", stripped.to_str().expect("utf8"), "--verify"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no logged prediction to compare"), "{err}");
}
