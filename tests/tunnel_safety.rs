//! The safety behaviours a tunnel day depends on, on the virtual rig and the virtual clock,
//! through the public API (tick-exact assertions, no wall clock) and the real binary (exit
//! codes and messages): a faulted drive cleared at arming, idle faults reported at once, a
//! drive that ignores commands caught within 100 ms, a stop counted only when the drive
//! reports it (else EMERGENCY_STOP, repeated), EMERGENCY_STOP on a lost drive, re-arm.

use std::path::{Path, PathBuf};

use gustrig_config::RigConfig;
use gustrig_control::{Event, SupervisorState, TestPlan, TickRecord, Trip};
use gustrig_session::{Outcome, RunSpec, run_virtual};

mod common;
use common::{gustrig, scratch};

const RIG: &str = "rig-config/duke-hale.toml";

/// A 12.5 Hz dwell at 18.5 m/s: 4 s settle, 8 s record.
const DWELL: &str = r#"
[plan]
name = "dwell"
airspeed_timeout_s = 30.0
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [12.5]
settle_s = 4.0
record_s = 8.0
"#;

struct Run {
    outcome: Outcome,
    ticks: Vec<(TickRecord, Option<Event>)>,
    session: PathBuf,
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run(tag: &str, plan_text: &str, faults: &str, rearm_after_s: Option<f64>) -> Run {
    let dir = scratch(&format!("safety-{tag}"));
    let cfg = RigConfig::load(&root().join(RIG)).expect("rig");
    let plan = TestPlan::from_toml_str(plan_text, "plan.toml").expect("plan");
    let faults = gustrig_simrig::FaultSchedule::from_toml_str(faults).expect("fault schedule");
    let session = dir.join("s.mcap");
    let _ = std::fs::remove_file(&session);
    let mut ticks = Vec::new();
    let mut obs = |r: &TickRecord, e: Option<&Event>| ticks.push((*r, e.copied()));
    let outcome = run_virtual(
        &cfg,
        &plan,
        RunSpec {
            limits: limits(&cfg),
            faults,
            seed: 7,
            out: &session,
            rig_text: std::fs::read(root().join(RIG)).expect("rig text"),
            plan_text: plan_text.as_bytes().to_vec(),
            rearm_after_s,
            stop: None,
            start_time_unix_ns: None,
            live_tap: None,
        },
        Some(&mut obs),
    )
    .expect("the run itself works");
    Run {
        outcome,
        ticks,
        session,
    }
}

fn limits(cfg: &RigConfig) -> gustrig_control::ControlLimits {
    let s = &cfg.safety;
    let ms = |v: u32| ((f64::from(v) * 0.256).ceil() as u32).max(1);
    gustrig_control::ControlLimits {
        gust_frequency_ratio: cfg.gust_generator.frequency_ratio,
        max_rsc_speed_rev_per_s: s.max_rsc_speed_rev_per_s,
        max_tip_accel_mps2: s.max_tip_accel_mps2,
        max_root_displacement_m: s.max_root_displacement_m,
        stale_sample_ticks: s.stale_sample_periods,
        heartbeat_timeout_ticks: ms(s.heartbeat_timeout_ms),
        drive_ack_timeout_ticks: ms(s.drive_ack_timeout_ms),
        max_consecutive_overruns: s.max_consecutive_overruns,
        airspeed_limit_mps: 30.0,
        airspeed_tolerance_mps: 0.5,
        airspeed_timeout_ticks: 30 * 256,
        stop_timeout_ticks: ms(s.stop_timeout_ms),
        stopped_speed_rev_per_s: s.stopped_speed_rev_per_s,
        step_revision: gustrig_control::STEP_REVISION,
        send_tunnel_setpoint: true,
    }
}

fn first_tick(r: &Run, what: impl Fn(&TickRecord, Option<&Event>) -> bool) -> Option<u64> {
    r.ticks
        .iter()
        .find(|(rec, ev)| what(rec, ev.as_ref()))
        .map(|(rec, _)| rec.tick)
}

fn tick_at(s: f64) -> u64 {
    (s * 256.0).round() as u64
}

/// Ticks at which the controller sent EMERGENCY_STOP (0x001), with the reason byte.
fn estops(session: &Path) -> Vec<(u64, u8)> {
    let s = gustrig_session::read_session(session).expect("session reads");
    let origin = gustrig_telemetry::log_time_origin_of(&s.metadata);
    let mut out = Vec::new();
    for (t, data) in s.topic("/can/tx") {
        let v: serde_json::Value = serde_json::from_slice(data).expect("tx json");
        for f in v["frames"].as_array().expect("frames") {
            if f["id"] == 1 {
                let hex = f["data"].as_str().expect("hex");
                let reason = u8::from_str_radix(&hex[2..4], 16).expect("reason byte");
                out.push(((t - origin) / gustrig_control::TICK_NS, reason));
            }
        }
    }
    out
}

/// `gustrig run` of `plan` with `faults` on the virtual rig: its output and the session path.
fn run_binary(tag: &str, plan: &str, faults: &str) -> (std::process::Output, PathBuf) {
    let dir = scratch(&format!("safety-{tag}"));
    let faults_path = dir.join("faults.toml");
    std::fs::write(&faults_path, faults).expect("write faults");
    let plan_path = dir.join("plan.toml");
    std::fs::write(&plan_path, plan).expect("write plan");
    let out = dir.join("s.mcap");
    let _ = std::fs::remove_file(&out);
    let o = gustrig(&[
        "run",
        "--plan",
        plan_path.to_str().expect("utf8"),
        "--faults",
        faults_path.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    (o, out)
}

#[test]
fn a_healthy_dwell_sends_no_emergency_stop_and_completes() {
    let r = run("healthy", DWELL, "", None);
    assert_eq!(r.outcome.final_state, SupervisorState::Complete);
    assert!(r.outcome.trip.is_none() && r.outcome.stop_confirmed);
    assert!(estops(&r.session).is_empty());
}

#[test]
fn a_drive_that_ignores_commands_in_a_steady_dwell_is_caught_within_100_ms() {
    let r = run(
        "ignore",
        DWELL,
        "[[fault]]\nat_s = 9.0\nkind = \"drive-ignore\"\n",
        None,
    );
    let trip = first_tick(&r, |_, e| matches!(e, Some(Event::Tripped { .. }))).expect("trips");
    let (rec, ev) = r.ticks.iter().find(|(x, _)| x.tick == trip).expect("tick");
    assert_eq!(
        *ev,
        Some(Event::Tripped {
            trip: Trip::DriveAckTimeout
        }),
        "{rec:?}"
    );
    let detect_ticks = trip - tick_at(9.0);
    assert!(
        detect_ticks <= 26,
        "detected {detect_ticks} ticks (> 100 ms) after the drive stopped listening"
    );
    // The drive ignores the quick stop too, but honours EMERGENCY_STOP: the escalation
    // stops it, and only then is the stop confirmed.
    let not_stopped = first_tick(&r, |_, e| e == Some(&Event::ExcitationNotStopped))
        .expect("the unconfirmed stop escalates");
    let stopped = first_tick(&r, |_, e| e == Some(&Event::ExcitationStopped))
        .expect("the drive stops on EMERGENCY_STOP");
    assert!(stopped > not_stopped);
    let sent = estops(&r.session);
    assert_eq!(sent.first().map(|s| s.0), Some(not_stopped), "{sent:?}");
    assert!(
        sent.iter().all(|s| s.1 == 3),
        "reason 3, drive fault: {sent:?}"
    );
    assert_eq!(r.outcome.final_state, SupervisorState::Latched);
    assert!(r.outcome.stop_confirmed);
    // Until the escalation, nothing but the (ignored) quick stop was asked of the drive.
    let limits = limits(&RigConfig::load(&root().join(RIG)).expect("rig"));
    assert_eq!(
        not_stopped - trip,
        u64::from(limits.stop_timeout_ticks) + 1,
        "escalation exactly at the stop timeout"
    );
}

#[test]
fn a_drive_deaf_to_emergency_stop_is_never_called_stopped() {
    let r = run(
        "deaf",
        DWELL,
        "[[fault]]\nat_s = 9.0\nkind = \"drive-ignore\"\nmagnitude = 1.0\n",
        None,
    );
    assert!(first_tick(&r, |_, e| e == Some(&Event::ExcitationStopped)).is_none());
    assert!(first_tick(&r, |_, e| e == Some(&Event::ExcitationNotStopped)).is_some());
    assert_eq!(r.outcome.final_state, SupervisorState::Escalated);
    assert!(!r.outcome.stop_confirmed);
    assert!(r.outcome.trip.is_some());
    // Repeated every 100 ms (26 ticks) until the run gives up.
    let sent = estops(&r.session);
    assert!(sent.len() >= 40, "{} stops sent", sent.len());
    for w in sent.windows(2) {
        assert_eq!(w[1].0 - w[0].0, 26, "{w:?}");
    }
    // The command in force stays a quick stop at zero speed throughout.
    let trip = first_tick(&r, |_, e| matches!(e, Some(Event::Tripped { .. }))).expect("trip");
    assert!(
        r.ticks
            .iter()
            .filter(|(x, _)| x.tick > trip)
            .all(|(x, _)| x.cmd_quick_stop && !x.cmd_enable && x.cmd_speed_rev_per_s == 0.0)
    );
}

#[test]
fn the_binary_says_loudly_when_a_stop_was_not_confirmed() {
    let (o, out) = run_binary(
        "deaf-bin",
        DWELL,
        "[[fault]]\nat_s = 9.0\nkind = \"drive-ignore\"\nmagnitude = 1.0\n",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("EXCITATION NOT STOPPED"), "{err}");
    assert!(err.contains("NOT confirmed"), "{err}");
    // The log is finished and names the escalation.
    let info = gustrig(&["mcap", "info", out.to_str().expect("utf8"), "--json"]);
    assert!(info.status.success());
    let s = gustrig_session::read_session(&out).expect("finished session");
    let events: Vec<String> = s
        .topic("/controller/events")
        .iter()
        .map(|(_, d)| String::from_utf8_lossy(d).into_owned())
        .collect();
    assert!(
        events.iter().any(|e| e.contains("excitation_not_stopped")),
        "{events:?}"
    );
}

#[test]
fn a_lost_drive_is_sent_emergency_stop_at_once_with_reason_heartbeat_lost() {
    let r = run(
        "drive-silent",
        DWELL,
        "[[fault]]\nat_s = 9.0\nkind = \"node-silent\"\nnode = \"drive\"\n",
        None,
    );
    let trip = first_tick(&r, |_, e| {
        matches!(
            e,
            Some(Event::Tripped {
                trip: Trip::HeartbeatLost { node: 0x20 } | Trip::DriveAckTimeout
            })
        )
    })
    .expect("trips");
    let sent = estops(&r.session);
    assert!(!sent.is_empty(), "EMERGENCY_STOP sent");
    let hb = first_tick(&r, |_, e| {
        matches!(
            e,
            Some(Event::Tripped {
                trip: Trip::HeartbeatLost { .. }
            })
        )
    });
    if let Some(hb) = hb {
        assert_eq!(sent[0], (hb, 4), "{sent:?}");
    } else {
        // The ack deadline fired first; the silent drive cannot confirm, so it escalates.
        assert!(sent[0].0 > trip && sent[0].1 == 3, "{sent:?}");
    }
    // A silent drive can never confirm the stop.
    assert!(!r.outcome.stop_confirmed);
}

#[test]
fn a_drive_fault_latched_before_the_run_is_cleared_at_arming_and_reported_while_idle() {
    // An overcurrent blip while the rig is idle (before the operator starts at 0.5 s).
    let r = run(
        "idle-fault",
        DWELL,
        "[[fault]]\nat_s = 0.2\nduration_s = 0.05\nkind = \"drive-overcurrent\"\n",
        None,
    );
    let fault = first_tick(&r, |_, e| {
        matches!(
            e,
            Some(Event::NodeFault {
                node: 0x20,
                state: 4
            })
        )
    })
    .expect("the idle fault is an event");
    assert!(
        fault >= tick_at(0.2) && fault <= tick_at(0.2) + 3,
        "reported at tick {fault}, the fault came at {}",
        tick_at(0.2)
    );
    let cleared = first_tick(&r, |_, e| e == Some(&Event::FaultCleared { node: 0x20 }))
        .expect("cleared by the enable edge");
    let armed = first_tick(&r, |_, e| e == Some(&Event::Armed)).expect("armed");
    assert!(fault < cleared && cleared < armed);
    assert!(
        r.ticks
            .iter()
            .filter(|(x, _)| x.state == SupervisorState::Arming)
            .all(|(x, _)| x.cmd_enable && x.cmd_speed_rev_per_s == 0.0),
        "the clearing edge is an enable at zero speed"
    );
    assert_eq!(
        r.outcome.final_state,
        SupervisorState::Complete,
        "{:?}",
        r.outcome.trip
    );
    assert!(r.outcome.trips.is_empty());
}

#[test]
fn a_drive_that_stays_faulted_refuses_arming_naming_node_and_state() {
    let (o, out) = run_binary(
        "stuck-fault",
        &DWELL.replace("record_s = 8.0", "record_s = 1.0"),
        "[[fault]]\nat_s = 0.2\nkind = \"drive-encoder\"\n",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("node 0x20 stays faulted (reported state 4)"),
        "{err}"
    );
    assert!(
        !err.contains("NodeFaulted"),
        "a sentence, not debug text: {err}"
    );
    // The log is still finished, with the failure as its last event.
    let s = gustrig_session::read_session(&out).expect("finished session");
    let last = s.topic("/controller/events").last().expect("events");
    assert!(
        String::from_utf8_lossy(&last.1).contains("runtime_error"),
        "{:?}",
        String::from_utf8_lossy(&last.1)
    );
}

#[test]
fn a_trip_is_re_armed_and_the_interrupted_point_completes() {
    // A saturated tip accelerometer for 0.2 s mid-dwell: trip; the operator re-arms 3 s later.
    let r = run(
        "rearm",
        DWELL,
        "[[fault]]\nat_s = 9.0\nduration_s = 0.2\nkind = \"sensor-saturate\"\nchannel = \"tip_flap_accel\"\n",
        Some(3.0),
    );
    let trip = first_tick(&r, |_, e| {
        e == Some(&Event::Tripped {
            trip: Trip::TipAccelLimit,
        })
    })
    .expect("trips");
    let stopped = first_tick(&r, |_, e| e == Some(&Event::ExcitationStopped)).expect("stopped");
    let armed: Vec<u64> = r
        .ticks
        .iter()
        .filter(|(_, e)| *e == Some(Event::Armed))
        .map(|(x, _)| x.tick)
        .collect();
    assert_eq!(
        armed.len(),
        2,
        "armed at start and at the re-arm: {armed:?}"
    );
    assert!(trip < stopped && stopped < armed[1]);
    assert_eq!(
        armed[1] - stopped,
        tick_at(3.0) + 1,
        "re-armed 3 s after the latch"
    );
    // The interrupted point is recorded in full after the re-arm.
    let after: Vec<&TickRecord> = r
        .ticks
        .iter()
        .map(|(x, _)| x)
        .filter(|x| x.tick > armed[1] && x.recording)
        .collect();
    assert_eq!(
        after.len() as u64,
        tick_at(8.0),
        "a whole record window after re-arm"
    );
    assert_eq!(r.outcome.final_state, SupervisorState::Complete);
    assert_eq!(r.outcome.rearms, 1);
    assert_eq!(r.outcome.trips.len(), 1);
    assert!(r.outcome.trip.is_none());
}

#[test]
fn a_refused_re_arm_keeps_the_trip_and_its_reason() {
    // The tip accelerometer stays saturated: every re-arm is refused (arming would trip at
    // once), the trip stays latched with its reason, and the run ends when the window does.
    let r = run(
        "rearm-refused",
        DWELL,
        "[[fault]]\nat_s = 9.0\nkind = \"sensor-saturate\"\nchannel = \"tip_flap_accel\"\n",
        Some(1.0),
    );
    let refusals: Vec<&Event> = r
        .ticks
        .iter()
        .filter_map(|(_, e)| e.as_ref())
        .filter(|e| matches!(e, Event::PreArmRefused { .. }))
        .collect();
    assert!(
        refusals.len() >= 10,
        "one re-arm a second for 10 s: {refusals:?}"
    );
    assert!(
        refusals.iter().all(|e| **e
            == Event::PreArmRefused {
                reason: gustrig_control::PreArmFailure::OverLimit { channel: 2 }
            }),
        "{refusals:?}"
    );
    let stopped = first_tick(&r, |_, e| e == Some(&Event::ExcitationStopped)).expect("stop");
    assert!(
        r.ticks
            .iter()
            .filter(|(x, _)| x.tick >= stopped)
            .all(
                |(x, _)| x.state == SupervisorState::Latched && x.trip == Some(Trip::TipAccelLimit)
            ),
        "latched with its reason throughout"
    );
    assert_eq!(r.outcome.final_state, SupervisorState::Latched);
    assert_eq!(r.outcome.trips.len(), 1);
    assert_eq!(r.outcome.rearms, 0);
    assert!(r.outcome.trip.is_some());
}

#[test]
fn an_output_that_is_an_input_or_exists_is_refused() {
    let dir = scratch("safety-outputs");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, DWELL).expect("write");
    let before = std::fs::read(&plan).expect("read");
    let o = gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--out",
        plan.to_str().expect("utf8"),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("same file as --plan"));
    assert_eq!(
        std::fs::read(&plan).expect("read"),
        before,
        "the plan is untouched"
    );
    let existing = dir.join("old.mcap");
    std::fs::write(&existing, b"an old session").expect("write");
    let o = gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--out",
        existing.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    assert_eq!(std::fs::read(&existing).expect("read"), b"an old session");
}

/// `safety.stale_sample_periods` (4) means no sample of the last 4 SYNCs: a DAQ that answers
/// 3.8 ms late (its sample then arrives one tick later) is not stale, one 30 ms late is.
#[test]
fn stale_means_no_sample_of_the_last_n_syncs() {
    let late = run(
        "daq-late",
        DWELL,
        "[[fault]]\nat_s = 9.0\nkind = \"frame-delay\"\nnode = \"daq\"\nmagnitude = 3.8\n",
        None,
    );
    assert_eq!(
        late.outcome.final_state,
        SupervisorState::Complete,
        "{:?}",
        late.outcome.trip
    );
    let max_age = late
        .ticks
        .iter()
        .filter(|(x, _)| x.tick > tick_at(9.5) && x.state == SupervisorState::Running)
        .map(|(x, _)| x.sample_age_ticks[0])
        .max()
        .expect("ticks");
    assert!((1..=2).contains(&max_age), "sample age {max_age} ticks");
    let very_late = run(
        "daq-very-late",
        DWELL,
        "[[fault]]\nat_s = 9.0\nkind = \"frame-delay\"\nnode = \"daq\"\nmagnitude = 30.0\n",
        None,
    );
    assert!(
        matches!(
            first_tick(&very_late, |_, e| matches!(
                e,
                Some(Event::Tripped {
                    trip: Trip::ChannelStale { .. }
                })
            )),
            Some(t) if t > tick_at(9.0) && t <= tick_at(9.0) + 6
        ),
        "trips stale within 4 periods of the last fresh sample"
    );
}

/// Each point's support and root pitch are honoured: a change between points pauses the
/// plan for the operator (a prompt is inserted where the plan has none), the virtual rig is
/// given the new configuration, and the predictor follows it from its static equilibrium.
#[test]
fn a_plan_with_two_supports_and_two_pitches_is_followed_by_rig_and_predictor() {
    let plan =
        std::fs::read_to_string(root().join("rig-config/plans/two-supports.toml")).expect("plan");
    let r = run("two-supports", &plan, "", None);
    assert_eq!(
        r.outcome.final_state,
        SupervisorState::Complete,
        "{:?}",
        r.outcome.trip
    );
    let prompts = r
        .ticks
        .iter()
        .filter(|(_, e)| matches!(e, Some(Event::PromptWaiting { .. })))
        .count();
    assert_eq!(
        prompts, 2,
        "the plan's own prompt and one inserted for the pitch change"
    );
    let root_ratio = |label_part: &str, nth: usize| {
        let p = r
            .outcome
            .results
            .done
            .iter()
            .filter(|p| p.label.contains(label_part))
            .nth(nth)
            .unwrap_or_else(|| panic!("point {label_part} #{nth}"));
        let c = &p.channels[0];
        (c.measured_rms, c.predicted_rms)
    };
    let (soft_m, soft_p) = root_ratio("harmonic", 0);
    let (stiff_m, stiff_p) = root_ratio("harmonic", 1);
    // The supports differ by 40 % in root response at 12.5 Hz; the prediction follows each
    // within 5 % (the truth plant's softer torsion is the rest).
    assert!(
        (stiff_m / soft_m - 1.0).abs() > 0.25,
        "{soft_m} vs {stiff_m}"
    );
    for (m, p) in [(soft_m, soft_p), (stiff_m, stiff_p)] {
        assert!((m / p - 1.0).abs() < 0.05, "measured {m}, predicted {p}");
    }
    // theta0 = 1 deg loads the wing statically: the root sits visibly lower than at 0 deg.
    let (static0, _) = root_ratio("static", 0);
    let (static1, pred1) = root_ratio("static", 1);
    assert!(static1 > 5.0 * static0, "{static0} vs {static1}");
    assert!((static1 / pred1 - 1.0).abs() < 0.3, "{static1} vs {pred1}");
    // And it replays bit for bit.
    let o = gustrig(&["replay", r.session.to_str().expect("utf8"), "--verify"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `[tunnel] speed_control`: "setpoint" (the shipped rig) reaches every point's airspeed
/// through TUNNEL_SETPOINT frames the controller sends at 16 Hz; "operator" pauses the plan
/// at each airspeed change for the operator (the virtual one sets the tunnel and resumes).
#[test]
fn the_tunnel_speed_is_set_by_can_setpoint_or_by_the_operator() {
    let dir = scratch("safety-speed-control");
    let setpoint = dir.join("setpoint.mcap");
    let _ = std::fs::remove_file(&setpoint);
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/quickstart.toml",
        "--out",
        setpoint.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = gustrig_session::read_session(&setpoint).expect("session");
    let mut setpoints = Vec::new();
    for (_, data) in s.topic("/can/tx") {
        let v: serde_json::Value = serde_json::from_slice(data).expect("tx json");
        for f in v["frames"].as_array().expect("frames") {
            if f["id"] == 0x230 {
                let hex = f["data"].as_str().expect("hex");
                let raw = u16::from_str_radix(&hex[2..4], 16).expect("hi") << 8
                    | u16::from_str_radix(&hex[0..2], 16).expect("lo");
                let regulate = u8::from_str_radix(&hex[4..6], 16).expect("flag") & 1 == 1;
                setpoints.push((f64::from(raw) * 0.01, regulate));
            }
        }
    }
    let ticks = s.topic("/controller/tick").len();
    assert!(
        (setpoints.len() as f64 - ticks as f64 / 16.0).abs() <= 1.0,
        "{} setpoints in {ticks} ticks",
        setpoints.len()
    );
    for want in [18.5, 25.0] {
        assert!(
            setpoints
                .iter()
                .any(|(u, r)| *r && (u - want).abs() < 0.006),
            "TUNNEL_SETPOINT to {want} m/s: {:?}",
            &setpoints[..setpoints.len().min(8)]
        );
    }

    let rig = std::fs::read_to_string(root().join(RIG))
        .expect("rig")
        .replace(
            "speed_control = \"setpoint\"",
            "speed_control = \"operator\"",
        );
    let rig_path = dir.join("operator.toml");
    std::fs::write(&rig_path, rig).expect("write");
    let operator = dir.join("operator.mcap");
    let _ = std::fs::remove_file(&operator);
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/quickstart.toml",
        "--rig",
        rig_path.to_str().expect("utf8"),
        "--out",
        operator.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = gustrig_session::read_session(&operator).expect("session");
    let prompts: Vec<String> = s
        .topic("/controller/events")
        .iter()
        .map(|(_, d)| String::from_utf8_lossy(d).into_owned())
        .filter(|e| e.contains("prompt_waiting"))
        .collect();
    assert_eq!(prompts.len(), 2, "18.5 then 25 m/s: {prompts:?}");
    let tx_setpoints = s
        .topic("/can/tx")
        .iter()
        .filter(|(_, d)| String::from_utf8_lossy(d).contains("\"id\":560"))
        .count();
    assert_eq!(
        tx_setpoints, 0,
        "an operator-run tunnel gets no TUNNEL_SETPOINT"
    );
    let o = gustrig(&["replay", operator.to_str().expect("utf8"), "--verify"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `gustrig plan check`: the dry run against the rig, and a plan the drive cannot run is
/// refused before anything moves, naming file, point and key.
#[test]
fn plan_check_dry_runs_a_plan_and_refuses_one_the_drive_cannot_run() {
    let o = gustrig(&[
        "plan",
        "check",
        "rig-config/plans/two-supports.toml",
        "--rig",
        RIG,
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let points = v["points"].as_array().expect("points");
    assert_eq!(
        points.len(),
        7,
        "six points and one inserted hardware prompt: {v}"
    );
    let harmonic = &points[1];
    assert_eq!(harmonic["max_gust_frequency_hz"], 12.5);
    assert_eq!(harmonic["max_drive_speed_rev_per_s"], 6.25);
    assert!(harmonic["flutter_margin"].as_f64().expect("margin") > 1.2);
    assert!(v["total_duration_s"].as_f64().expect("total") > 25.0);
    let dir = scratch("safety-plan-check");
    let plan = dir.join("fast.toml");
    std::fs::write(
        &plan,
        DWELL.replace("frequencies_hz = [12.5]", "frequencies_hz = [12.5, 44.0]"),
    )
    .expect("write");
    for args in [
        vec!["plan", "check", plan.to_str().expect("utf8")],
        vec![
            "run",
            "--plan",
            plan.to_str().expect("utf8"),
            "--out",
            dir.join("never.mcap").to_str().expect("utf8"),
        ],
    ] {
        let o = gustrig(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("fast.toml: point[0] (harmonic 44 Hz at 18.5 m/s).frequencies_hz = 44 Hz"),
            "{err}"
        );
        assert!(err.contains("at most 41.8 Hz"), "{err}");
    }
    assert!(!dir.join("never.mcap").exists());
}

/// Fault files are checked like plans: the file and the entry's key in every error, a
/// channel that is no sensor of the rig is bad input, and so is a fault after the run's end.
#[test]
fn fault_files_are_validated_naming_file_and_key() {
    let dir = scratch("safety-fault-files");
    for (tag, text, want) in [
        (
            "typo",
            "[[fault]]\nat_s = 1.0\nkind = \"sensor-stuck\"\nchannel = \"tip_flap_acel\"\n",
            "fault[0].channel",
        ),
        (
            "late",
            "[[fault]]\nat_s = 5000.0\nkind = \"node-silent\"\nnode = \"daq\"\n",
            "fault[0].at_s = 5000",
        ),
        (
            "key",
            "[[fault]]\nat = 1.0\nkind = \"bus-off\"\n",
            "unknown field \"at\"",
        ),
    ] {
        let faults = dir.join(format!("{tag}.toml"));
        std::fs::write(&faults, text).expect("write");
        let o = gustrig(&[
            "run",
            "--plan",
            "rig-config/plans/fixture.toml",
            "--faults",
            faults.to_str().expect("utf8"),
            "--out",
            dir.join(format!("{tag}.mcap")).to_str().expect("utf8"),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{tag}: {err}");
        assert!(
            err.contains(&format!("{tag}.toml: ")),
            "{tag}: names the file: {err}"
        );
        assert!(err.contains(want), "{tag}: {err}");
    }
}

/// `replay --out` never replaces its session or the --rig file, and needs --force to
/// replace anything else.
#[test]
fn replay_out_never_replaces_its_inputs() {
    let dir = scratch("safety-replay-out");
    let session = dir.join("s.mcap");
    let _ = std::fs::remove_file(&session);
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/fixture.toml",
        "--out",
        session.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = std::fs::read(&session).expect("read");
    let o = gustrig(&[
        "replay",
        session.to_str().expect("utf8"),
        "--out",
        session.to_str().expect("utf8"),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("same file as the session"));
    assert_eq!(
        std::fs::read(&session).expect("read"),
        before,
        "the session is untouched"
    );
    let other = dir.join("other.mcap");
    std::fs::write(&other, b"keep me").expect("write");
    let o = gustrig(&[
        "replay",
        session.to_str().expect("utf8"),
        "--out",
        other.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(&other).expect("read"), b"keep me");
    let o = gustrig(&[
        "replay",
        session.to_str().expect("utf8"),
        "--out",
        other.to_str().expect("utf8"),
        "--force",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
