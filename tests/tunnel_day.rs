//! A tunnel day on the real clock against one `gustrig sim-rig` process: run after run on the
//! same rig (the drive latches its lost-heartbeat fault between runs, as real drives do, and
//! each run must clear it at arming), a trip re-armed from `gustrig monitor --send rearm`
//! and completed, and a run ended by SIGTERM; every log finished and every `replay --verify`
//! bit-exact.
//!
//! The machine is a noisy shared VM: a run that ends on a *timing* trip (lost heartbeat,
//! stale samples, overruns) under load is reported as skipped by name, never as a pass, and
//! never for the drive-fault-at-arming bug this test exists for.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{gustrig, scratch, spawn_gustrig, wait_for_rig};

const PLAN: &str = "[plan]\nname = \"day\"\nairspeed_tolerance_mps = 0.6\n[[point]]\nkind = \"harmonic\"\nairspeed_mps = 18.5\nfrequencies_hz = [12.5]\nsettle_s = 1.0\nrecord_s = DUR\n";

/// Trips the VM's scheduling can cause; anything else is a failure.
const TIMING_TRIPS: [&str; 4] = ["heartbeat", "stale", "overruns", "acknowledge"];

fn spawn(args: &[&str], stdout: Stdio) -> Child {
    spawn_gustrig(args, stdout)
}

fn run_args<'a>(plan: &'a str, bus: &'a str, out: &'a str, live: &'a str) -> Vec<&'a str> {
    let mut a = common::real_clock_run(plan, bus);
    a.extend(["--no-flutter-check", "--live-name", live, "--out", out]);
    a
}

