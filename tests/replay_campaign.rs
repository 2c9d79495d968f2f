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
    for r in rows {
        let (m, old, new) = (
            r["measured_rms"].as_f64().expect("measured"),
            r["logged_prediction_rms"].as_f64().expect("old"),
            r["new_prediction_rms"].as_f64().expect("new"),
        );
        assert!(m > 0.0 && old > 0.0 && new > 0.0, "{r}");
        assert_eq!(r["samples"], 256, "one second at 256 Hz: {r}");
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
