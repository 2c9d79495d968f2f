//! ARCHITECTURE.md's invariants, held by tests instead of prose: each crate's allowed
//! dependencies (from `cargo metadata`), and where `unsafe` may appear at all.

use std::path::{Path, PathBuf};

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Normal (not dev or build) dependencies of every workspace package.
fn dependencies() -> Vec<(String, Vec<String>)> {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).expect("metadata JSON");
    meta["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter(|d| d["kind"].is_null())
                .filter_map(|d| d["name"].as_str().map(String::from))
                .collect();
            (p["name"].as_str().expect("name").to_string(), deps)
        })
        .collect()
}

/// Runtime, I/O and bus crates the numerics must never pull in.
const RUNTIME: &[&str] = &[
    "tokio",
    "mcap",
    "iceoryx2",
    "socketcan",
    "libc",
    "anyhow",
    "serde_json",
    "zstd",
    "lz4",
    "rayon",
    "plotters",
    "clap",
];

#[test]
fn each_crate_depends_only_on_what_its_layer_allows() {
    let deps = dependencies();
    let of = |name: &str| -> &Vec<String> {
        &deps
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("package {name} is in the workspace"))
            .1
    };
    assert!(
        of("gustrig-frames").is_empty(),
        "the frames crate is no_std and depends on nothing: {:?}",
        of("gustrig-frames")
    );
    for numerics in ["gustrig-model", "gustrig-clearance"] {
        for d in of(numerics) {
            assert!(
                !RUNTIME.contains(&d.as_str()) && !d.starts_with("gustrig-"),
                "{numerics} depends on {d}: the numerics do no I/O and know no other layer"
            );
        }
    }
    // The control step is pure: plans, step, supervisor, records and predictor need the
    // frames, the model and serde, never a bus, a runtime or another layer.
    for d in of("gustrig-control") {
        assert!(
            !RUNTIME.contains(&d.as_str())
                && (!d.starts_with("gustrig-")
                    || ["gustrig-frames", "gustrig-model"].contains(&d.as_str())),
            "gustrig-control depends on {d}: the control step knows no bus and no other layer"
        );
    }
    // The CAN backends carry frames; they know nothing of plans or the virtual rig.
    for d in of("gustrig-rig") {
        assert!(
            d == "gustrig-frames" || !d.starts_with("gustrig-"),
            "gustrig-rig depends on {d}"
        );
    }
    // The engines the binary wires: no bus, runtime, command line or MCAP of their own.
    // The report reads finished files through the session layer and draws; the study is the
    // model, the figures and rayon, so a campaign runs anywhere the model does.
    const ENGINE_NEVER: [&str; 7] = [
        "tokio",
        "iceoryx2",
        "socketcan",
        "libc",
        "anyhow",
        "clap",
        "mcap",
    ];
    let layers: [(&str, Option<&[&str]>); 2] = [
        ("gustrig-report", None),
        ("gustrig-study", Some(&["gustrig-model", "gustrig-report"])),
    ];
    for (engine, gustrig_allowed) in layers {
        for d in of(engine) {
            let layer_ok = match gustrig_allowed {
                None => d != "gustrig-rig",
                Some(allowed) => !d.starts_with("gustrig-") || allowed.contains(&d.as_str()),
            };
            assert!(
                !ENGINE_NEVER.contains(&d.as_str()) && layer_ok,
                "{engine} depends on {d}"
            );
        }
    }
    for d in of("gustrig-config") {
        assert!(
            !RUNTIME.contains(&d.as_str()),
            "gustrig-config depends on {d}"
        );
    }
    for (name, list) in &deps {
        if list.iter().any(|d| d == "anyhow") {
            assert_eq!(
                name, "gustrig",
                "{name} uses anyhow: libraries have typed errors"
            );
        }
        if list.iter().any(|d| d == "mcap") {
            assert_eq!(
                name, "gustrig-telemetry",
                "{name} depends on mcap: only the telemetry crate reads and writes MCAP"
            );
        }
        if list.iter().any(|d| d == "foxglove") {
            assert_eq!(
                name, "gustrig",
                "{name} depends on foxglove: the live server is the binary's; libraries offer a LiveTap"
            );
        }
        if list.iter().any(|d| d == "socketcan" || d == "iceoryx2") {
            assert!(
                ["gustrig-rig", "gustrig-session"].contains(&name.as_str()),
                "{name} depends on a bus crate"
            );
        }
    }
}

