//! The control step's side of the live flutter clearance, against scripted nodes whose tunnel
//! follows the step's target airspeed: steps advance only on a verdict for the step waited at
//! and inside the schedule; an `Ask` holds for the operator; low damping and a missing verdict
//! trip; a stop ends the point normally; the airspeed interlock follows what was cleared.

use gustrig_control::step::CLEARANCE_VERDICT_TICKS;
use gustrig_control::{
    ClearanceStop, ClearanceVerdict, ControlLimits, Controller, Event, OperatorCommand, Phase,
    SupervisorState, TestPlan, TickInputs, TickRecord, Trip,
};
use gustrig_frames::{
    ChannelStatus, DaqSampleA, DaqSampleB, DriveCommand, DriveFaults, DriveState, DriveStatus,
    Frame, Heartbeat, NmtState, NodeId, RawFrame, TunnelStatus,
};

/// Counts allocations made on the measuring thread while it is inside the step.
struct Counting;
static ALLOCS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
thread_local! {
    static COUNT_HERE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}
// SAFETY: forwards to the system allocator; only counts.
#[allow(unsafe_code)]
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        if COUNT_HERE.with(|c| c.get()) {
            ALLOCS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

const PLAN: &str = r#"
[plan]
name = "c"
airspeed_tolerance_mps = 0.5
[[point]]
kind = "clearance"
start_airspeed_mps = 20.0
max_airspeed_mps = 30.0
step_mps = 3.0
min_step_mps = 0.5
f1_hz = 15.0
f2_hz = 38.0
period_s = 1.0
settle_periods = 1
record_periods = 2
[[point]]
kind = "static"
airspeed_mps = 18.0
record_s = 1.0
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
        // The static rule allows 24 m/s: the clearance goes past it only as far as cleared.
        airspeed_limit_mps: 24.0,
        airspeed_tolerance_mps: 0.5,
        airspeed_timeout_ticks: 2560,
        stop_timeout_ticks: 512,
        stopped_speed_rev_per_s: 0.05,
        step_revision: gustrig_control::STEP_REVISION,
        send_tunnel_setpoint: true,
    }
}

/// Nodes that answer every SYNC; the tunnel reports `airspeed`.
struct Rig {
    speed: f64,
    ack: u8,
    airspeed: f64,
    out: Vec<RawFrame>,
}

impl Rig {
    fn react(&mut self, tick: u64, tx: &[Option<RawFrame>]) {
        self.out.clear();
        let ok = ChannelStatus::default();
        for f in tx.iter().flatten() {
            match Frame::decode(f).expect("controller frames decode") {
                Frame::Sync(s) => {
                    let a = DaqSampleA {
                        sync_counter: s.sync_counter,
                        root_displacement_m: 0.001,
                        root_displacement_status: ok,
                        midspan_flap_accel_mps2: 1.0,
                        midspan_flap_accel_status: ok,
                        tip_flap_accel_mps2: 2.0,
                        tip_flap_accel_status: ok,
                    };
                    let b = DaqSampleB {
                        sync_counter: s.sync_counter,
                        tip_lag_accel_mps2: 0.1,
                        tip_lag_accel_status: ok,
                        body_flap_accel_mps2: 1.0,
                        body_flap_accel_status: ok,
                        gust_angle_rad: 0.0,
                        gust_angle_status: ok,
                        gust_probe_present: false,
                    };
                    let d = DriveStatus {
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
                    };
                    self.out.push(a.encode().expect("a"));
                    self.out.push(b.encode().expect("b"));
                    self.out.push(d.encode().expect("d"));
                    if s.sync_counter % 16 == 0 {
                        let t = TunnelStatus {
                            airspeed_mps: self.airspeed,
                            dynamic_pressure_pa: 0.6 * self.airspeed * self.airspeed,
                            static_pressure_pa: 101_325.0,
                            temperature_k: 293.15,
                            airdata_fault: false,
                            sync_block: s.sync_counter / 16,
                        };
                        self.out.push(t.encode().expect("t"));
                    }
                }
                Frame::DriveCommand(DriveCommand {
                    enable,
                    quick_stop,
                    speed_setpoint_rev_per_s,
                    command_counter,
                }) => {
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
                let hb = Heartbeat {
                    node: n,
                    state: NmtState::Operational,
                };
                self.out.push(hb.encode().expect("hb"));
            }
        }
    }
}

/// What the analysis side answers when a step is recorded (None: nothing).
type Analyst<'a> = &'a mut dyn FnMut(u32, f64) -> Option<ClearanceVerdict>;

struct Run {
    c: Controller,
    rig: Rig,
    inbox: Vec<RawFrame>,
    tick: u64,
    events: Vec<(u64, Event)>,
    last: TickRecord,
    /// Allocations made inside `Controller::step` over the run.
    step_allocs: usize,
}

impl Run {
    fn new(limits: ControlLimits) -> Self {
        let plan = TestPlan::from_toml_str(PLAN, "c.toml").expect("plan");
        Self {
            c: Controller::new(&plan, limits),
            rig: Rig {
                speed: 0.0,
                ack: 0,
                airspeed: 20.0,
                out: Vec::new(),
            },
            inbox: Vec::new(),
            tick: 0,
            events: Vec::new(),
            last: TickRecord::default(),
            step_allocs: 0,
        }
    }

