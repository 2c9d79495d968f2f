//! `gustrig replay DIR [--rig FILE] --table T.json [--shard I/N|auto]`: every session of a
//! campaign directory replayed (with one changed rig file, or as logged), as one table of
//! per-point RMS per channel; `gustrig replay merge T... --out T.json` joins the shards'
//! tables (`campaign_table.rs`).

use std::path::Path;

use anyhow::anyhow;
use clap::Subcommand;
use serde::{Deserialize, Serialize};

use super::{ReplayArgs, replay};
use crate::campaign_table::{self, MergeArgs, Table, finite};
use crate::exit::{CmdResult, bad_input};

const FORMAT: &str = "gustrig-replay-table";
const VERSION: u32 = 1;

#[derive(Debug, Subcommand)]
pub enum MergeCommand {
    /// Join the tables of `replay DIR --shard I/N` runs into the campaign's table.
    Merge(MergeArgs),
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Row {
    session_index: usize,
    session: String,
    point: u32,
    label: String,
    /// Recorded samples of the point.
    samples: u64,
    channel: String,
    /// RMS about zero, in the channel's unit.
    measured_rms: Option<f64>,
    logged_prediction_rms: Option<f64>,
    new_prediction_rms: Option<f64>,
}

impl campaign_table::Row for Row {
    fn session_index(&self) -> usize {
        self.session_index
    }
}

pub fn run(a: &ReplayArgs, dir: &Path) -> CmdResult {
    if a.out.is_some() {
        return Err(bad_input(anyhow!(
            "--out: a campaign directory writes its --table, not replayed sessions; replay \
             one session to write one"
        )));
    }
    if a.verify && a.rig.is_some() {
        return Err(bad_input(anyhow!(
            "--verify compares with the logged model: drop --rig"
        )));
    }
    let Some(table_path) = &a.table else {
        return Err(bad_input(anyhow!(
            "{}: a directory of sessions needs --table TABLE.json for its results",
            dir.display()
        )));
    };
    let paths = campaign_table::sessions_in(dir)?;
    let rig_fnv1a = match &a.rig {
        Some(r) => Some(gustrig_study::spec::fnv1a_hex(
            &std::fs::read(r).map_err(|e| bad_input(anyhow!("--rig {}: {e}", r.display())))?,
        )),
        None => None,
    };
    let options = serde_json::json!({"rig_fnv1a": rig_fnv1a, "verify": a.verify});
    let mut table: Table<Row> = Table::new(FORMAT, VERSION, options, &paths, a.shard);
    if std::fs::metadata(table_path).is_ok() {
        if let Some(why) = table.already_complete(table_path) {
            println!("replay: {why}");
            return Ok(());
        }
        let mut inputs: Vec<(&str, &Path)> =
            paths.iter().map(|p| ("a session", p.as_path())).collect();
        if let Some(r) = &a.rig {
            inputs.push(("--rig", r.as_path()));
        }
        crate::outputs::guard("--table", table_path, &inputs, a.force)?;
    }
    let names = gustrig_control::record::CHANNELS;
    let mine = table.owned();
    for &i in &mine {
        let session = table.sessions[i].clone();
        match replay(a, &paths[i]) {
            Ok(r) => {
                for p in &r.points {
                    for (c, v) in p.rms.iter().enumerate() {
                        table.rows.push(Row {
                            session_index: i,
                            session: session.clone(),
                            point: p.segment,
                            label: p.label.clone(),
                            samples: p.samples,
                            channel: names[c].into(),
                            measured_rms: finite(v[0]),
                            logged_prediction_rms: finite(v[1]),
                            new_prediction_rms: finite(v[2]),
                        });
                    }
                }
                eprintln!(
                    "replay {}: {session} ({} ticks, {} points)",
                    dir.display(),
                    r.ticks,
                    r.points.len()
                );
            }
            Err(e) => table.fail(i, e.to_string()),
        }
    }
    table.write(table_path)?;
    let shard = table.shard_text();
    println!(
        "replay campaign {}: {} of {} sessions{shard}, {} rows -> {}",
        dir.display(),
        mine.len(),
        paths.len(),
        table.rows.len(),
        table_path.display()
    );
    if a.shard.is_some() {
        println!("  join the shards with: gustrig replay merge TABLE... --out TABLE.json");
    }
    table.finish()
}

pub fn merge(MergeCommand::Merge(m): MergeCommand) -> CmdResult {
    campaign_table::merge::<Row>(&m, FORMAT, VERSION)?.finish()
}
