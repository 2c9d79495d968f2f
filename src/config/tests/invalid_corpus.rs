//! Every `rig-config/invalid/NAME.toml` must be rejected with a message containing the text of
//! `NAME.expected`, and must never panic the loader.

use std::path::{Path, PathBuf};

use gustrig_config::RigConfig;

fn invalid_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../rig-config/invalid")
}

fn cases() -> Vec<(String, PathBuf, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(invalid_dir()).expect("rig-config/invalid exists") {
        let path = entry.expect("directory entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let expected_path = path.with_extension("expected");
        let expected = std::fs::read_to_string(&expected_path)
            .unwrap_or_else(|e| panic!("{} needs a .expected file: {e}", path.display()));
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .expect("utf-8 file name")
            .to_owned();
        out.push((name, path, expected.trim().to_owned()));
    }
    out.sort();
    out
}

#[test]
fn corpus_is_large_enough_and_paired() {
    let n = cases().len();
    assert!(n >= 12, "only {n} invalid configs");
    for entry in std::fs::read_dir(invalid_dir()).expect("dir") {
        let path = entry.expect("entry").path();
        if path.extension().and_then(|e| e.to_str()) == Some("expected") {
            assert!(
                path.with_extension("toml").exists(),
                "{} has no .toml",
                path.display()
            );
        }
    }
}

#[test]
fn every_invalid_config_is_rejected_with_its_expected_message() {
    let mut failures = Vec::new();
    for (name, path, expected) in cases() {
        assert!(!expected.is_empty(), "{name}.expected is empty");
        match RigConfig::load(&path) {
            Ok(_) => failures.push(format!(
                "{name}: loaded, expected an error containing {expected:?}"
            )),
            Err(e) => {
                let msg = e.to_string();
                if !msg.contains(&expected) {
                    failures.push(format!("{name}: message\n    {msg}\n  lacks {expected:?}"));
                }
                if !msg.contains(&path.display().to_string()) {
                    failures.push(format!("{name}: message does not name the file: {msg}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn schema_and_syntax_errors_carry_line_and_column() {
    for (name, path, _) in cases() {
        let text = std::fs::read_to_string(&path).expect("read");
        let Err(e) = RigConfig::from_toml_str(&text, "x.toml") else {
            panic!("{name} loaded");
        };
        if let gustrig_config::ConfigError::Syntax { location, .. }
        | gustrig_config::ConfigError::Schema { location, .. } = &e
        {
            // A missing top-level section has no position to point at.
            if name != "missing-section" {
                assert!(location.is_some(), "{name}: no line:column in {e}");
            }
        }
    }
}