    /// `ticks` ticks; the tunnel reports `tunnel(target airspeed)`; the analyst
    /// answers each recorded step on the next tick; `op` gives operator commands by tick.
    fn go(
        &mut self,
        ticks: u64,
        analyst: Analyst<'_>,
        op: &dyn Fn(u64, &TickRecord) -> OperatorCommand,
        tunnel: &dyn Fn(f64) -> f64,
    ) {
        let mut verdict = None;
        for _ in 0..ticks {
            let operator = if self.tick == 40 {
                OperatorCommand::Start
            } else {
                op(self.tick, &self.last)
            };
            let inputs = TickInputs {
                frames: &self.inbox,
                bus_events: &[],
                operator,
                overrun: false,
                logger_failed: false,
                clearance: verdict.take(),
            };
            let before = ALLOCS.load(std::sync::atomic::Ordering::SeqCst);
            COUNT_HERE.with(|c| c.set(true));
            let out = self.c.step(&inputs);
            COUNT_HERE.with(|c| c.set(false));
            self.step_allocs += ALLOCS.load(std::sync::atomic::Ordering::SeqCst) - before;
            if let Some(e) = out.event {
                self.events.push((self.tick, e));
                if let Event::ClearanceStepRecorded {
                    step, airspeed_mps, ..
                } = e
                {
                    verdict = analyst(step, airspeed_mps);
                }
            }
            self.last = out.record;
            self.rig.airspeed = tunnel(out.record.target_airspeed_mps);
            self.rig.react(self.tick, &out.tx);
            self.inbox.clear();
            self.inbox.extend_from_slice(&self.rig.out);
            self.tick += 1;
        }
    }

