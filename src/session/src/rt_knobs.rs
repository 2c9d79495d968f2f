//! The real-time knobs of the loop thread: memory locking, CPU affinity and SCHED_FIFO, each
//! requested from the rig config and each outcome recorded, never silently ignored.
//!
//! Memory locking and affinity go through rustix; SCHED_FIFO is the one libc call left (see
//! `set_fifo`), with plain-data arguments.

use std::fmt;

/// What the rig config asks for.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct KnobRequest {
    /// 0 = leave the scheduling policy alone.
    pub sched_fifo_priority: u32,
    pub lock_memory: bool,
    /// Empty = any CPU.
    pub cpu_affinity: Vec<u32>,
}

/// One knob's outcome.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KnobOutcome {
    NotRequested,
    Applied,
    /// The OS refused; the errno text says why (EPERM without CAP_SYS_NICE / RLIMIT_MEMLOCK).
    Failed(String),
}

impl fmt::Display for KnobOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotRequested => f.write_str("not requested"),
            Self::Applied => f.write_str("applied"),
            Self::Failed(e) => write!(f, "failed ({e})"),
        }
    }
}

/// The three outcomes, in the order they are applied.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KnobReport {
    pub request: KnobRequest,
    pub lock_memory: KnobOutcome,
    pub cpu_affinity: KnobOutcome,
    pub sched_fifo: KnobOutcome,
}

impl KnobReport {
    /// Every requested knob took effect.
    #[must_use]
    pub fn all_applied(&self) -> bool {
        [&self.lock_memory, &self.cpu_affinity, &self.sched_fifo]
            .iter()
            .all(|o| !matches!(o, KnobOutcome::Failed(_)))
    }
}

impl fmt::Display for KnobReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.request;
        write!(
            f,
            "mlockall: {}; cpu_affinity {:?}: {}; SCHED_FIFO priority {}: {}",
            self.lock_memory,
            r.cpu_affinity,
            self.cpu_affinity,
            r.sched_fifo_priority,
            self.sched_fifo
        )
    }
}

#[cfg(target_os = "linux")]
/// A libc return code as an outcome, with errno's text on failure.
fn outcome(rc: i32) -> KnobOutcome {
    if rc == 0 {
        KnobOutcome::Applied
    } else {
        KnobOutcome::Failed(std::io::Error::last_os_error().to_string())
    }
}

/// Applies the request to the calling thread (affinity, scheduling) and the process (memory
/// locking). Call it on the loop thread after the helper threads exist, so that they keep the
/// normal policy and any CPU.
#[must_use]
pub fn apply(request: &KnobRequest) -> KnobReport {
    KnobReport {
        request: request.clone(),
        lock_memory: if request.lock_memory {
            lock_memory()
        } else {
            KnobOutcome::NotRequested
        },
        cpu_affinity: if request.cpu_affinity.is_empty() {
            KnobOutcome::NotRequested
        } else {
            set_affinity(&request.cpu_affinity)
        },
        sched_fifo: if request.sched_fifo_priority == 0 {
            KnobOutcome::NotRequested
        } else {
            set_fifo(request.sched_fifo_priority)
        },
    }
}

#[cfg(target_os = "linux")]
fn lock_memory() -> KnobOutcome {
    use rustix::mm::{MlockAllFlags, mlockall};
    io_outcome(mlockall(MlockAllFlags::CURRENT | MlockAllFlags::FUTURE))
}

#[cfg(target_os = "linux")]
fn set_affinity(cpus: &[u32]) -> KnobOutcome {
    use rustix::thread::{CpuSet, sched_setaffinity};
    let max = CpuSet::MAX_CPU;
    if let Some(bad) = cpus.iter().find(|&&c| c as usize >= max) {
        return KnobOutcome::Failed(format!("CPU {bad} is beyond the {max} a cpu set holds"));
    }
    let mut set = CpuSet::new();
    for &c in cpus {
        set.set(c as usize);
    }
    io_outcome(sched_setaffinity(None, &set))
}

#[cfg(target_os = "linux")]
fn io_outcome(r: rustix::io::Result<()>) -> KnobOutcome {
    match r {
        Ok(()) => KnobOutcome::Applied,
        Err(e) => KnobOutcome::Failed(std::io::Error::from(e).to_string()),
    }
}

/// libc, not rustix: rustix has no `sched_setscheduler` (it wraps no scheduling-policy
/// calls), and nix's is the same libc call behind the same unsafe.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn set_fifo(priority: u32) -> KnobOutcome {
    // SAFETY: plain queries of the allowed range.
    let (lo, hi) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    let Ok(p) = i32::try_from(priority) else {
        return KnobOutcome::Failed(format!("priority {priority} is not in [{lo}, {hi}]"));
    };
    if !(lo..=hi).contains(&p) {
        return KnobOutcome::Failed(format!("priority {priority} is not in [{lo}, {hi}]"));
    }
    let param = libc::sched_param { sched_priority: p };
    // SAFETY: pid 0 is the calling thread; the parameter is a valid, initialised struct.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    outcome(rc)
}

#[cfg(not(target_os = "linux"))]
fn lock_memory() -> KnobOutcome {
    KnobOutcome::Failed("only implemented on Linux".into())
}
#[cfg(not(target_os = "linux"))]
fn set_affinity(_: &[u32]) -> KnobOutcome {
    KnobOutcome::Failed("only implemented on Linux".into())
}
#[cfg(not(target_os = "linux"))]
fn set_fifo(_: u32) -> KnobOutcome {
    KnobOutcome::Failed("only implemented on Linux".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In a helper thread, so the test runner's threads keep their policy. Whether the OS
    /// grants each knob depends on privileges: the test asserts the outcome is recorded, and
    /// that impossible requests fail with a reason rather than panic.
    #[test]
    fn outcomes_are_recorded_and_bad_requests_fail_cleanly() {
        let report = std::thread::spawn(|| {
            apply(&KnobRequest {
                sched_fifo_priority: 1,
                lock_memory: false,
                cpu_affinity: vec![0],
            })
        })
        .join()
        .expect("thread");
        assert_eq!(report.lock_memory, KnobOutcome::NotRequested);
        assert_ne!(report.sched_fifo, KnobOutcome::NotRequested);
        assert_ne!(report.cpu_affinity, KnobOutcome::NotRequested);
        let text = report.to_string();
        assert!(text.contains("SCHED_FIFO priority 1"), "{text}");

        let bad = std::thread::spawn(|| {
            apply(&KnobRequest {
                sched_fifo_priority: 1000,
                lock_memory: false,
                cpu_affinity: vec![100_000],
            })
        })
        .join()
        .expect("thread");
        assert!(matches!(bad.sched_fifo, KnobOutcome::Failed(ref e) if e.contains("not in")));
        assert!(matches!(bad.cpu_affinity, KnobOutcome::Failed(_)));
        assert!(!bad.all_applied());
    }
}
