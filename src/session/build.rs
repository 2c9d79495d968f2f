//! Records the source revision in every session's metadata (`git_hash`): a log must say which
//! code wrote it. Outside a git checkout (a source tarball) it is "unknown", never an error.

use std::process::Command;

fn main() {
    let hash = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty());
    let dirty = Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .is_some_and(|o| !o.stdout.is_empty());
    let value = match hash {
        Some(h) if dirty => format!("{h}-modified"),
        Some(h) => h,
        None => "unknown".to_owned(),
    };
    println!("cargo:rustc-env=GUSTRIG_GIT_HASH={value}");
    // A new commit or checkout changes HEAD or the ref it points to.
    for p in [
        "../../.git/HEAD",
        "../../.git/refs/heads",
        "../../.git/index",
    ] {
        println!("cargo:rerun-if-changed={p}");
    }
}
