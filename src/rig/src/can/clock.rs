//! The clock a hardware backend stamps frames with. The caller owns it, so
//! backend timestamps and loop deadlines share one time base.

use std::time::Instant;

pub trait Clock {
    fn now_ns(&self) -> u64;
}

/// Nanoseconds since an origin on the OS monotonic clock. Copies share the
/// origin, so the runner and the backend can each hold one.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    #[must_use]
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }

    #[must_use]
    pub fn with_origin(origin: Instant) -> Self {
        Self { origin }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        // u64 nanoseconds last 584 years; saturate rather than wrap.
        u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}
