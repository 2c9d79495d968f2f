//! Shared helpers of the end-to-end tests: run the real binary from the repository root.

#![allow(dead_code)]

use std::process::{Command, Output};

/// Runs `gustrig ARGS` with the repository root as working directory.
pub fn gustrig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig")
}

/// A fresh scratch directory per test process and tag.
pub fn scratch(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("gustrig-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Starts `gustrig ARGS` in the background (stderr piped, for the exit message).
pub fn spawn_gustrig(args: &[&str], stdout: std::process::Stdio) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(stdout)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn gustrig")
}

/// Waits (30 s at most) until a `gustrig sim-rig` is present on `bus`.
pub fn wait_for_rig(bus: &str) {
    let t0 = std::time::Instant::now();
    while gustrig_rig::can::ipc_bus::RigPresence::check(bus).is_err() {
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(30),
            "no rig on {bus}"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// `run --plan PLAN --backend sim-ipc --bus BUS --clock real`: a real-clock run against a
/// `gustrig sim-rig` on `bus`; callers add their own flags.
pub fn real_clock_run<'a>(plan: &'a str, bus: &'a str) -> Vec<&'a str> {
    vec![
        "run",
        "--plan",
        plan,
        "--backend",
        "sim-ipc",
        "--bus",
        bus,
        "--clock",
        "real",
    ]
}

/// The shipped rig with timing limits no scheduling stall of a loaded CI machine reaches
/// (10 s heartbeat and acknowledge timeouts, 256 stale or overrun periods): a test about
/// something else than the loop's timing then cannot end on a timing trip.
fn relaxed_timing_rig(dir: &std::path::Path) -> std::path::PathBuf {
    let mut relaxed = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rig-config/duke-hale.toml"
    ))
    .expect("rig");
    for (from, to) in [
        ("stale_sample_periods = 4", "stale_sample_periods = 256"),
        ("heartbeat_timeout_ms = 250", "heartbeat_timeout_ms = 10000"),
        ("drive_ack_timeout_ms = 50", "drive_ack_timeout_ms = 10000"),
        (
            "max_consecutive_overruns = 3",
            "max_consecutive_overruns = 256",
        ),
    ] {
        assert!(relaxed.contains(from), "the rig file has `{from}`");
        relaxed = relaxed.replace(from, to);
    }
    let path = dir.join("relaxed-timing.toml");
    std::fs::write(&path, relaxed).expect("rig");
    path
}

/// A `gustrig sim-rig` process on `bus` for `duration_s`, on the relaxed-timing rig file
/// (returned as text: the run under test uses the same file), once it is on the bus.
pub fn spawn_relaxed_sim_rig(
    dir: &std::path::Path,
    bus: &str,
    duration_s: &str,
) -> (std::process::Child, String) {
    let rig_file = relaxed_timing_rig(dir);
    let rig = rig_file.to_str().expect("utf8 path").to_string();
    let child = spawn_gustrig(
        &[
            "sim-rig",
            "--rig",
            &rig,
            "--bus",
            bus,
            "--duration-s",
            duration_s,
        ],
        std::process::Stdio::null(),
    );
    wait_for_rig(bus);
    (child, rig)
}
