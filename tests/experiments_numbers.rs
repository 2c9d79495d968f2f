//! EXPERIMENTS.md cannot drift from the model: each "ours" cell of its paper-vs-ours tables
//! that a study's summary computes is recomputed here with the command the document gives,
//! and must equal our value to the digits the document prints (7.33 Hz in the document holds
//! a value in [7.325, 7.335)). A physics change that moves a number fails here until the
//! document says the new one.

mod common;
use common::{gustrig, scratch};

use serde_json::Value;

const RIG: &str = "rig-config/duke-hale.toml";

/// One table row of EXPERIMENTS.md: its section heading (prefix), its first cell, the study
/// command's arguments (after `study`), and the summary quantities (prefixes) its "ours"
/// cell states.
struct Row {
    section: &'static str,
    label: &'static str,
    study: &'static [&'static str],
    quantities: &'static [&'static str],
}

const SOFT: &[&str] = &["harmonic-frf"];
const SOFT_LOW: &[&str] = &[
    "harmonic-frf",
    "--f-min-hz",
    "0.2",
    "--f-max-hz",
    "3",
    "--frequencies",
    "29",
];
const STIFF: &[&str] = &["harmonic-frf", "--support", "l-9.7cm"];
const STIFF_LOW: &[&str] = &[
    "harmonic-frf",
    "--support",
    "l-9.7cm",
    "--f-min-hz",
    "2",
    "--f-max-hz",
    "9",
    "--frequencies",
    "29",
];
const SWEEP: &[&str] = &["sweep-psd"];
const FREQ: &[&str] = &["frequencies-vs-kr"];

const ROWS: &[Row] = &[
    Row {
        section: "## Fig. 4:",
        label: "second flap mode, kr = 22.76 N/m",
        study: FREQ,
        quantities: &["second flap frequency at kr = 22.7625"],
    },
    Row {
        section: "## Fig. 4:",
        label: "first lag mode (kr-independent)",
        study: FREQ,
        quantities: &["first lag frequency"],
    },
    Row {
        section: "## Fig. 4:",
        label: "third flap mode (kr-independent)",
        study: FREQ,
        quantities: &["kr-independent flap frequency (third flap)"],
    },
    Row {
        section: "## Fig. 4:",
        label: "first torsion mode",
        study: FREQ,
        quantities: &["first torsion frequency"],
    },
    Row {
        section: "## Figs. 8, 10, 13",
        label: "root displacement resonance",
        study: SOFT_LOW,
        quantities: &[
            "root displacement per unit gust angle",
            "root displacement resonance",
        ],
    },
    Row {
        section: "## Figs. 8, 10, 13",
        label: "mid-span flap acceleration",
        study: SOFT,
        quantities: &["mid-span flap acceleration main resonance"],
    },
    Row {
        section: "## Figs. 8, 10, 13",
        label: "tip flap acceleration",
        study: SOFT,
        quantities: &["tip flap acceleration main resonance"],
    },
    Row {
        section: "## Figs. 8, 10, 13",
        label: "mid-span vs tip at 25 Hz",
        study: SOFT,
        quantities: &["mid-span over tip"],
    },
    Row {
        section: "## Figs. 8, 10, 13",
        label: "tip lag acceleration (theory)",
        study: SOFT,
        quantities: &[
            "tip lag acceleration: largest resonance below 12 Hz",
            "tip lag acceleration: largest resonance in 12-20 Hz",
        ],
    },
    Row {
        section: "## Figs. 8, 10, 13",
        label: "tip twist",
        study: SOFT,
        quantities: &["tip twist main resonance"],
    },
    Row {
        section: "## Figs. 15, 17, 18",
        label: "root, larger peak (rigid-body-like)",
        study: STIFF_LOW,
        quantities: &["largest root displacement peak"],
    },
    Row {
        section: "## Figs. 15, 17, 18",
        label: "root, smaller peak (wing first flap)",
        study: STIFF_LOW,
        quantities: &["second root displacement peak"],
    },
    Row {
        section: "## Figs. 15, 17, 18",
        label: "mid-span / tip flap acceleration",
        study: STIFF,
        quantities: &[
            "mid-span flap acceleration main resonance",
            "tip flap acceleration main resonance",
        ],
    },
    Row {
        section: "## Figs. 15, 17, 18",
        label: "lag / twist",
        study: STIFF,
        quantities: &[
            "tip lag acceleration: largest resonance below 12 Hz",
            "tip lag acceleration: largest resonance in 12-20 Hz",
            "tip twist main resonance",
        ],
    },
    Row {
        section: "## Figs. 19-25",
        label: "root PSD maximum, kr = 22.7 N/m",
        study: SWEEP,
        quantities: &["root displacement PSD maximum, kr = 22.7"],
    },
    Row {
        section: "## Figs. 19-25",
        label: "mid-span / tip PSD maximum, kr = 22.7 N/m",
        study: SWEEP,
        quantities: &[
            "mid-span flap acceleration PSD maximum, kr = 22.7625",
            "tip flap acceleration PSD maximum, kr = 22.7625",
        ],
    },
    // The stiff support's mid-span PSD peak: the twin peaks at 25.5 and 29.5 Hz.
    Row {
        section: "## Figs. 19-25",
        label: "mid-span / tip PSD maximum, kr = 487.9 N/m",
        study: SWEEP,
        quantities: &[
            "mid-span flap acceleration PSD maximum, kr = 487.925",
            "tip flap acceleration PSD maximum, kr = 487.925",
        ],
    },
];

