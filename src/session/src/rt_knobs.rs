//! The real-time knobs of the loop thread: memory locking, CPU affinity and SCHED_FIFO, each
//! requested from the rig config and each outcome recorded, never silently ignored.
//!
//! The only unsafe code of the workspace: three libc calls with plain-data arguments.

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
#[allow(unsafe_code)]
fn lock_memory() -> KnobOutcome {
    // SAFETY: mlockall takes flags only and touches no memory of ours.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    outcome(rc)
}

#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn set_affinity(cpus: &[u32]) -> KnobOutcome {
    let max = 8 * std::mem::size_of::<libc::cpu_set_t>();
    if let Some(bad) = cpus.iter().find(|&&c| c as usize >= max) {
        return KnobOutcome::Failed(format!("CPU {bad} is beyond the {max} a cpu_set_t holds"));
    }
    // SAFETY: cpu_set_t is plain bits; zeroed is the empty set, CPU_SET writes inside it (the
    // index is checked above), and sched_setaffinity reads exactly size_of of it.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c as usize, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    outcome(rc)
}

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
