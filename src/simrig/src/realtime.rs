//! The virtual rig as its own process: paced by the monotonic clock and
//! talking over the iceoryx2 bus.
//!
//! The loop wakes on an absolute grid (no drift from sleep overshoot) or
//! earlier for a frame that is due, polls the bus, and advances the rig to
//! the clock. The rig itself is the same code as in process; only the time
//! source and the ports differ.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use gustrig_config::RigConfig;
use gustrig_rig::can::ipc_bus::RigPresence;
use gustrig_rig::can::{Clock, MonotonicClock};

use crate::error::SimError;
use crate::faults::FaultSchedule;
use crate::rig::{SimOptions, VirtualRig};

/// Bus polling period: with the 150-200 µs node latencies it keeps every
/// SYNC answer inside the README's 500 µs.
const POLL_PERIOD_NS: u64 = 250_000;
/// A wake-up later than this is counted as an overrun.
const OVERRUN_NS: u64 = 1_000_000;

/// How a real-time run went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RealtimeReport {
    /// Rig time when `stop` was seen.
    pub ran_ns: u64,
    pub frames_sent: u64,
    /// Lost because the bus's transmit side was full.
    pub frames_dropped_tx_full: u64,
    pub wakeups: u64,
    /// Wake-ups more than 1 ms behind their deadline.
    pub overruns: u64,
    pub max_lateness_ns: u64,
}

/// Runs the default options ([`SimOptions::default`]) until `stop` is set.
pub fn run_realtime(
    cfg: &RigConfig,
    faults: FaultSchedule,
    seed: u64,
    bus_name: &str,
    stop: &AtomicBool,
) -> Result<RealtimeReport, SimError> {
    run_realtime_with(cfg, faults, seed, &SimOptions::default(), bus_name, stop)
}

/// Claims the bus (one virtual rig per bus), then runs the rig in real
/// time until `stop` is set. Fault times count from the start of the run.
pub fn run_realtime_with(
    cfg: &RigConfig,
    faults: FaultSchedule,
    seed: u64,
    opts: &SimOptions,
    bus_name: &str,
    stop: &AtomicBool,
) -> Result<RealtimeReport, SimError> {
    let _presence = RigPresence::claim(bus_name).map_err(|source| SimError::Can {
        node: "rig",
        source,
    })?;
    let mut rig = VirtualRig::with_options(cfg, faults, seed, opts)?;
    rig.attach_ipc(bus_name)?;
    let clock = MonotonicClock::new();
    let mut report = RealtimeReport::default();
    let mut grid = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let now = clock.now_ns();
        rig.advance_to(now)?;
        report.wakeups += 1;

        grid += POLL_PERIOD_NS;
        if grid < now {
            // Fell behind by whole periods: skip them rather than spin to
            // catch up; the lateness is recorded below.
            grid = now - now % POLL_PERIOD_NS + POLL_PERIOD_NS;
        }
        let deadline = grid.min(rig.next_event_ns().max(now));
        let after = clock.now_ns();
        if deadline > after {
            std::thread::sleep(Duration::from_nanos(deadline - after));
        }
        let late = clock.now_ns().saturating_sub(deadline);
        report.max_lateness_ns = report.max_lateness_ns.max(late);
        if late > OVERRUN_NS {
            report.overruns += 1;
        }
    }
    report.ran_ns = rig.now_ns();
    (report.frames_sent, report.frames_dropped_tx_full) = rig.frames_sent();
    Ok(report)
}