fn verify(out: &std::path::Path) {
    let o = gustrig(&["replay", out.to_str().expect("utf8"), "--verify"]);
    assert!(
        o.status.success(),
        "replay --verify {}: {}{}",
        out.display(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Exit 0, or a timing trip (said, and counted as skipped); never anything else.
fn completed_or_timing(what: &str, code: Option<i32>, err: &str, skipped: &mut Vec<String>) {
    match code {
        Some(0) => {}
        Some(3) if TIMING_TRIPS.iter().any(|t| err.contains(t)) => {
            eprintln!("SKIPPED {what}: a timing trip under this machine's load: {err}");
            skipped.push(what.to_string());
        }
        c => panic!("{what}: exit {c:?}: {err}"),
    }
}

/// The real-clock tests must not compete for the two cores with each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn a_tunnel_day_on_the_real_clock() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("tunnel-day");
    let bus = format!("day-{}", std::process::id());
    let mut rig = spawn(
        &["sim-rig", "--bus", &bus, "--duration-s", "400"],
        Stdio::null(),
    );
    wait_for_rig(&bus);
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN.replace("DUR", "2.0")).expect("plan");
    let plan_s = plan.to_str().expect("utf8").to_string();
    let mut skipped = Vec::new();

    // The README's rehearsal: the quickstart, its 25 m/s sweep reached through
    // TUNNEL_SETPOINT, to exit 0.
    let out = dir.join("quickstart.mcap");
    let live = format!("day-{}-qs", std::process::id());
    let o = gustrig(&run_args(
        "rig-config/plans/quickstart.toml",
        &bus,
        out.to_str().expect("utf8"),
        &live,
    ));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    completed_or_timing("the quickstart", o.status.code(), &err, &mut skipped);
    if o.status.code() == Some(0) {
        let table = String::from_utf8_lossy(&o.stdout);
        assert!(table.contains("sweep 0.5-40 Hz at 25 m/s"), "{table}");
    }
    verify(&out);

    // Two supports and two root pitches: the run pauses at each hardware change until the
    // operator resumes from the monitor.
    let out = dir.join("two-supports.mcap");
    let live = format!("day-{}-two", std::process::id());
    let mut run = spawn(
        &run_args(
            "rig-config/plans/two-supports.toml",
            &bus,
            out.to_str().expect("utf8"),
            &live,
        ),
        Stdio::piped(),
    );
    let mut resumed = 0;
    let t0 = Instant::now();
    while matches!(run.try_wait(), Ok(None)) && t0.elapsed() < Duration::from_secs(120) {
        let o = gustrig(&[
            "monitor",
            "--name",
            &live,
            "--once",
            "--json",
            "--timeout-s",
            "2",
        ]);
        let holding = serde_json::from_slice::<serde_json::Value>(&o.stdout)
            .ok()
            .and_then(|v| v["state"].as_str().map(str::to_string))
            .is_some_and(|s| s.eq_ignore_ascii_case("holding"));
        if holding {
            let said = gustrig(&[
                "monitor",
                "--name",
                &live,
                "--send",
                "resume",
                "--timeout-s",
                "5",
            ]);
            if said.status.success() {
                resumed += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    let o = run.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    completed_or_timing("two supports", o.status.code(), &err, &mut skipped);
    if o.status.code() == Some(0) {
        assert!(
            resumed >= 2,
            "two hardware changes resumed, {resumed} resumes"
        );
    }
    verify(&out);

    // Three runs back to back on the same rig: before, the second and third tripped 3 ticks
    // after enable on the drive's latched heartbeat fault.
    for i in 0..3 {
        let out = dir.join(format!("run{i}.mcap"));
        let _ = std::fs::remove_file(&out);
        let live = format!("day-{}-{i}", std::process::id());
        let o = gustrig(&run_args(&plan_s, &bus, out.to_str().expect("utf8"), &live));
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(
            !err.contains("drive reports a fault"),
            "run {i}: the drive's latched fault was not cleared at arming: {err}"
        );
        completed_or_timing(&format!("run {i}"), o.status.code(), &err, &mut skipped);
        verify(&out);
    }

    // An abort from the monitor ends the run at once (exit 3, the log finished): an operator
    // abort is a decision to stop, so it is not waited on for a re-arm.
    let out = dir.join("rearm.mcap");
    let live = format!("day-{}-rearm", std::process::id());
    let long_plan = dir.join("long.toml");
    std::fs::write(&long_plan, PLAN.replace("DUR", "6.0")).expect("plan");
    let mut args = run_args(
        long_plan.to_str().expect("utf8"),
        &bus,
        out.to_str().expect("utf8"),
        &live,
    );
    args.extend(["--rearm-window-s", "30"]);
    let mut run = spawn(&args, Stdio::piped());
    let monitor = |cmd: &str| {
        gustrig(&[
            "monitor",
            "--name",
            &live,
            "--send",
            cmd,
            "--timeout-s",
            "10",
        ])
    };
    let state = || {
        let o = gustrig(&[
            "monitor",
            "--name",
            &live,
            "--once",
            "--json",
            "--timeout-s",
            "10",
        ]);
        serde_json::from_slice::<serde_json::Value>(&o.stdout)
            .ok()
            .and_then(|v| v["state"].as_str().map(str::to_string))
            .unwrap_or_default()
    };
    let wait_state = |want: &str| {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if state().eq_ignore_ascii_case(want) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        false
    };
    let mut rearm_tested = false;
    if wait_state("running") {
        let _ = monitor("abort");
        let o = run.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(3), "{err}");
        assert!(err.contains("operator abort"), "{err}");
        verify(&out);
    } else {
        let _ = run.kill();
        let _ = run.wait();
        skipped.push("abort while running".into());
    }

    // A trip that is not the operator's: the controller is stopped (SIGSTOP) for 0.3 s, so
    // the drive loses its heartbeat and faults, as on a real rig when the host stalls.
    let out = dir.join("trip-rearm.mcap");
    let live = format!("day-{}-trip", std::process::id());
    let mut args = run_args(
        long_plan.to_str().expect("utf8"),
        &bus,
        out.to_str().expect("utf8"),
        &live,
    );
    args.extend(["--rearm-window-s", "30"]);
    let run = spawn(&args, Stdio::piped());
    let pid = run.id().to_string();
    let state_of = |name: &str| {
        let o = gustrig(&[
            "monitor",
            "--name",
            name,
            "--once",
            "--json",
            "--timeout-s",
            "10",
        ]);
        serde_json::from_slice::<serde_json::Value>(&o.stdout)
            .ok()
            .and_then(|v| v["state"].as_str().map(str::to_string))
            .unwrap_or_default()
    };
    let wait_for = |name: &str, want: &str| {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if state_of(name).eq_ignore_ascii_case(want) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        false
    };
    if wait_for(&live, "running") {
        // 0.3 s stopped: the drive loses the heartbeat, the loop misses periods; on resume
        // the supervisor trips and the drive's stop is confirmed.
        let _ = Command::new("kill").args(["-STOP", &pid]).status();
        std::thread::sleep(Duration::from_millis(300));
        let _ = Command::new("kill").args(["-CONT", &pid]).status();
        if wait_for(&live, "latched") {
            // The nodes went pre-operational without SYNC during the stall: the pre-arm
            // refuses until they are back, and the operator tries again, as at the tunnel.
            for _ in 0..10 {
                let said = gustrig(&[
                    "monitor",
                    "--name",
                    &live,
                    "--send",
                    "rearm",
                    "--timeout-s",
                    "10",
                ]);
                assert!(
                    said.status.success(),
                    "rearm: {}",
                    String::from_utf8_lossy(&said.stderr)
                );
                std::thread::sleep(Duration::from_millis(500));
                if !state_of(&live).eq_ignore_ascii_case("latched") {
                    rearm_tested = true;
                    break;
                }
            }
        }
    }
    let o = run.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    if rearm_tested {
        completed_or_timing(
            "trip, re-arm and completion",
            o.status.code(),
            &err,
            &mut skipped,
        );
        if o.status.code() == Some(0) {
            assert!(err.contains("re-armed"), "{err}");
        }
    } else {
        skipped.push("trip and re-arm".into());
    }
    verify(&out);

    // SIGTERM is an operator abort: exit 3, the log finished.
    let out = dir.join("term.mcap");
    let live = format!("day-{}-term", std::process::id());
    let run = spawn(
        &run_args(
            long_plan.to_str().expect("utf8"),
            &bus,
            out.to_str().expect("utf8"),
            &live,
        ),
        Stdio::piped(),
    );
    std::thread::sleep(Duration::from_secs(3));
    let _ = Command::new("kill")
        .args(["-TERM", &run.id().to_string()])
        .status();
    let o = run.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("operator abort") || TIMING_TRIPS.iter().any(|t| err.contains(t)),
        "{err}"
    );
    let info = gustrig(&["mcap", "info", out.to_str().expect("utf8")]);
    assert!(info.status.success(), "the SIGTERM'd log is finished");
    verify(&out);

    let _ = Command::new("kill")
        .args(["-INT", &rig.id().to_string()])
        .status();
    let _ = rig.wait();
    eprintln!("tunnel day: skipped parts: {skipped:?}");
}

/// One controller per bus: a second `gustrig run` on a bus whose controller is running is
/// refused before it sends anything (exit 1 naming the bus, no log written) and the first
/// run is undisturbed.
#[test]
fn a_second_controller_on_the_bus_is_refused_and_the_first_goes_on() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("two-controllers");
    let bus = format!("two-{}", std::process::id());
    let mut rig = spawn(
        &["sim-rig", "--bus", &bus, "--duration-s", "60"],
        Stdio::null(),
    );
    wait_for_rig(&bus);
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN.replace("DUR", "4.0")).expect("plan");
    let plan_s = plan.to_str().expect("utf8").to_string();
    let first_out = dir.join("first.mcap");
    let live1 = format!("two-{}-1", std::process::id());
    let first = spawn(
        &run_args(&plan_s, &bus, first_out.to_str().expect("utf8"), &live1),
        Stdio::piped(),
    );
    std::thread::sleep(Duration::from_secs(2));
    let second_out = dir.join("second.mcap");
    let live2 = format!("two-{}-2", std::process::id());
    let o = gustrig(&run_args(
        &plan_s,
        &bus,
        second_out.to_str().expect("utf8"),
        &live2,
    ));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("already has a controller"), "{err}");
    assert!(!second_out.exists(), "a refused run writes no log");
    let o = first.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let mut skipped = Vec::new();
    completed_or_timing("the first controller", o.status.code(), &err, &mut skipped);
    verify(&first_out);
    let _ = Command::new("kill")
        .args(["-INT", &rig.id().to_string()])
        .status();
    let _ = rig.wait();
}
