//! When a run ends, shared by both runners so that the virtual rehearsal and the tunnel
//! behave alike: a completed plan ends it; a latched trip ends it unless the operator may
//! re-arm within the re-arm window; an escalated stop (the drive never confirmed it) ends it
//! once the escalation has had time to work, as a stop that is NOT confirmed.

use gustrig_control::{Controller, OperatorCommand, SupervisorState, Trip};

/// How long an escalation (EMERGENCY_STOP every 100 ms) runs before the run gives up waiting
/// for the drive's confirmation: 5 s.
const ESCALATION_TICKS: u64 = 1280;

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Continue,
    Complete,
    /// A trip ended the run; `stop_confirmed` is false when the drive never reported standstill.
    Tripped {
        reason: String,
        stop_confirmed: bool,
    },
}

#[derive(Debug, Clone)]
pub struct EndWatch {
    rearm_window_ticks: u64,
    latched_since: Option<u64>,
    escalated_since: Option<u64>,
    /// The current trip is already in `trips`.
    recorded: bool,
    /// Every trip of the run, in order, as sentences (a re-armed run may have several).
    pub trips: Vec<String>,
    pub rearms: u32,
    /// Ticks spent latched or escalated: a runner's stuck-run bound does not count them (the
    /// re-arm window and the escalation bound them).
    pub waited_ticks: u64,
}

impl EndWatch {
    /// `rearm_window_ticks` = 0: a latched trip ends the run at once.
    #[must_use]
    pub fn new(rearm_window_ticks: u64) -> Self {
        Self {
            rearm_window_ticks,
            latched_since: None,
            escalated_since: None,
            recorded: false,
            trips: Vec::new(),
            rearms: 0,
            waited_ticks: 0,
        }
    }

    /// Ticks the run has been latched, if it is.
    #[must_use]
    pub fn latched_for(&self, tick: u64) -> Option<u64> {
        self.latched_since.map(|t| tick - t)
    }

    /// After each step. `operator` is the command the step was given this tick: an abort
    /// while latched (Ctrl-C, a monitor, SIGTERM) ends the wait for a re-arm.
    pub fn after_tick(&mut self, c: &Controller, operator: OperatorCommand) -> Verdict {
        let tick = c.tick();
        let reason = || c.trip().map(|t| t.describe()).unwrap_or_default();
        if matches!(
            c.state(),
            SupervisorState::Latched | SupervisorState::Escalated
        ) {
            self.waited_ticks += 1;
        }
        match c.state() {
            SupervisorState::Complete => Verdict::Complete,
            SupervisorState::Latched => {
                let since = match self.latched_since {
                    Some(t) => t,
                    None => {
                        self.record(reason());
                        self.latched_since = Some(tick);
                        self.escalated_since = None;
                        tick
                    }
                };
                let operator_ended = c.trip() == Some(Trip::OperatorAbort)
                    || (operator == OperatorCommand::Abort && tick > since);
                if operator_ended || tick - since >= self.rearm_window_ticks {
                    Verdict::Tripped {
                        reason: reason(),
                        stop_confirmed: true,
                    }
                } else {
                    Verdict::Continue
                }
            }
            SupervisorState::Escalated => {
                self.record(reason());
                let since = *self.escalated_since.get_or_insert(tick);
                if tick - since >= ESCALATION_TICKS {
                    Verdict::Tripped {
                        reason: reason(),
                        stop_confirmed: false,
                    }
                } else {
                    Verdict::Continue
                }
            }
            // Re-armed and tripped again within one tick (the Armed state never showed).
            SupervisorState::Aborting if self.latched_since.is_some() => {
                self.rearms += 1;
                self.latched_since = None;
                self.recorded = false;
                Verdict::Continue
            }
            SupervisorState::Arming | SupervisorState::Armed if self.latched_since.is_some() => {
                if c.state() == SupervisorState::Armed {
                    self.rearms += 1;
                    self.latched_since = None;
                    self.recorded = false;
                }
                Verdict::Continue
            }
            _ => Verdict::Continue,
        }
    }

    fn record(&mut self, reason: String) {
        if !self.recorded {
            self.recorded = true;
            self.trips.push(reason);
        }
    }
}
