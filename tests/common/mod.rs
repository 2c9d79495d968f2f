//! Shared helpers of the end-to-end tests: run the real binary from the repository root.

#![allow(dead_code)]

use std::process::{Command, Output};

/// Runs `gustrig ARGS` with the repository root as working directory.
pub fn gustrig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gustrig")
}

/// A fresh scratch directory per test process and tag.
pub fn scratch(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("gustrig-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}
