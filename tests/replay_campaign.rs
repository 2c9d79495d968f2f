//! End-to-end: a directory of sessions replayed with a changed rig into one table; the same
//! campaign as two shards (one by `--shard auto` from a Slurm array's environment) merges to
//! the unsharded table byte for byte; a missing shard is named in `--array=` form; a retried
//! complete shard skips.

mod common;
use common::{gustrig, scratch};

const PLAN: &str = r#"
[plan]
name = "campaign"
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [12.5]
settle_s = 1.0
record_s = 1.0
"#;

fn s(p: &std::path::Path) -> &str {
    p.to_str().expect("utf8 path")
}

#[test]
fn a_campaign_replays_into_one_table_and_its_shards_merge_to_the_same_bytes() {
    let dir = scratch("replay-campaign");
    let sessions = dir.join("sessions");
    std::fs::create_dir_all(&sessions).expect("sessions dir");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN).expect("plan");
    for seed in ["1", "2", "3"] {
        let out = sessions.join(format!("run-{seed}.mcap"));
        let o = gustrig(&["run", "--plan", s(&plan), "--out", s(&out), "--seed", seed]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // Not a session: ignored by name.
    std::fs::write(sessions.join("notes.txt"), "tunnel log").expect("notes");
    let rig = std::fs::read_to_string("rig-config/duke-hale.toml").expect("rig");
    let changed = rig.replace("damping_model = \"paper\"", "damping_model = \"coupled\"");
    assert_ne!(rig, changed);
    let over = dir.join("coupled.toml");
    std::fs::write(&over, changed).expect("override");

    let full = dir.join("full.json");
    let o = gustrig(&[
        "replay",
        s(&sessions),
        "--rig",
        s(&over),
        "--table",
        s(&full),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&full).expect("table")).expect("json");
    assert_eq!(table["sessions"].as_array().map(Vec::len), Some(3));
    let rows = table["rows"].as_array().expect("rows");
    // Three sessions, one point each, five channels.
    assert_eq!(rows.len(), 15, "{table}");
    // Each row's measured and logged-prediction RMS (about zero) are those of its session's
    // own record, recomputed here from the logged ticks and predictions.
    let own: Vec<Vec<(f64, f64)>> = ["1", "2", "3"]
        .iter()
        .map(|seed| record_rms(&sessions.join(format!("run-{seed}.mcap"))))
        .collect();
    for r in rows {
        let (m, old, new) = (
            r["measured_rms"].as_f64().expect("measured"),
            r["logged_prediction_rms"].as_f64().expect("old"),
            r["new_prediction_rms"].as_f64().expect("new"),
        );
        assert_eq!(r["samples"], 256, "one second at 256 Hz: {r}");
        let i = r["session_index"].as_u64().expect("index") as usize;
        let c = gustrig_control::record::CHANNELS
            .iter()
            .position(|n| r["channel"] == *n)
            .expect("a channel of the record");
        let (want_m, want_old) = own[i][c];
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
        assert!(
            close(m, want_m),
            "measured {m} vs the session's {want_m}: {r}"
        );
        assert!(
            close(old, want_old),
            "logged {old} vs the session's {want_old}: {r}"
        );
        // The coupled damping model's prediction is its own, of the same order.
        assert!(new > 0.2 * old && new < 5.0 * old, "{r}");
    }
    // The coupled damping model predicts a different tip response than the logged one.
    let tip: Vec<&serde_json::Value> = rows
        .iter()
        .filter(|r| r["channel"] == "tip_flap_accel_mps2")
        .collect();
    assert_eq!(tip.len(), 3);
    for r in &tip {
        let (old, new) = (
            r["logged_prediction_rms"].as_f64().expect("old"),
            r["new_prediction_rms"].as_f64().expect("new"),
        );
        assert!((old - new).abs() > 1e-6 * old, "{r}");
    }

    // Shard 0 of 2 given explicitly, shard 1 as a Slurm array task would get it.
    let (t0, t1) = (dir.join("t0.json"), dir.join("t1.json"));
    let args = |t: &std::path::Path, shard: &str| {
        vec![
            "replay".to_string(),
            s(&sessions).to_string(),
            "--rig".into(),
            s(&over).into(),
            "--table".into(),
            s(t).into(),
            "--shard".into(),
            shard.into(),
        ]
    };
    let o = gustrig(
        &args(&t0, "0/2")
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args(args(&t1, "auto"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .expect("run gustrig");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // A merge with a shard missing names it for resubmission.
    let merged = dir.join("merged.json");
    let o = gustrig(&["replay", "merge", s(&t0), "--out", s(&merged)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("run-2.mcap") && err.contains("--array=1"),
        "{err}"
    );
    assert!(!merged.exists());

    let o = gustrig(&["replay", "merge", s(&t1), s(&t0), "--out", s(&merged)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(&merged).expect("merged"),
        std::fs::read(&full).expect("full"),
        "the merged shards are the unsharded table"
    );

    // A retried shard whose table is complete skips; a shard given twice is refused.
    let before = std::fs::read(&t0).expect("t0");
    let o = gustrig(
        &args(&t0, "0/2")
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("skipped"));
    assert_eq!(std::fs::read(&t0).expect("t0"), before);
    let again = dir.join("again.json");
    let o = gustrig(&[
        "replay",
        "merge",
        s(&t0),
        s(&t0),
        s(&t1),
        "--out",
        s(&again),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("in both"));

    // Options that make no sense for a directory, or a shard of a single file, are bad input.
    let one = sessions.join("run-1.mcap");
    for bad in [
        vec!["replay", s(&sessions)],
        vec!["replay", s(&one), "--shard", "0/2"],
        vec![
            "replay",
            s(&sessions),
            "--table",
            s(&full),
            "--shard",
            "2/2",
        ],
        vec!["replay", "merge", s(&plan), "--out", s(&again)],
    ] {
        let o = gustrig(&bad);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{bad:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // The table is an output: an existing one is replaced only with --force.
    let o = gustrig(&["replay", s(&sessions), "--table", s(&full)]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Per predicted channel, the RMS about zero of the measured values and of the logged
/// predictions over the session's recorded ticks (its one point).
fn record_rms(session: &std::path::Path) -> Vec<(f64, f64)> {
    let m = gustrig_session::read_session(session).expect("read session");
    let ticks = m.topic("/controller/tick");
    let preds = m.topic("/predictor/prediction");
    assert_eq!(ticks.len(), preds.len(), "a prediction per tick");
    let n = gustrig_control::predictor::PREDICTED_CHANNELS;
    let mut sum = vec![(0.0, 0.0); n];
    let mut count = 0usize;
    for ((_, t), (_, p)) in ticks.iter().zip(preds) {
        let t: serde_json::Value = serde_json::from_slice(t).expect("tick JSON");
        if t["recording"] != true {
            continue;
        }
        let p: serde_json::Value = serde_json::from_slice(p).expect("prediction JSON");
        assert_eq!(t["tick"], p["tick"]);
        count += 1;
        for (c, acc) in sum.iter_mut().enumerate() {
            let x = t["values"][c].as_f64().expect("value");
            let y = p["predicted"][c].as_f64().expect("predicted");
            acc.0 += x * x;
            acc.1 += y * y;
        }
    }
    assert_eq!(count, 256, "one recorded second");
    sum.iter()
        .map(|(a, b)| ((a / count as f64).sqrt(), (b / count as f64).sqrt()))
        .collect()
}
