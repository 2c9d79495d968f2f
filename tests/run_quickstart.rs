//! End-to-end: the quickstart plan against the in-process virtual rig on the virtual clock
//! completes, and its MCAP holds every channel with the expected message counts (per tick
//! once unpacked; a block per second in the file).

mod common;
use common::gustrig;

#[test]
fn quickstart_completes_and_logs_every_channel() {
    let dir = std::env::temp_dir().join(format!("gustrig-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let out = dir.join("q.mcap");
    let report = dir.join("report");
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/quickstart.toml",
        "--out",
        out.to_str().expect("utf8"),
        "--report",
        report.to_str().expect("utf8"),
        "--start-time",
        "2026-12-21T15:00:00+01:00",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "exit {:?}: {}\n{stdout}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("harmonic 12.5 Hz at 18.5 m/s"), "{stdout}");
    assert!(stdout.contains("sweep"), "{stdout}");
    assert!(report.join("index.html").is_file() && report.join("frequency_response.png").is_file());

    let info = |path: &std::path::Path| -> serde_json::Value {
        let o = gustrig(&["mcap", "info", path.to_str().expect("utf8"), "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).expect("json")
    };
    let channel = |v: &serde_json::Value, topic: &str| -> serde_json::Value {
        v["channels"]
            .as_array()
            .expect("channels")
            .iter()
            .find(|c| c["topic"] == topic)
            .cloned()
            .unwrap_or_else(|| panic!("no {topic}: {v}"))
    };
    let v = info(&out);
    assert_eq!(v["metadata"]["session_schema_version"], "4");
    // Log times on the Unix epoch from the start given (14:00 UTC), tick-exact after it.
    const ORIGIN: u64 = 1_797_861_600_000_000_000;
    assert_eq!(v["metadata"]["log_time_origin_unix_ns"], ORIGIN.to_string());
    assert_eq!(v["metadata"]["session_layout"], "blocks");
    let att: Vec<&str> = v["attachments"]
        .as_array()
        .expect("att")
        .iter()
        .filter_map(|a| a.as_str())
        .collect();
    for a in ["rig.toml", "plan.toml", "gustrig.dbc"] {
        assert!(att.contains(&a), "{att:?}");
    }

    // Per tick, as every reader sees the session (blocks unpacked).
    let s = gustrig_session::read_session(&out).expect("session reads");
    let count = |topic: &str| s.topic(topic).len() as u64;
    let ticks = count("/controller/tick");
    // One TickRecord and one prediction per 256 Hz tick, one SYNC and one command sent per tick.
    assert!(ticks > 256 * 35, "{ticks} ticks");
    assert_eq!(count("/predictor/prediction"), ticks);
    // The controller sends a SYNC every tick; every tick after start-up receives the nodes'
    // answers.
    assert_eq!(count("/can/tx"), ticks);
    assert!(
        count("/can/rx") >= ticks - 256 && count("/can/rx") <= ticks,
        "rx {}",
        count("/can/rx")
    );
    assert_eq!(count("/controller/point_results"), 5);
    assert!(count("/controller/events") >= 10);
    let times: Vec<u64> = s
        .topic("/controller/tick")
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert!(
        times.windows(2).all(|w| w[1] - w[0] == 3_906_250),
        "ticks are contiguous at 3.906 ms"
    );
    assert_eq!(times[0], ORIGIN, "tick 0 is logged at the session's start");
    // Every event at its tick's time, and again on /controller/log as foxglove.Log.
    let events = s.topic("/controller/events");
    for (t, d) in events {
        let e: serde_json::Value = serde_json::from_slice(d).expect("event json");
        let tick = e["tick"].as_u64().expect("tick");
        assert_eq!(*t, ORIGIN + tick * 3_906_250, "{e}");
    }
    let logs = s.topic("/controller/log");
    assert_eq!(logs.len(), events.len());
    for ((t, d), (te, e)) in logs.iter().zip(events) {
        let l: serde_json::Value = serde_json::from_slice(d).expect("log json");
        assert_eq!(t, te);
        assert_eq!(
            l["timestamp"]["sec"].as_u64().expect("sec") * 1_000_000_000
                + l["timestamp"]["nsec"].as_u64().expect("nsec"),
            *t
        );
        assert!(
            (1..=5).contains(&l["level"].as_u64().expect("level")),
            "{l}"
        );
        let tick = serde_json::from_slice::<serde_json::Value>(e).expect("e")["tick"].clone();
        assert!(
            l["message"]
                .as_str()
                .expect("message")
                .starts_with(&format!("tick {tick}: ")),
            "{l}"
        );
    }

    // In the file: a protobuf block per second on each tick-rate topic, aligned to seconds.
    for topic in [
        "/controller/tick",
        "/predictor/prediction",
        "/can/rx",
        "/can/tx",
    ] {
        let c = channel(&v, topic);
        assert_eq!(c["schema"], "gustrig.Block", "{c}");
        assert_eq!(c["message_encoding"], "protobuf", "{c}");
        assert_eq!(c["messages"].as_u64(), Some(ticks.div_ceil(256)), "{c}");
    }

    // Unpacked for Foxglove: a JSON message per tick, 256 Hz x duration, and it replays to
    // the same bits.
    let flat = dir.join("flat.mcap");
    let o = gustrig(&[
        "mcap",
        "unpack",
        out.to_str().expect("utf8"),
        "--out",
        flat.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = gustrig(&[
        "mcap",
        "unpack",
        out.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("same file as the session"), "{err}");
    // An existing output needs --force.
    let o = gustrig(&[
        "mcap",
        "unpack",
        out.to_str().expect("utf8"),
        "--out",
        flat.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    let f = info(&flat);
    assert_eq!(f["metadata"]["session_layout"], "per-tick");
    let tick_ch = channel(&f, "/controller/tick");
    assert_eq!(tick_ch["message_encoding"], "json");
    assert_eq!(tick_ch["messages"].as_u64(), Some(ticks));
    assert_eq!(
        channel(&f, "/predictor/prediction")["messages"].as_u64(),
        Some(ticks)
    );
    assert_eq!(channel(&f, "/can/tx")["messages"].as_u64(), Some(ticks));
    let span = tick_ch["last_log_time_ns"].as_u64().expect("t")
        - tick_ch["first_log_time_ns"].as_u64().expect("t");
    assert_eq!(span, (ticks - 1) * 3_906_250);
    assert_eq!(tick_ch["first_log_time_ns"].as_u64(), Some(ORIGIN));
    assert_eq!(
        channel(&f, "/controller/log")["messages"],
        channel(&v, "/controller/log")["messages"],
        "unpack derives the log again, once"
    );
    let o = gustrig(&["replay", flat.to_str().expect("utf8"), "--verify"]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(said.contains("predictions identical to the log"), "{said}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_session_without_a_start_time_starts_at_the_wall_clock() {
    let dir = std::env::temp_dir().join(format!("gustrig-wall-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let out = dir.join("w.mcap");
    let now = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .expect("after 1970")
            .as_nanos() as u64
    };
    let before = now();
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/quickstart.toml",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let after = now();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = gustrig_telemetry::read_summary(&out).expect("summary");
    let origin: u64 = s.metadata["log_time_origin_unix_ns"]
        .parse()
        .expect("an integer");
    assert!(
        (before..=after).contains(&origin),
        "{before} <= {origin} <= {after}"
    );
    for bad in ["yesterday", "2026-02-30T00:00:00Z", "2026-12-21T14:00:00"] {
        let o = gustrig(&[
            "run",
            "--plan",
            "rig-config/plans/quickstart.toml",
            "--out",
            dir.join("x.mcap").to_str().expect("utf8"),
            "--start-time",
            bad,
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("RFC 3339"), "{err}");
        assert!(!dir.join("x.mcap").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_plan_is_rejected_with_exit_2() {
    let dir = std::env::temp_dir().join(format!("gustrig-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let plan = dir.join("bad.toml");
    std::fs::write(&plan, "[plan]\nname = \"x\"\n[[point]]\nkind = \"harmonic\"\nairspeed_mps = 18.5\nfrequencies_hz = [0.0]\nsettle_s = 1.0\nrecord_s = 1.0\n").expect("write");
    let o = gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--out",
        dir.join("x.mcap").to_str().expect("utf8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("point[0].frequencies_hz = 0"), "{err}");
}

/// Pre-arm: a log that cannot be written stops the run before anything moves (exit 1),
/// naming the path; nothing is left behind.
#[test]
fn unwritable_log_is_refused_before_the_run() {
    let missing = std::env::temp_dir().join(format!("gustrig-absent-{}", std::process::id()));
    let out = missing.join("s.mcap");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args([
            "run",
            "--plan",
            "rig-config/plans/quickstart.toml",
            "--out",
            out.to_str().expect("utf8"),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("pre-arm") && err.contains("gustrig-absent"),
        "{err}"
    );
    assert!(!out.exists());
}