/// The numbers written in a cell, each with its count of decimals.
fn numbers(cell: &str) -> Vec<(f64, i32)> {
    let mut out = Vec::new();
    let chars: Vec<char> = cell.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        if chars[i].is_ascii_digit() {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            let text = text.trim_end_matches('.');
            let decimals = text.split_once('.').map_or(0, |(_, d)| d.len() as i32);
            if let Ok(v) = text.parse::<f64>() {
                out.push((v, decimals));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// The "ours" cell (third) of the row labelled `label` in the section starting `section`.
fn ours_cell<'a>(doc: &'a str, section: &str, label: &str) -> &'a str {
    let start = doc
        .find(&format!("\n{section}"))
        .unwrap_or_else(|| panic!("EXPERIMENTS.md has no section `{section}`"));
    let body = &doc[start + 1..];
    let end = body[1..].find("\n## ").map_or(body.len(), |e| e + 1);
    body[..end]
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (cells.len() > 4 && cells[1] == label).then(|| cells[3])
        })
        .next()
        .unwrap_or_else(|| panic!("`{section}`: no table row `{label}`"))
}

fn ours_value(summary: &Value, prefix: &str) -> f64 {
    summary["comparison"]
        .as_array()
        .expect("comparison rows")
        .iter()
        .find(|r| {
            r["quantity"]
                .as_str()
                .is_some_and(|q| q.starts_with(prefix))
        })
        .and_then(|r| r["ours_value"].as_f64())
        .unwrap_or_else(|| panic!("no value for `{prefix}`"))
}

#[test]
fn the_numbers_experiments_md_quotes_are_the_models() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/EXPERIMENTS.md"))
        .expect("EXPERIMENTS.md");
    let dir = scratch("experiments-numbers");
    let mut runs: Vec<(&[&str], Value)> = Vec::new();
    let mut failures = Vec::new();
    for row in ROWS {
        if !runs.iter().any(|(s, _)| *s == row.study) {
            let out = dir.join(format!("run-{}", runs.len()));
            let mut args = vec!["study"];
            args.extend_from_slice(row.study);
            let out_s = out.to_str().expect("utf8");
            args.extend_from_slice(&["--rig", RIG, "--out", out_s]);
            let o = gustrig(&args);
            assert!(
                o.status.success(),
                "{args:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            let summary: Value = serde_json::from_slice(
                &std::fs::read(out.join("summary.json")).expect("summary.json"),
            )
            .expect("summary JSON");
            runs.push((row.study, summary));
        }
        let summary = &runs.iter().find(|(s, _)| *s == row.study).expect("run").1;
        let cell = ours_cell(&doc, row.section, row.label);
        let written = numbers(cell);
        for q in row.quantities {
            let v = ours_value(summary, q);
            let says = written
                .iter()
                .any(|(x, d)| (x - v).abs() <= 0.5 * 10f64.powi(-d) + 1e-12);
            if !says {
                failures.push(format!(
                    "{} | {} |: `{q}` is {v} now, the document says `{cell}`",
                    row.section, row.label
                ));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        failures.is_empty(),
        "EXPERIMENTS.md has drifted from the model:\n{}",
        failures.join("\n")
    );
}

#[test]
fn numbers_are_read_with_their_decimals() {
    assert_eq!(
        numbers("8.02 and 15.57 / 30.09 Hz"),
        vec![(8.02, 2), (15.57, 2), (30.09, 2)]
    );
    assert_eq!(numbers("mid-span / tip = 2.10"), vec![(2.10, 2)]);
    assert_eq!(numbers("25.06-25.17 Hz"), vec![(25.06, 2), (25.17, 2)]);
    assert_eq!(numbers("1 Hz."), vec![(1.0, 0)]);
}