/// The only places `unsafe` may appear, with how many `#[allow(unsafe_code)]` each holds and
/// why: everything else is `#![forbid(unsafe_code)]` at its crate root or under the
/// workspace's `deny`.
const UNSAFE_EXCEPTIONS: &[(&str, usize, &str)] = &[
    ("src/cli/main.rs", 1, "SIGPIPE back to its default in main"),
    (
        "src/session/src/rt_knobs.rs",
        1,
        "SCHED_FIFO for the loop thread (rustix wraps no scheduling policy)",
    ),
    (
        "src/model/src/system/simd.rs",
        1,
        "the calls into the model's AVX2 instance, made only once the CPU has reported AVX2",
    ),
    (
        "src/model/tests/no_alloc.rs",
        1,
        "a counting global allocator",
    ),
    (
        "src/control/tests/control_step.rs",
        1,
        "a counting global allocator",
    ),
    (
        "src/control/tests/clearance_step.rs",
        1,
        "a counting global allocator",
    ),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n == "target" || n == ".git") {
                continue;
            }
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn unsafe_appears_only_where_listed() {
    let root = root();
    let mut files = Vec::new();
    // The fuzz targets live under each crate (src/*/fuzz, firmware-interfaces/fuzz).
    for dir in ["src", "firmware-interfaces", "tests", "tools"] {
        rust_files(&root.join(dir), &mut files);
    }
    assert!(files.len() > 50, "found only {} Rust files", files.len());
    let mut found: Vec<(String, usize)> = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("utf8 source");
        let allows = text.matches("#[allow(unsafe_code)]").count();
        let rel = f
            .strip_prefix(&root)
            .expect("under the root")
            .to_string_lossy()
            .replace('\\', "/");
        if rel == "tests/invariants.rs" {
            continue;
        }
        if allows > 0 {
            found.push((rel, allows));
        }
    }
    found.sort();
    let mut listed: Vec<(String, usize)> = UNSAFE_EXCEPTIONS
        .iter()
        .map(|(f, n, _)| (f.to_string(), *n))
        .collect();
    listed.sort();
    assert_eq!(
        found, listed,
        "#[allow(unsafe_code)] found (left) against the exceptions listed here (right)"
    );
    // The model crate holds one exception, so it denies (forbid could not be lifted there).
    let model = std::fs::read_to_string(root.join("src/model/src/lib.rs")).expect("crate root");
    assert!(
        model.contains("#![deny(unsafe_code)]"),
        "src/model/src/lib.rs does not deny unsafe_code"
    );
    // Every other library crate forbids unsafe outright.
    for lib in [
        "firmware-interfaces/src/lib.rs",
        "src/clearance/src/lib.rs",
        "src/config/src/lib.rs",
        "src/control/src/lib.rs",
        "src/rig/src/lib.rs",
        "src/simrig/src/lib.rs",
        "src/telemetry/src/lib.rs",
        "src/report/src/lib.rs",
        "src/study/src/lib.rs",
    ] {
        let text = std::fs::read_to_string(root.join(lib)).expect("crate root");
        assert!(
            text.contains("#![forbid(unsafe_code)]"),
            "{lib} does not forbid unsafe_code"
        );
    }
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).expect("manifest");
    assert!(
        manifest.contains("unsafe_code = \"deny\""),
        "the workspace denies unsafe_code"
    );
}
