//! `gustrig calibrate model DIR --rig RIG --fit KEYS --per-session --table T.json
//! [--shard I/N|auto]`: each session of a campaign fitted on its own (a support change, a
//! tunnel day, a wing after repair: how the fitted values move from run to run), one row per
//! session; `gustrig calibrate merge` joins the shards (`campaign_table.rs`).

use anyhow::anyhow;
use serde::{Deserialize, Serialize};

use super::model::{Fit, ModelArgs, fit, load_rig, read_session};
use crate::campaign_table::{self, MergeArgs, Table, finite};
use crate::exit::{CmdResult, bad_input};

const FORMAT: &str = "gustrig-calibrate-model-table";
const VERSION: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct Parameter {
    key: String,
    initial: f64,
    fitted: Option<f64>,
    sigma: Option<f64>,
    determined: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Row {
    session_index: usize,
    session: String,
    dwells: usize,
    parameters: Vec<Parameter>,
    correlations: Vec<Vec<Option<f64>>>,
    /// Per channel, the first-harmonic residual RMS (SI) before and after the fit.
    residual_rms_before: serde_json::Map<String, serde_json::Value>,
    residual_rms_after: serde_json::Map<String, serde_json::Value>,
    reduced_chi_square: Option<f64>,
    iterations: usize,
    model_evaluations: usize,
}

impl campaign_table::Row for Row {
    fn session_index(&self) -> usize {
        self.session_index
    }
}

impl Row {
    fn of(session_index: usize, session: String, f: Fit) -> Self {
        Self {
            session_index,
            session,
            dwells: f.dwells,
            parameters: f
                .parameters
                .iter()
                .map(|p| Parameter {
                    key: p.key.clone(),
                    initial: p.initial,
                    fitted: finite(p.fitted),
                    sigma: finite(p.sigma),
                    determined: p.determined,
                })
                .collect(),
            correlations: f
                .correlations
                .iter()
                .map(|r| r.iter().map(|v| finite(*v)).collect())
                .collect(),
            residual_rms_before: f.before,
            residual_rms_after: f.after,
            reduced_chi_square: finite(f.chi2),
            iterations: f.iterations,
            model_evaluations: f.evaluations,
        }
    }
}

pub fn run(a: &ModelArgs, keys: &[String]) -> CmdResult {
    let (Some(table_path), [dir]) = (&a.table, a.sessions.as_slice()) else {
        return Err(bad_input(anyhow!(
            "--per-session: expected one campaign directory and --table TABLE.json"
        )));
    };
    if !dir.is_dir() {
        return Err(bad_input(anyhow!(
            "--per-session: {} is not a directory of sessions",
            dir.display()
        )));
    }
    let paths = campaign_table::sessions_in(dir)?;
    let (rig_text, base) = load_rig(&a.rig)?;
    let options = serde_json::json!({
        "rig_fnv1a": gustrig_study::spec::fnv1a_hex(rig_text.as_bytes()),
        "fit": keys,
    });
    let mut table: Table<Row> = Table::new(FORMAT, VERSION, options, &paths, a.shard);
    if std::fs::metadata(table_path).is_ok() {
        if let Some(why) = table.already_complete(table_path) {
            println!("calibrate model: {why}");
            return Ok(());
        }
        let mut inputs: Vec<(&str, &std::path::Path)> =
            paths.iter().map(|p| ("a session", p.as_path())).collect();
        inputs.push(("--rig", a.rig.as_path()));
        crate::outputs::guard("--table", table_path, &inputs, a.force)?;
    }
    let ratio = base.gust_generator.frequency_ratio;
    let mine = table.owned();
    for &i in &mine {
        let session = table.sessions[i].clone();
        let fitted = read_session(&paths[i], 0, ratio)
            .and_then(|sd| fit(&base, keys, std::slice::from_ref(&sd), ratio, a.sweeps));
        match fitted {
            Ok(f) => {
                eprintln!(
                    "calibrate model {}: {session}: {} dwells, chi-square {:.2}",
                    dir.display(),
                    f.dwells,
                    f.chi2
                );
                table.rows.push(Row::of(i, session, f));
            }
            Err(e) => table.fail(i, e.to_string()),
        }
    }
    table.write(table_path)?;
    let shard = table.shard_text();
    println!(
        "calibrate model {}: {} of {} sessions fitted one by one{shard} -> {}",
        dir.display(),
        mine.len(),
        paths.len(),
        table_path.display()
    );
    for r in &table.rows {
        let values: Vec<String> = r
            .parameters
            .iter()
            .map(|p| {
                format!(
                    "{} {} (sigma {}){}",
                    p.key,
                    p.fitted.map_or("-".into(), |v| format!("{v:.6}")),
                    p.sigma.map_or("-".into(), |v| format!("{v:.6}")),
                    if p.determined { "" } else { " NOT DETERMINED" }
                )
            })
            .collect();
        println!("  {}: {}", r.session, values.join(", "));
    }
    if a.shard.is_some() {
        println!("  join the shards with: gustrig calibrate merge TABLE... --out TABLE.json");
    }
    table.finish()
}

pub fn merge(m: MergeArgs) -> CmdResult {
    campaign_table::merge::<Row>(&m, FORMAT, VERSION)?.finish()
}
