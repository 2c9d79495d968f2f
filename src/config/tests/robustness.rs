//! Whatever an operator does to the file, loading returns Ok or Err (never panics), every
//! error names the file, and any config that loads also maps onto the model.

use std::path::Path;

use gustrig_config::{RigConfig, SupportSelect};

const REPLACEMENTS: [&str; 12] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "18446744073709551616",
    "\"x\"",
    "[]",
    "[1.0, \"a\"]",
    "{}",
    "true",
];

fn shipped_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../rig-config/duke-hale.toml");
    std::fs::read_to_string(path).expect("shipped config")
}

fn check(text: &str, what: &str) {
    match RigConfig::from_toml_str(text, "mutant.toml") {
        Ok(cfg) => {
            for select in [SupportSelect::Default, SupportSelect::Kr(50.0)] {
                // Mapping may refuse (the model's own checks), but must not panic.
                let _ = cfg.model_params(&select);
                let _ = cfg.truth_params(&select);
            }
            let _ = cfg.gust_calibration();
            let _ = cfg.resolved_summary();
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.starts_with("mutant.toml"), "{what}: {msg}");
            assert!(!msg.trim().is_empty(), "{what}");
        }
    }
}

#[test]
fn every_value_replaced_by_garbage_is_handled() {
    let text = shipped_text();
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let Some((key, _)) = line.split_once(" = ") else {
            continue;
        };
        if key.trim_start().starts_with('#') {
            continue;
        }
        for r in REPLACEMENTS {
            let mut mutated = lines.clone();
            let replaced = format!("{key} = {r}");
            mutated[i] = &replaced;
            check(&mutated.join("\n"), &format!("line {} = {r}", i + 1));
        }
    }
}

#[test]
fn every_line_deleted_or_truncated_is_handled() {
    let text = shipped_text();
    let lines: Vec<&str> = text.lines().collect();
    for i in 0..lines.len() {
        let mut without = lines.clone();
        without.remove(i);
        check(&without.join("\n"), &format!("without line {}", i + 1));
    }
    for cut in (0..text.len()).step_by(97) {
        if text.is_char_boundary(cut) {
            check(&text[..cut], &format!("truncated at byte {cut}"));
        }
    }
    check("", "empty file");
    check("\u{feff}\0\u{7f}", "binary junk");
}

#[test]
fn shipped_config_has_no_issue_and_all_supports_pass_the_model() {
    let cfg = RigConfig::from_toml_str(&shipped_text(), "duke-hale.toml").expect("loads");
    cfg.validate().expect("valid");
    for s in &cfg.root.support {
        cfg.truth_params(&SupportSelect::Named(s.name.clone()))
            .expect("truth plant valid for every support");
    }
}
