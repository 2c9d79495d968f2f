//! The one place a session reads the wall clock: its start on the Unix epoch, which the
//! log times are offset by (`SessionInfo::starting_at`). Everything after it is loop time
//! (the real clock) or tick time (the virtual clock).

/// Now on the Unix epoch (ns); 0 on a host whose clock is before 1970.
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}
