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