    fn started(&self) -> Vec<f64> {
        self.events
            .iter()
            .filter_map(|(_, e)| match e {
                Event::ClearanceStepStarted { airspeed_mps, .. } => Some(*airspeed_mps),
                _ => None,
            })
            .collect()
    }
}

fn none(_: u64, _: &TickRecord) -> OperatorCommand {
    OperatorCommand::None
}

fn exact(u: f64) -> f64 {
    u
}

/// One step: 1 s settle + 2 s record plus the airspeed wait, about 800 ticks.
const STEP_TICKS: u64 = 900;

#[test]
fn steps_follow_the_verdicts_and_a_stop_ends_the_point_normally() {
    let mut r = Run::new(limits());
    let mut answer = |step: u32, _u: f64| {
        Some(match step {
            0 => ClearanceVerdict::Step {
                step,
                next_airspeed_mps: 23.0,
            },
            1 => ClearanceVerdict::Step {
                step,
                next_airspeed_mps: 25.5,
            },
            _ => ClearanceVerdict::Stop {
                step,
                reason: ClearanceStop::MarginRule,
            },
        })
    };
    r.go(40 + 5 * STEP_TICKS, &mut answer, &none, &exact);
    assert_eq!(r.started(), [23.0, 25.5]);
    assert_eq!(
        r.c.trip(),
        None,
        "25.5 m/s is past the static 24 m/s, but cleared"
    );
    assert_eq!(r.c.state(), SupervisorState::Complete);
    assert!(r.events.iter().any(|(_, e)| matches!(
        e,
        Event::ClearanceEnded {
            step: 2,
            reason: ClearanceStop::MarginRule,
            ..
        }
    )));
    // The point after the clearance ran: its segment finished too.
    let finished: Vec<u32> = r
        .events
        .iter()
        .filter_map(|(_, e)| match e {
            Event::SegmentFinished { segment } => Some(*segment),
            _ => None,
        })
        .collect();
    assert_eq!(finished, [0, 1]);
    // The excitation is off while a verdict is awaited.
    assert!(!r.last.cmd_enable);
}

#[test]
fn stale_and_out_of_schedule_verdicts_never_move_the_tunnel() {
    let mut r = Run::new(limits());
    // A verdict for another step is ignored (the step then times out, see below); here the
    // right step asks for more than the ceiling: refused, and the clearance ends.
    let mut answer = |step: u32, _u: f64| {
        Some(ClearanceVerdict::Step {
            step,
            next_airspeed_mps: 31.0,
        })
    };
    r.go(40 + 2 * STEP_TICKS, &mut answer, &none, &exact);
    assert!(r.started().is_empty());
    assert!(r.events.iter().any(|(_, e)| matches!(
        e,
        Event::ClearanceEnded {
            reason: ClearanceStop::InvalidVerdict,
            ..
        }
    )));
    // Backwards or not finite: refused as well.
    for bad in [19.0, f64::NAN] {
        let mut r = Run::new(limits());
        let mut answer = |step: u32, _u: f64| {
            Some(ClearanceVerdict::Step {
                step,
                next_airspeed_mps: bad,
            })
        };
        r.go(40 + STEP_TICKS, &mut answer, &none, &exact);
        assert!(r.started().is_empty(), "{bad}");
    }
}

#[test]
fn a_verdict_for_another_step_is_ignored_and_no_verdict_trips() {
    let mut r = Run::new(limits());
    let mut answer = |step: u32, _u: f64| {
        Some(ClearanceVerdict::Step {
            step: step + 1,
            next_airspeed_mps: 23.0,
        })
    };
    r.go(
        40 + STEP_TICKS + CLEARANCE_VERDICT_TICKS + 10,
        &mut answer,
        &none,
        &exact,
    );
    assert!(r.started().is_empty());
    assert_eq!(r.c.trip(), Some(Trip::ClearanceNoVerdict { step: 0 }));
    // Negative case: just before the timeout it has not tripped.
    let mut r = Run::new(limits());
    let mut silent = |_: u32, _: f64| None;
    r.go(40 + STEP_TICKS, &mut silent, &none, &exact);
    let recorded = r
        .events
        .iter()
        .find(|(_, e)| matches!(e, Event::ClearanceStepRecorded { .. }))
        .map(|(t, _)| *t)
        .expect("step 0 recorded");
    let left = recorded + CLEARANCE_VERDICT_TICKS - r.tick;
    r.go(left, &mut silent, &none, &exact);
    assert_eq!(r.c.trip(), None);
    assert_eq!(r.last.phase, Phase::Verdict);
}

#[test]
fn low_damping_trips_and_latches() {
    let mut r = Run::new(limits());
    let mut answer = |step: u32, _u: f64| Some(ClearanceVerdict::Trip { step });
    r.go(40 + STEP_TICKS + 300, &mut answer, &none, &exact);
    assert_eq!(r.c.trip(), Some(Trip::ClearanceDampingLow { step: 0 }));
    assert_eq!(r.c.state(), SupervisorState::Latched);
}

#[test]
fn an_ask_holds_until_the_operator_resumes_then_takes_the_offered_step() {
    let mut r = Run::new(limits());
    let mut answer = |step: u32, _u: f64| {
        (step == 0).then_some(ClearanceVerdict::Ask {
            step,
            next_airspeed_mps: 23.0,
        })
    };
    r.go(40 + STEP_TICKS, &mut answer, &none, &exact);
    assert_eq!(r.c.state(), SupervisorState::Holding);
    assert!(r.started().is_empty());
    // Holding much longer than the verdict timeout does not trip: the operator decides.
    r.go(CLEARANCE_VERDICT_TICKS + 100, &mut answer, &none, &exact);
    assert_eq!(r.c.trip(), None);
    let resume_at = r.tick + 5;
    r.go(
        STEP_TICKS,
        &mut answer,
        &move |t, _| {
            if t == resume_at {
                OperatorCommand::Resume
            } else {
                OperatorCommand::None
            }
        },
        &exact,
    );
    assert_eq!(r.started(), [23.0]);
}

#[test]
fn the_tunnel_overshooting_a_cleared_step_trips() {
    // 25.5 m/s is cleared; there the tunnel runs 1.5 m/s above its target (more than twice
    // the tolerance): at 27 m/s it is past everything cleared and past the static rule.
    let mut r = Run::new(limits());
    let mut answer = |step: u32, _u: f64| {
        Some(ClearanceVerdict::Step {
            step,
            next_airspeed_mps: 25.5,
        })
    };
    let over = |u: f64| if u > 25.0 { u + 1.5 } else { u };
    r.go(40 + 3 * STEP_TICKS, &mut answer, &none, &over);
    assert_eq!(r.c.trip(), Some(Trip::AirspeedAboveFlutterMargin));
    // Negative case: within tolerance of the cleared step it runs on.
    let mut r = Run::new(limits());
    r.go(40 + 3 * STEP_TICKS, &mut answer, &none, &|u| u + 0.3);
    assert_ne!(r.c.trip(), Some(Trip::AirspeedAboveFlutterMargin));
}

#[test]
fn the_clearance_paths_allocate_nothing_in_the_step() {
    // Step, an offered step the operator takes, a refused verdict's end and the next point,
    // then a low-damping trip in a second run: every clearance path through the step.
    let mut r = Run::new(limits());
    let mut answer = |step: u32, _u: f64| {
        Some(match step {
            0 => ClearanceVerdict::Step {
                step,
                next_airspeed_mps: 23.0,
            },
            1 => ClearanceVerdict::Ask {
                step,
                next_airspeed_mps: 25.0,
            },
            _ => ClearanceVerdict::Step {
                step,
                next_airspeed_mps: 99.0,
            },
        })
    };
    let resume = |t: u64, rec: &TickRecord| {
        if rec.state == SupervisorState::Holding && t.is_multiple_of(64) {
            OperatorCommand::Resume
        } else {
            OperatorCommand::None
        }
    };
    r.go(40 + 5 * STEP_TICKS, &mut answer, &resume, &exact);
    assert_eq!(r.started(), [23.0, 25.0]);
    assert_eq!(r.c.state(), SupervisorState::Complete);
    let mut t = Run::new(limits());
    let mut trip = |step: u32, _u: f64| Some(ClearanceVerdict::Trip { step });
    t.go(40 + STEP_TICKS + 300, &mut trip, &none, &exact);
    assert_eq!(t.c.trip(), Some(Trip::ClearanceDampingLow { step: 0 }));
    assert_eq!(
        r.step_allocs + t.step_allocs,
        0,
        "allocations inside the step"
    );
    // The counter counts: an allocation in a counted region shows.
    let before = ALLOCS.load(std::sync::atomic::Ordering::SeqCst);
    COUNT_HERE.with(|c| c.set(true));
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(8));
    COUNT_HERE.with(|c| c.set(false));
    drop(v);
    assert!(ALLOCS.load(std::sync::atomic::Ordering::SeqCst) > before);
}
