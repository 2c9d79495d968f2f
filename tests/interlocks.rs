//! End-to-end interlocks: the quickstart plan on the virtual rig with one injected fault each;
//! every fault trips its interlock (exit 3, reason printed) and the plan never completes.
//! The negative case (no fault) is `run_quickstart.rs`.

use std::process::Command;

fn run_with_fault(tag: &str, fault: &str) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!("gustrig-il-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let faults = dir.join("faults.toml");
    std::fs::write(&faults, fault).expect("write faults");
    let out = Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args([
            "run",
            "--plan",
            "rig-config/plans/quickstart.toml",
            "--faults",
            faults.to_str().expect("utf8"),
            "--out",
            dir.join("s.mcap").to_str().expect("utf8"),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_fault_trips_its_interlock() {
    // (name, fault schedule, any of these reasons). Faults start at 12 s: mid harmonic dwell.
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "daq-silent",
            "[[fault]]\nat_s = 12.0\nkind = \"node-silent\"\nnode = \"daq\"\n",
            &["stale", "heartbeat of node 0x10"],
        ),
        (
            "drive-silent",
            "[[fault]]\nat_s = 12.0\nkind = \"node-silent\"\nnode = \"drive\"\n",
            &["heartbeat of node 0x20", "acknowledge"],
        ),
        (
            "tunnel-reboot",
            "[[fault]]\nat_s = 12.0\nduration_s = 0.05\nkind = \"node-reboot\"\nnode = \"tunnel\"\n",
            &["rebooted", "heartbeat of node 0x30"],
        ),
        (
            "tip-saturate",
            "[[fault]]\nat_s = 12.0\nkind = \"sensor-saturate\"\nchannel = \"tip_flap_accel\"\n",
            &["tip acceleration"],
        ),
        (
            "root-saturate",
            "[[fault]]\nat_s = 12.0\nkind = \"sensor-saturate\"\nchannel = \"root_displacement\"\n",
            &["root displacement"],
        ),
        (
            "drive-ignore",
            "[[fault]]\nat_s = 12.0\nkind = \"drive-ignore\"\n",
            &["acknowledge"],
        ),
        (
            "drive-overspeed",
            "[[fault]]\nat_s = 12.0\nkind = \"drive-overspeed\"\n",
            &["RSC speed", "drive reports a fault"],
        ),
        (
            "drive-overcurrent",
            "[[fault]]\nat_s = 12.0\nduration_s = 0.1\nkind = \"drive-overcurrent\"\n",
            &["drive reports a fault"],
        ),
        (
            "drive-encoder",
            "[[fault]]\nat_s = 12.0\nkind = \"drive-encoder\"\n",
            &["drive reports a fault"],
        ),
        (
            "airdata-fault",
            "[[fault]]\nat_s = 12.0\nduration_s = 0.5\nkind = \"airdata-fault\"\n",
            &["air data"],
        ),
        (
            "tip-stuck",
            "[[fault]]\nat_s = 12.0\nkind = \"sensor-stuck\"\nchannel = \"tip_flap_accel\"\n",
            &["tip_flap_accel_mps2 flagged faulty"],
        ),
        (
            "loop-stall",
            "[[fault]]\nat_s = 12.0\nduration_s = 0.1\nkind = \"loop-stall\"\n",
            &["consecutive loop overruns"],
        ),
        (
            "bus-off",
            "[[fault]]\nat_s = 12.0\nkind = \"bus-off\"\nnode = \"daq\"\n",
            &["stale", "heartbeat of node 0x10"],
        ),
        (
            "flutter-onset",
            "[[fault]]\nat_s = 12.0\nkind = \"flutter-onset\"\nmagnitude = 10.0\n",
            &["tip acceleration"],
        ),
        (
            "estop-button",
            "[[fault]]\nat_s = 12.0\nduration_s = 0.5\nkind = \"estop-button\"\nnode = \"tunnel\"\n",
            &["emergency stop from node 0x30"],
        ),
        (
            "controller-bus-off",
            "[[fault]]\nat_s = 12.0\nkind = \"controller-bus-off\"\n",
            &["CAN bus-off"],
        ),
        (
            "controller-error-passive",
            "[[fault]]\nat_s = 12.0\nkind = \"controller-error-passive\"\n",
            &["CAN error-passive"],
        ),
        (
            "tunnel-surge",
            "[[fault]]\nat_s = 12.0\nkind = \"tunnel-surge\"\nmagnitude = 20.0\n",
            &["flutter speed"],
        ),
    ];
    let mut failures = Vec::new();
    for (name, fault, reasons) in cases {
        let (code, err) = run_with_fault(name, fault);
        let ok = code == Some(3) && reasons.iter().any(|r| err.contains(r));
        if !ok {
            failures.push(format!("{name}: exit {code:?}: {err}"));
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn unknown_fault_kind_is_bad_input() {
    let (code, err) = run_with_fault("unknown", "[[fault]]\nat_s = 1.0\nkind = \"gremlins\"\n");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("gremlins"), "{err}");
}

/// A logger failure is an interlock: with the log's file size capped by the OS (writes past
/// 200 kB, some 15 s into the 39 s plan, fail with EFBIG), the run trips on "logger failure" mid-plan (exit 3), says the log
/// failed and how to recover it, and `gustrig recover` gets back the session up to the
/// failure. That the excitation goes off in the same tick is `control_step.rs`.
#[test]
fn a_failing_session_log_trips_the_run_and_stays_recoverable() {
    let dir = std::env::temp_dir().join(format!("gustrig-il-{}-logfail", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let log = dir.join("s.mcap");
    let fixed = dir.join("fixed.mcap");
    // Ignored SIGXFSZ survives exec, so the write fails instead of the process dying.
    let out = Command::new("bash")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 200; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_gustrig"))
        .args([
            "run",
            "--plan",
            "rig-config/plans/quickstart.toml",
            "--out",
            log.to_str().expect("utf8"),
            "--report",
            dir.join("report").to_str().expect("utf8"),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig under bash");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("interlock: logger failure"), "{err}");
    assert!(
        err.contains("session log failed during the run") && err.contains("gustrig recover"),
        "{err}"
    );
    assert!(
        err.contains("File too large"),
        "the OS's reason is shown: {err}"
    );
    assert!(err.contains("no report"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let r = Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args([
            "recover",
            log.to_str().expect("utf8"),
            "-o",
            fixed.to_str().expect("utf8"),
        ])
        .output()
        .expect("recover");
    let said = String::from_utf8_lossy(&r.stdout);
    assert!(
        matches!(r.status.code(), Some(0 | 3)),
        "{said}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let s = gustrig_session::read_session(&fixed).expect("the recovered session reads");
    let ticks = s.topic("/controller/tick").len();
    // The cap is reached after several seconds of the plan: those ticks are back.
    assert!(ticks > 256 * 5, "{ticks} ticks recovered: {said}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The tunnel cannot reach a point's airspeed within `plan.airspeed_timeout_s`: the airspeed
/// timeout trips (exit 3) instead of recording at the wrong speed.
#[test]
fn an_unreachable_airspeed_trips_the_airspeed_timeout() {
    let dir = std::env::temp_dir().join(format!("gustrig-il-{}-airspeed", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let plan = dir.join("plan.toml");
    // 18.5 -> 28 m/s takes the virtual tunnel seconds; 0.5 s is not enough.
    std::fs::write(
        &plan,
        "[plan]\nname = \"airspeed-timeout\"\nairspeed_timeout_s = 0.5\n\
         [[point]]\nkind = \"static\"\nairspeed_mps = 18.5\nrecord_s = 1.0\n\
         [[point]]\nkind = \"static\"\nairspeed_mps = 28.0\nrecord_s = 1.0\n",
    )
    .expect("write plan");
    let out = Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args([
            "run",
            "--plan",
            plan.to_str().expect("utf8"),
            "--out",
            dir.join("s.mcap").to_str().expect("utf8"),
            "--force",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("did not reach the point's airspeed"), "{err}");
}

/// After an interlock, `run --report` still writes the report of what was recorded, marked
/// partial at the top with the trip's tick and reason, and the run's exit stays the
/// interlock's (3).
#[test]
fn a_tripped_run_gets_a_partial_report_saying_so() {
    let dir = std::env::temp_dir().join(format!("gustrig-il-{}-partial", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let faults = dir.join("faults.toml");
    // The tip accelerometer saturates 20 s in: two points are done, the third is cut short.
    std::fs::write(
        &faults,
        "[[fault]]\nat_s = 20.0\nkind = \"sensor-saturate\"\nchannel = \"tip_flap_accel\"\n",
    )
    .expect("faults");
    let report = dir.join("report");
    let out = Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args([
            "run",
            "--plan",
            "rig-config/plans/quickstart.toml",
            "--faults",
            faults.to_str().expect("utf8"),
            "--out",
            dir.join("s.mcap").to_str().expect("utf8"),
            "--force",
            "--report",
            report.to_str().expect("utf8"),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    let index = std::fs::read_to_string(report.join("index.html")).expect("a report was written");
    assert!(
        index.contains("PARTIAL REPORT: the run tripped at tick"),
        "{index}"
    );
    assert!(
        index.contains("tip acceleration"),
        "the trip's reason: {index}"
    );
    assert!(report.join("point_rms.svg").is_file());
}
