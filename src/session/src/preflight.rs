//! The pre-arm checks that need the operating system, done by the runners before the session
//! file is created (the control step itself does no I/O): the log's directory exists and is
//! writable, and its file system has room for the whole plan. A failure is an error before
//! anything moves, naming the path and the numbers.

use std::path::Path;

use gustrig_control::TestPlan;

use crate::error::SessionError;

/// Session bytes per second of rig time, with margin: measured 92 kB/s with every channel at
/// 256 Hz (ten-minute benchmark plan), rounded up for a noisier rig and longer events.
pub const LOG_BYTES_PER_RIG_S: u64 = 150_000;
/// Room kept beyond the estimate, for the file system and the operator's other files.
const SAFETY_FACTOR: u64 = 2;

/// The space the plan's log needs, from its nominal duration plus the runner's allowance.
#[must_use]
pub fn log_bytes_needed(plan: &TestPlan, allowance_s: f64) -> u64 {
    let s = (plan.nominal_duration_s() + allowance_s).max(0.0);
    (s * LOG_BYTES_PER_RIG_S as f64) as u64 * SAFETY_FACTOR
}

pub fn check(out: &Path, plan: &TestPlan, allowance_s: f64) -> Result<(), SessionError> {
    let dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let fail = |what: String| SessionError::PreArm {
        path: out.display().to_string(),
        what,
    };
    let meta = std::fs::metadata(&dir).map_err(|e| {
        fail(format!(
            "its directory {} is not usable: {e}",
            dir.display()
        ))
    })?;
    if !meta.is_dir() {
        return Err(fail(format!("{} is not a directory", dir.display())));
    }
    // Writable: probe with a file of our own rather than trusting permission bits (read-only
    // mounts, ACLs).
    let probe = dir.join(format!(".gustrig-write-probe-{}", std::process::id()));
    std::fs::write(&probe, b"probe").map_err(|e| {
        fail(format!(
            "its directory {} is not writable: {e}",
            dir.display()
        ))
    })?;
    let _ = std::fs::remove_file(&probe);
    let need = log_bytes_needed(plan, allowance_s);
    if let Some(free) = free_bytes(&dir)
        && free < need
    {
        return Err(fail(format!(
            "{} has {:.1} MB free; the plan's log needs about {:.1} MB ({:.0} s of rig time)",
            dir.display(),
            free as f64 / 1e6,
            need as f64 / 1e6,
            plan.nominal_duration_s() + allowance_s
        )));
    }
    Ok(())
}

/// Free bytes for an unprivileged writer on the file system holding `dir`; None where unknown.
#[cfg(target_os = "linux")]
pub fn free_bytes(dir: &Path) -> Option<u64> {
    let st = rustix::fs::statvfs(dir).ok()?;
    Some(st.f_bavail.saturating_mul(st.f_frsize))
}

#[cfg(not(target_os = "linux"))]
pub fn free_bytes(_: &Path) -> Option<u64> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_space_is_reported_and_missing_directories_are_named() {
        let tmp = std::env::temp_dir();
        assert!(free_bytes(&tmp).is_some_and(|b| b > 0));
        let plan = TestPlan::from_toml_str(
            "[plan]\nname = \"p\"\n[[point]]\nkind = \"static\"\nairspeed_mps = 18.5\nsettle_s = 1.0\nrecord_s = 1.0\n",
            "p.toml",
        )
        .expect("plan");
        assert!(log_bytes_needed(&plan, 0.0) >= 2 * 150_000);
        check(&tmp.join("x.mcap"), &plan, 0.0).expect("temp dir is fine");
        let e = check(&tmp.join("no-such-dir-gustrig/x.mcap"), &plan, 0.0)
            .expect_err("missing directory");
        assert!(e.to_string().contains("no-such-dir-gustrig"), "{e}");
        // A plan far larger than any disk.
        let e = check(&tmp.join("x.mcap"), &plan, 1e15).expect_err("too big");
        assert!(e.to_string().contains("MB free"), "{e}");
    }
}
