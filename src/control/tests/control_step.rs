//! The pure control step against a scripted set of nodes: plan progress, interlocks that stop
//! the excitation, and zero allocations per tick.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use gustrig_control::{
    ControlLimits, Controller, OperatorCommand, SupervisorState, TestPlan, TickInputs, Trip,
};
use gustrig_frames::{
    ChannelStatus, DaqSampleA, DaqSampleB, DriveCommand, DriveFaults, DriveState, DriveStatus,
    Frame, Heartbeat, NmtState, NodeId, RawFrame, TunnelStatus,
};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    // Only the measuring thread counts: the test harness runs other tests in parallel.
    static COUNT_HERE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}
// SAFETY: forwards to the system allocator; only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNT_HERE.with(|c| c.get()) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

const PLAN: &str = r#"
[plan]
name = "t"
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [12.5]
settle_s = 1.0
record_s = 2.0
"#;

fn limits() -> ControlLimits {
    ControlLimits {
        gust_frequency_ratio: 2.0,
        max_rsc_speed_rev_per_s: 22.0,
        max_tip_accel_mps2: 100.0,
        max_root_displacement_m: 0.04,
        stale_sample_ticks: 4,
        heartbeat_timeout_ticks: 64,
        drive_ack_timeout_ticks: 13,
        max_consecutive_overruns: 3,
        airspeed_limit_mps: 33.0,
        airspeed_tolerance_mps: 0.5,
        airspeed_timeout_ticks: 2560,
        stop_timeout_ticks: 512,
        stopped_speed_rev_per_s: 0.05,
        step_revision: gustrig_control::STEP_REVISION,
        send_tunnel_setpoint: false,
    }
}

/// Minimal scripted nodes: answer every SYNC, heartbeat every 25 ticks, follow commands.
struct Nodes {
    speed: f64,
    ack: u8,
    silent_drive: bool,
    tip_accel: f64,
    out: Vec<RawFrame>,
}

impl Nodes {
    fn react(&mut self, tick: u64, tx: &[Option<RawFrame>]) {
        self.out.clear();
        for f in tx.iter().flatten() {
            match Frame::decode(f).expect("controller frames decode") {
                Frame::Sync(s) => {
                    let ok = ChannelStatus::default();
                    self.out.push(
                        DaqSampleA {
                            sync_counter: s.sync_counter,
                            root_displacement_m: 0.001,
                            root_displacement_status: ok,
                            midspan_flap_accel_mps2: 1.0,
                            midspan_flap_accel_status: ok,
                            tip_flap_accel_mps2: self.tip_accel,
                            tip_flap_accel_status: ok,
                        }
                        .encode()
                        .expect("a"),
                    );
                    self.out.push(
                        DaqSampleB {
                            sync_counter: s.sync_counter,
                            tip_lag_accel_mps2: 0.1,
                            tip_lag_accel_status: ok,
                            body_flap_accel_mps2: 1.0,
                            body_flap_accel_status: ok,
                            gust_angle_rad: 0.0,
                            gust_angle_status: ok,
                            gust_probe_present: false,
                        }
                        .encode()
                        .expect("b"),
                    );
                    if !self.silent_drive {
                        self.out.push(
                            DriveStatus {
                                speed_rev_per_s: self.speed,
                                cylinder_angle_rad: 0.0,
                                state: if self.speed > 0.0 {
                                    DriveState::Running
                                } else {
                                    DriveState::Ready
                                },
                                faults: DriveFaults::default(),
                                command_counter_ack: self.ack,
                                sync_counter: s.sync_counter,
                            }
                            .encode()
                            .expect("drive"),
                        );
                    }
                    if s.sync_counter % 16 == 0 {
                        self.out.push(
                            TunnelStatus {
                                airspeed_mps: 18.5,
                                dynamic_pressure_pa: 209.6,
                                static_pressure_pa: 101_325.0,
                                temperature_k: 293.15,
                                airdata_fault: false,
                                sync_block: s.sync_counter / 16,
                            }
                            .encode()
                            .expect("tunnel"),
                        );
                    }
                }
                Frame::DriveCommand(DriveCommand {
                    enable,
                    quick_stop,
                    speed_setpoint_rev_per_s,
                    command_counter,
                }) if !self.silent_drive => {
                    self.ack = command_counter;
                    self.speed = if enable && !quick_stop {
                        speed_setpoint_rev_per_s
                    } else {
                        0.0
                    };
                }
                _ => {}
            }
        }
        if tick.is_multiple_of(25) {
            for n in [NodeId::Daq, NodeId::Drive, NodeId::Tunnel] {
                if n == NodeId::Drive && self.silent_drive {
                    continue;
                }
                self.out.push(
                    Heartbeat {
                        node: n,
                        state: NmtState::Operational,
                    }
                    .encode()
                    .expect("hb"),
                );
            }
        }
    }
}

fn run(
    nodes: &mut Nodes,
    c: &mut Controller,
    ticks: u64,
    fault_at: Option<FaultAt>,
) -> Vec<(u64, SupervisorState, bool, f64)> {
    run_with_logger(nodes, c, ticks, fault_at, u64::MAX)
}

