//! The outputs of a study, rendered from its case file alone: CSV tables, PNG and SVG
//! figures (the report's figure helpers) and `summary.json` with the paper-vs-ours rows.
//! Nothing here reads a clock or the rig, so a merge renders the same bytes as a full run.

mod harmonic;
mod kr;
mod sweep;

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{Value, json};

use super::cases::CaseResult;
use super::findings::Comparison;
use super::record::{self, CASES_FILE, CasesFile};
use super::spec::{Case, Study};
use crate::StudyError;
use gustrig_report::figure::Figure;

pub const SUMMARY_FILE: &str = "summary.json";

/// What one kind of study contributes to the output directory.
#[derive(Debug, Default)]
pub struct Rendered {
    /// (file name, contents)
    pub csv: Vec<(String, String)>,
    pub figures: Vec<Figure>,
    pub findings: Value,
    pub comparison: Vec<Comparison>,
}

/// A complete study's cases in case order, with their results (`None` for a failed case).
#[derive(Debug)]
pub struct View<'a> {
    pub items: Vec<(Case, Option<&'a CaseResult>)>,
}

impl<'a> View<'a> {
    fn new(f: &'a CasesFile) -> Self {
        let by_index: BTreeMap<usize, &CaseResult> = f
            .cases
            .iter()
            .filter_map(|r| r.result.as_ref().map(|x| (r.index, x)))
            .collect();
        let items = f
            .spec
            .cases()
            .into_iter()
            .enumerate()
            .map(|(i, c)| (c, by_index.get(&i).copied()))
            .collect();
        Self { items }
    }
}

/// Writes everything for a complete study (an unsharded run or a merge) and returns the
/// summary it wrote.
pub fn write_complete(dir: &Path, f: &CasesFile) -> Result<Value, StudyError> {
    record::write(dir, f)?;
    let view = View::new(f);
    let r = match &f.spec.study {
        Study::FrequenciesVsKr(_) => kr::frequencies(&view),
        Study::StaticVsKr(s) => kr::statics(&view, s),
        Study::FlutterVsKr(s) => kr::flutter(&view, s),
        Study::HarmonicFrf(h) => harmonic::frf(&view, h),
        Study::Nonlinearity(h) => harmonic::nonlinearity(&view, h),
        Study::GustDistribution(d) => harmonic::distribution(&view, d),
        Study::SweepPsd(s) => sweep::psd(&view, s),
        Study::RmsVsKr(s) => sweep::rms_vs_kr(&view, s),
    };
    let mut files = vec![CASES_FILE.to_string(), SUMMARY_FILE.to_string()];
    for (name, text) in &r.csv {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(StudyError::writing(&path))?;
        files.push(name.clone());
    }
    for fig in &r.figures {
        fig.render(dir).map_err(|source| StudyError::Figure {
            path: dir.to_path_buf(),
            source,
        })?;
        files.push(format!("{}.png", fig.stem));
        files.push(format!("{}.svg", fig.stem));
    }
    files.sort();
    let summary = json!({
        "study": f.spec.study.kind(),
        "paper_figures": f.spec.study.figures(),
        "study_id": f.study_id,
        "parameters": f.spec,
        "cases": f.total_cases,
        "failed_cases": failed(f),
        "files": files,
        "findings": r.findings,
        "comparison": r.comparison,
    });
    write_summary(dir, &summary)?;
    Ok(summary)
}

/// A shard writes its cases and a summary that says what it is; the figures come from the
/// merge, since a slice of a curve is not the paper's figure.
pub fn write_shard(dir: &Path, f: &CasesFile) -> Result<Value, StudyError> {
    record::write(dir, f)?;
    let summary = json!({
        "study": f.spec.study.kind(),
        "paper_figures": f.spec.study.figures(),
        "study_id": f.study_id,
        "parameters": f.spec,
        "cases": f.total_cases,
        "shard": f.shard,
        "cases_in_shard": f.cases.len(),
        "failed_cases": failed(f),
        "files": [CASES_FILE, SUMMARY_FILE],
        "note": "one shard of a study: join all shards with `gustrig study merge DIR... --out DIR`",
    });
    write_summary(dir, &summary)?;
    Ok(summary)
}

fn failed(f: &CasesFile) -> Value {
    f.failed()
        .iter()
        .map(|c| json!({"index": c.index, "label": c.label, "error": c.error}))
        .collect()
}

fn write_summary(dir: &Path, v: &Value) -> Result<(), StudyError> {
    let path = dir.join(SUMMARY_FILE);
    let mut text = serde_json::to_string_pretty(v).map_err(|source| StudyError::Json {
        what: "serialising the summary".into(),
        source,
    })?;
    text.push('\n');
    std::fs::write(&path, text).map_err(StudyError::writing(&path))
}

/// `root_displacement_m` -> (`root_displacement`, `m`): column names put the statistic
/// before the unit, e.g. `root_displacement_rms_m`.
pub fn split_unit(channel: &str) -> (&str, &str) {
    channel.rsplit_once('_').unwrap_or((channel, ""))
}

/// Axis label unit for a channel's unit suffix.
pub fn axis_unit(suffix: &str) -> &'static str {
    match suffix {
        "m" => "m",
        "mps2" => "m/s^2",
        "rad" => "rad",
        "hz" => "Hz",
        _ => "",
    }
}

/// Result values in CSV: shortest text that reads back to the same number.
pub fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        String::new()
    }
}

pub fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}
