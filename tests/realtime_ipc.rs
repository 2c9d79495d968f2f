//! End-to-end on the real clock: `gustrig run --backend sim-ipc` drives a `gustrig sim-rig`
//! process over iceoryx2, and a `kill -9` mid-plan leaves a recoverable session. Timing on
//! this machine is noisy, so these runs use the shipped rig with timing limits no scheduling
//! stall reaches (`common::spawn_relaxed_sim_rig`; the timing trips have their own tests on the
//! virtual clock and in the tunnel day): every outcome is asserted, none is accepted as "a
//! timing trip, perhaps".

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{gustrig, real_clock_run, scratch, spawn_gustrig, spawn_relaxed_sim_rig};

fn spawn(args: &[&str]) -> Child {
    spawn_gustrig(args, Stdio::null())
}

fn ticks_in(path: &std::path::Path) -> (u64, u64) {
    let s =
        gustrig_session::read_session(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let ticks = s.topic("/controller/tick");
    let span = match (ticks.first(), ticks.last()) {
        (Some(a), Some(b)) => b.0 - a.0,
        _ => 0,
    };
    (ticks.len() as u64, span)
}

const PLAN: &str = "[plan]\nname = \"rt\"\nairspeed_tolerance_mps = 0.6\n[[point]]\nkind = \"harmonic\"\nairspeed_mps = 18.5\nfrequencies_hz = [12.5]\nsettle_s = 1.0\nrecord_s = DUR\n";

/// The two real-clock tests must not compete for the two cores with each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn real_clock_run_against_a_rig_process() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("rt");
    let bus = format!("rt-{}", std::process::id());
    let (mut rig, rig_s) = spawn_relaxed_sim_rig(&dir, &bus, "30");
    let rig_s = rig_s.as_str();
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN.replace("DUR", "2.0")).expect("plan");
    let out = dir.join("rt.mcap");
    let mut args = real_clock_run(plan.to_str().expect("utf8"), &bus);
    args.extend([
        "--rig",
        rig_s,
        "--no-flutter-check",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let o = gustrig(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(stdout.contains("tick lateness p50"), "{stdout}");
    let (n, span) = ticks_in(&out);
    assert!(n > 10, "{n} ticks logged");
    assert_eq!(
        span,
        (n - 1) * 3_906_250,
        "ticks are contiguous on the 256 Hz grid"
    );
    unpacked_ticks_keep_their_logged_times(&dir, &out);
    let _ = Command::new("kill")
        .args(["-INT", &rig.id().to_string()])
        .status();
    let _ = rig.wait();
}

/// `mcap unpack` of a real-clock session: every per-tick record (tick, prediction, frames) is
/// logged at its tick's time in the file (`/controller/signals`, the loop's SYNC time on the
/// Unix epoch), not at origin + tick x period.
fn unpacked_ticks_keep_their_logged_times(dir: &std::path::Path, session: &std::path::Path) {
    let flat = dir.join("unpacked.mcap");
    let o = gustrig(&[
        "mcap",
        "unpack",
        session.to_str().expect("utf8"),
        "--out",
        flat.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = gustrig_telemetry::read_messages(&flat).expect("read the copy");
    let signals = m.topic("/controller/signals");
    let origin = gustrig_telemetry::log_time_origin_of(&m.metadata);
    for topic in ["/controller/tick", "/predictor/prediction", "/can/rx"] {
        let msgs = m.topic(topic);
        assert_eq!(msgs.len(), signals.len(), "{topic}: one message per tick");
        let mut off_grid = 0;
        for ((lt, _), (st, _)) in msgs.iter().zip(signals) {
            assert_eq!(lt, st, "{topic}: logged at its tick's time");
            off_grid += usize::from(!(lt - origin).is_multiple_of(3_906_250));
        }
        // The real clock's SYNC times are not exactly on the 256 Hz grid.
        assert!(off_grid > 0, "{topic}: every time on the grid");
    }
}

#[test]
fn kill_9_mid_plan_leaves_a_recoverable_session() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("kill9");
    let bus = format!("k9-{}", std::process::id());
    let (mut rig, rig_s) = spawn_relaxed_sim_rig(&dir, &bus, "60");
    let rig_s = rig_s.as_str();
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN.replace("DUR", "30.0")).expect("plan");
    let out = dir.join("killed.mcap");
    let mut run = spawn(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--rig",
        rig_s,
        "--backend",
        "sim-ipc",
        "--bus",
        &bus,
        "--clock",
        "real",
        "--no-flutter-check",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    std::thread::sleep(Duration::from_secs(4));
    // The 31 s plan is still running (no timing limit can end it): SIGKILL it, so no
    // finish(), no summary, a torn last chunk.
    let state = run.try_wait();
    assert!(
        matches!(state, Ok(None)),
        "the run ended before the kill: {state:?}"
    );
    let _ = run.kill();
    let _ = run.wait();
    let fixed = dir.join("fixed.mcap");
    let o = gustrig(&[
        "recover",
        out.to_str().expect("utf8"),
        "-o",
        fixed.to_str().expect("utf8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    // A torn file recovers as a partial result.
    assert_eq!(o.status.code(), Some(3), "recover: {err}");
    let (n, span) = ticks_in(&fixed);
    // Chunks close every second of log time, so all but about the last second survives.
    assert!(n > 128, "only {n} ticks recovered after kill -9");
    assert_eq!(span, (n - 1) * 3_906_250, "recovered ticks are contiguous");
    let _ = Command::new("kill")
        .args(["-INT", &rig.id().to_string()])
        .status();
    let _ = rig.wait();
}

/// `gustrig monitor` in a third process: it attaches (more than once), reads the live status,
/// pauses the run over the request channel, and aborts it; the run ends as an operator abort.
/// Deterministic on a loaded machine: the rig's timing limits are relaxed (the loop's timing
/// trips have their own tests), so every branch is asserted on every run.
#[test]
fn monitor_attaches_pauses_and_aborts_a_real_clock_run() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("monitor");
    let id = std::process::id();
    let (bus, live) = (format!("mon-{id}"), format!("live-{id}"));
    let (mut rig, rig_s) = spawn_relaxed_sim_rig(&dir, &bus, "90");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN.replace("DUR", "60.0")).expect("plan");
    let out = dir.join("mon.mcap");
    let dump = dir.join("mon.log");
    let mut run = spawn(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--rig",
        &rig_s,
        "--backend",
        "sim-ipc",
        "--bus",
        &bus,
        "--clock",
        "real",
        "--no-flutter-check",
        "--live-name",
        &live,
        "--candump",
        dump.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    // Poll until the run publishes and is running (or has ended on a timing trip).
    let t0 = Instant::now();
    let mut status = serde_json::Value::Null;
    while t0.elapsed() < Duration::from_secs(30) {
        if matches!(run.try_wait(), Ok(Some(_))) {
            break;
        }
        let o = gustrig(&["monitor", "--name", &live, "--once", "--json"]);
        if o.status.success() {
            status = serde_json::from_slice(&o.stdout).expect("status json");
            if status["state"] == "Running" {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(30));
    }
    let run_out = |mut run: Child| {
        let t0 = Instant::now();
        while matches!(run.try_wait(), Ok(None)) && t0.elapsed() < Duration::from_secs(30) {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = run.kill();
        run.wait_with_output().expect("run output")
    };
    if status["state"] != "Running" {
        let o = run_out(run);
        let _ = rig.kill();
        let _ = rig.wait();
        panic!(
            "the run never reached Running ({status}): {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    assert_eq!(status["points"], 1);
    assert_eq!(status["channels"].as_array().map(Vec::len), Some(6));
    assert_eq!(status["channels"][0]["name"], "root_displacement_m");
    assert!(
        status["airspeed_mps"].as_f64().is_some_and(|u| u > 10.0),
        "{status}"
    );
    assert!(
        status["eta_s"].as_f64().is_some_and(|e| e > 0.0),
        "{status}"
    );

    let pause = gustrig(&["monitor", "--name", &live, "--send", "pause"]);
    let abort = gustrig(&["monitor", "--name", &live, "--send", "abort"]);
    let o = run_out(run);
    let err = String::from_utf8_lossy(&o.stderr);
    let said = String::from_utf8_lossy(&pause.stdout);
    assert!(
        pause.status.success() && said.contains("accepted"),
        "{said}"
    );
    assert!(
        abort.status.success(),
        "{}",
        String::from_utf8_lossy(&abort.stderr)
    );
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("operator abort"), "{err}");
    // The capture has candump's 6 fractional digits on every line (can-utils reads 6), and
    // the received frames carry their own arrival times, not their tick's.
    let capture = std::fs::read_to_string(&dump).expect("capture");
    let stamps: Vec<&str> = capture
        .lines()
        .filter_map(|l| l.strip_prefix('(')?.split_once(')').map(|(t, _)| t))
        .collect();
    assert!(!stamps.is_empty());
    for t in &stamps {
        assert_eq!(
            t.split_once('.').map(|(_, f)| f.len()),
            Some(6),
            "timestamp {t} in {capture:.300}"
        );
    }
    let distinct: std::collections::BTreeSet<&str> = stamps.iter().copied().collect();
    assert!(
        distinct.len() > stamps.len() / 3,
        "{} distinct times for {} frames",
        distinct.len(),
        stamps.len()
    );
    // The candump capture beside the log decodes with the DBC's messages.
    let o = gustrig(&["can", "decode", dump.to_str().expect("utf8")]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        text.contains("DAQ_SAMPLE_A") && text.contains("SYNC"),
        "{text:.400}"
    );
    let _ = Command::new("kill")
        .args(["-INT", &rig.id().to_string()])
        .status();
    let _ = rig.wait();
    // Nobody publishes under the name any more: a clear error, exit 1.
    let o = gustrig(&["monitor", "--name", &live, "--once"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no gustrig run is publishing"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