/// As `run`, with the logger reporting a failure from tick `logger_fails_at` on.
fn run_with_logger(
    nodes: &mut Nodes,
    c: &mut Controller,
    ticks: u64,
    fault_at: Option<FaultAt>,
    logger_fails_at: u64,
) -> Vec<(u64, SupervisorState, bool, f64)> {
    let mut trace = Vec::new();
    let mut inbox: Vec<RawFrame> = Vec::with_capacity(64);
    for tick in 0..ticks {
        if let Some((t, f)) = fault_at
            && t == tick
        {
            f(nodes);
        }
        let op = if tick == 40 {
            OperatorCommand::Start
        } else {
            OperatorCommand::None
        };
        let out = c.step(&TickInputs {
            frames: &inbox,
            bus_events: &[],
            operator: op,
            overrun: false,
            logger_failed: tick >= logger_fails_at,
            clearance: None,
        });
        nodes.react(tick, &out.tx);
        inbox.clear();
        inbox.extend_from_slice(&nodes.out);
        trace.push((
            tick,
            out.record.state,
            out.record.cmd_enable,
            out.record.cmd_speed_rev_per_s,
        ));
    }
    trace
}

/// (tick, change to the scripted nodes) applied once.
type FaultAt = (u64, fn(&mut Nodes));

fn nodes() -> Nodes {
    Nodes {
        speed: 0.0,
        ack: 0,
        silent_drive: false,
        tip_accel: 2.0,
        out: Vec::with_capacity(16),
    }
}

#[test]
fn plan_runs_to_completion_with_the_right_drive_speed() {
    let plan = TestPlan::from_toml_str(PLAN, "t.toml").expect("plan");
    let mut c = Controller::new(&plan, limits());
    let mut n = nodes();
    let trace = run(&mut n, &mut c, 40 + 256 * 5, None);
    assert_eq!(c.state(), SupervisorState::Complete, "{:?}", c.trip());
    // 12.5 Hz gust at two gust cycles per revolution: 6.25 rev/s.
    assert!(trace.iter().any(|t| t.2 && (t.3 - 6.25).abs() < 1e-9));
    // Excitation off at the end.
    let last = trace.last().expect("trace");
    assert!(!last.2);
}

#[test]
fn tip_acceleration_over_limit_trips_and_stops_excitation_within_a_tick() {
    let plan = TestPlan::from_toml_str(PLAN, "t.toml").expect("plan");
    let mut c = Controller::new(&plan, limits());
    let mut n = nodes();
    let trace = run(
        &mut n,
        &mut c,
        40 + 256 * 3,
        Some((40 + 300, |n: &mut Nodes| n.tip_accel = 120.0)),
    );
    assert_eq!(c.trip(), Some(Trip::TipAccelLimit));
    let first_trip = trace
        .iter()
        .find(|t| matches!(t.1, SupervisorState::Aborting | SupervisorState::Latched))
        .expect("tripped");
    // The sample arrives the tick after the fault and the command of that same tick is off.
    assert!(first_trip.0 <= 40 + 302, "tripped at {}", first_trip.0);
    assert!(!first_trip.2, "excitation must be off in the tripping tick");
    // Never re-enabled while latched.
    assert!(trace.iter().filter(|t| t.0 >= first_trip.0).all(|t| !t.2));
    // Negative case: the same plan without the fault does not trip.
    let mut c = Controller::new(&plan, limits());
    run(&mut nodes(), &mut c, 40 + 256 * 3, None);
    assert_eq!(c.trip(), None);
}

/// No record means no valid test: a logger failure while the gust runs trips in that tick,
/// with the excitation off, and latches.
#[test]
fn a_logger_failure_trips_and_stops_excitation_in_the_same_tick() {
    let plan = TestPlan::from_toml_str(PLAN, "t.toml").expect("plan");
    let mut c = Controller::new(&plan, limits());
    let fails_at = 40 + 400;
    let trace = run_with_logger(&mut nodes(), &mut c, 40 + 256 * 3, None, fails_at);
    assert_eq!(c.trip(), Some(Trip::LoggerFailure));
    assert_eq!(c.state(), SupervisorState::Latched);
    let before = trace.iter().find(|t| t.0 == fails_at - 1).expect("tick");
    assert!(before.2, "the gust ran before the failure");
    let at = trace.iter().find(|t| t.0 == fails_at).expect("tick");
    assert!(
        matches!(at.1, SupervisorState::Aborting | SupervisorState::Latched) && !at.2,
        "tick of the failure: {at:?}"
    );
    assert!(trace.iter().filter(|t| t.0 >= fails_at).all(|t| !t.2));
}

#[test]
fn drive_silence_trips_on_heartbeat_or_ack() {
    let plan = TestPlan::from_toml_str(PLAN, "t.toml").expect("plan");
    let mut c = Controller::new(&plan, limits());
    let mut n = nodes();
    run(
        &mut n,
        &mut c,
        40 + 256 * 3,
        Some((40 + 400, |n: &mut Nodes| n.silent_drive = true)),
    );
    assert!(
        matches!(
            c.trip(),
            Some(Trip::HeartbeatLost { .. }) | Some(Trip::DriveAckTimeout)
        ),
        "{:?}",
        c.trip()
    );
}

