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
