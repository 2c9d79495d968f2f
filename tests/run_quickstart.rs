//! End-to-end: the quickstart plan against the in-process virtual rig on the virtual clock
//! completes, and its MCAP holds every channel with the expected message counts.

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

    let info = gustrig(&["mcap", "info", out.to_str().expect("utf8"), "--json"]);
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).expect("json");
    let count = |topic: &str| {
        v["channels"]
            .as_array()
            .expect("channels")
            .iter()
            .find(|c| c["topic"] == topic)
            .and_then(|c| c["messages"].as_u64())
            .unwrap_or(0)
    };
    let ticks = count("/controller/tick");
    // One TickRecord and one prediction per 256 Hz tick, one SYNC and one command sent per tick.
    assert!(ticks > 256 * 35, "{ticks} ticks");
    assert_eq!(count("/predictor/prediction"), ticks);
    // Schema v2: one message per tick and direction holds that tick's frames. The controller
    // sends a SYNC every tick; every tick after start-up receives the nodes' answers.
    assert_eq!(count("/can/tx"), ticks);
    assert!(
        count("/can/rx") >= ticks - 256 && count("/can/rx") <= ticks,
        "rx {}",
        count("/can/rx")
    );
    assert_eq!(count("/controller/point_results"), 5);
    assert!(count("/controller/events") >= 10);
    let att: Vec<&str> = v["attachments"]
        .as_array()
        .expect("att")
        .iter()
        .filter_map(|a| a.as_str())
        .collect();
    for a in ["rig.toml", "plan.toml", "gustrig.dbc"] {
        assert!(att.contains(&a), "{att:?}");
    }
    assert_eq!(v["metadata"]["session_schema_version"], "2");
    // Time range: ticks span the run at 3.906 ms.
    let tick_ch = v["channels"]
        .as_array()
        .expect("ch")
        .iter()
        .find(|c| c["topic"] == "/controller/tick")
        .expect("tick");
    let span = tick_ch["last_log_time_ns"].as_u64().expect("t")
        - tick_ch["first_log_time_ns"].as_u64().expect("t");
    assert_eq!(span, (ticks - 1) * 3_906_250);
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