/// One step with this thread's allocations counted: its outputs and how many it made.
fn counted_step(
    c: &mut Controller,
    frames: &[RawFrame],
    bus_events: &[gustrig_frames::BusEvent],
    operator: OperatorCommand,
) -> (gustrig_control::TickOutputs, usize) {
    let before = ALLOCS.load(Ordering::SeqCst);
    COUNT_HERE.with(|c| c.set(true));
    let out = c.step(&TickInputs {
        frames,
        bus_events,
        operator,
        overrun: false,
        logger_failed: false,
        clearance: None,
    });
    COUNT_HERE.with(|c| c.set(false));
    (out, ALLOCS.load(Ordering::SeqCst) - before)
}

#[test]
fn a_tick_allocates_nothing() {
    let plan = TestPlan::from_toml_str(PLAN, "t.toml").expect("plan");
    let mut c = Controller::new(&plan, limits());
    let mut n = nodes();
    let mut inbox: Vec<RawFrame> = Vec::with_capacity(64);
    let mut total = 0;
    for tick in 0..10_000u64 {
        let op = if tick == 40 {
            OperatorCommand::Start
        } else {
            OperatorCommand::None
        };
        let (out, allocs) = counted_step(&mut c, &inbox, &[], op);
        total += allocs;
        n.react(tick, &out.tx);
        inbox.clear();
        inbox.extend_from_slice(&n.out);
    }
    assert_eq!(total, 0, "allocations in 10 000 ticks");
}

/// Every kind of point, a prompt, a pause, bus events, a trip, its re-arm and an abort.
const BUSY_PLAN: &str = r#"
[plan]
name = "busy"
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [12.5, 20.0]
settle_s = 0.5
record_s = 1.0
[[point]]
kind = "hold"
duration_s = 0.5
prompt = "change the support"
[[point]]
kind = "sweep"
airspeed_mps = 18.5
f1_hz = 5.0
f2_hz = 20.0
period_s = 2.0
repeats = 2
[[point]]
kind = "static"
airspeed_mps = 18.5
settle_s = 0.5
record_s = 0.5
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [10.0]
settle_s = 1.0
record_s = 30.0
"#;

#[test]
fn no_path_of_the_step_allocates() {
    use gustrig_frames::BusEvent;
    let plan = TestPlan::from_toml_str(BUSY_PLAN, "busy.toml").expect("plan");
    let mut c = Controller::new(&plan, limits());
    let mut n = nodes();
    let mut inbox: Vec<RawFrame> = Vec::with_capacity(64);
    let mut total = 0;
    let mut seen_states = Vec::new();
    let mut segments = Vec::new();
    let mut tripped = false;
    for tick in 0..12_000u64 {
        let state = c.state();
        // The operator: start, a pause and its resume, the prompt's resume, a re-arm and a
        // new start after the trip, an abort at the end.
        let op = match tick {
            40 => OperatorCommand::Start,
            300 => OperatorCommand::Pause,
            400 => OperatorCommand::Resume,
            11_000 => OperatorCommand::Abort,
            _ if state == SupervisorState::Holding && tick.is_multiple_of(64) => {
                OperatorCommand::Resume
            }
            _ if state == SupervisorState::Latched && tick.is_multiple_of(256) => {
                OperatorCommand::Rearm
            }
            _ if state == SupervisorState::Safe && tripped && tick.is_multiple_of(256) => {
                OperatorCommand::Start
            }
            _ => OperatorCommand::None,
        };
        let events: &[BusEvent] = match tick {
            500 => &[BusEvent::ErrorWarning],
            520 => &[BusEvent::ErrorActive, BusEvent::ArbitrationLost],
            _ => &[],
        };
        // A tip acceleration over the limit in the last point, cleared a second later.
        if tick == 6_000 {
            n.tip_accel = 150.0;
        }
        if tick == 6_256 {
            n.tip_accel = 2.0;
        }
        let (out, allocs) = counted_step(&mut c, &inbox, events, op);
        total += allocs;
        tripped |= out.record.trip.is_some();
        if seen_states.last() != Some(&out.record.state) {
            seen_states.push(out.record.state);
        }
        if segments.last() != Some(&out.record.segment) {
            segments.push(out.record.segment);
        }
        n.react(tick, &out.tx);
        inbox.clear();
        inbox.extend_from_slice(&n.out);
    }
    assert_eq!(total, 0, "allocations over every path");
    // The run went where the test says it went, or the zero above proves little.
    for s in [
        SupervisorState::Running,
        SupervisorState::Holding,
        SupervisorState::Aborting,
        SupervisorState::Latched,
    ] {
        assert!(seen_states.contains(&s), "never {s:?}: {seen_states:?}");
    }
    assert!(tripped, "no trip: {seen_states:?}");
    for seg in 0..=4 {
        assert!(
            segments.contains(&seg),
            "segment {seg} never ran: {segments:?}"
        );
    }
}
