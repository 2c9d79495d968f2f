//! `gustrig replay DIR [--rig FILE] --table T.json [--shard I/N|auto]`: every session of a
//! campaign directory replayed (with one changed rig file, or as logged), as one table of
//! per-point RMS per channel; `gustrig replay merge T... --out T.json` joins the shards'
//! tables into exactly the bytes the unsharded run writes.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::anyhow;
use clap::{Args, Subcommand};
use gustrig_study::record::Shard;
use serde::{Deserialize, Serialize};

use super::{ReplayArgs, replay};
use crate::exit::{CmdResult, Failure, bad_input, runtime};

const FORMAT: &str = "gustrig-replay-table";
const VERSION: u32 = 1;

#[derive(Debug, Subcommand)]
pub enum MergeCommand {
    /// Join the tables of `replay DIR --shard I/N` runs into the campaign's table.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shards' `--table` files.
    #[arg(required = true)]
    pub tables: Vec<PathBuf>,
    /// The campaign's table.
    #[arg(long, value_name = "TABLE.json")]
    pub out: PathBuf,
    /// Replace an existing --out file (never one of the shards' tables).
    #[arg(long)]
    pub force: bool,
}

/// A campaign's (or one shard's) replay table.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Table {
    format: String,
    version: u32,
    /// FNV-1a of the session list (names and sizes), the rig override's bytes and the
    /// options: every shard of one campaign has the same, and a merge takes no other.
    campaign_id: String,
    /// FNV-1a of the `--rig` file, or null when the sessions' own rigs predicted.
    rig_fnv1a: Option<String>,
    verify: bool,
    /// Every session of the directory, in name order: a row's `session_index` is its place here.
    sessions: Vec<String>,
    shard: Option<Shard>,
    rows: Vec<Row>,
    failed: Vec<FailedSession>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct Row {
    session_index: usize,
    session: String,
    point: u32,
    label: String,
    /// Recorded samples of the point.
    samples: u64,
    channel: String,
    /// RMS about zero, in the channel's unit.
    measured_rms: f64,
    logged_prediction_rms: f64,
    new_prediction_rms: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct FailedSession {
    session_index: usize,
    session: String,
    error: String,
}

/// The `*.mcap` files directly in `dir`, in name order.
fn sessions_in(dir: &Path) -> Result<Vec<PathBuf>, Failure> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| bad_input(anyhow!("{}: cannot list the directory: {e}", dir.display())))?;
    let mut out: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(bad_input(anyhow!(
            "{}: no *.mcap session files in the directory",
            dir.display()
        )));
    }
    Ok(out)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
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
    let paths = sessions_in(dir)?;
    let sessions: Vec<String> = paths.iter().map(|p| file_name(p)).collect();
    let rig_bytes = match &a.rig {
        Some(r) => {
            Some(std::fs::read(r).map_err(|e| bad_input(anyhow!("--rig {}: {e}", r.display())))?)
        }
        None => None,
    };
    let rig_fnv1a = rig_bytes.as_deref().map(gustrig_study::spec::fnv1a_hex);
    let mut identity = format!("{FORMAT} {VERSION} verify={} rig={rig_fnv1a:?}", a.verify);
    for p in &paths {
        let size = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
        identity.push_str(&format!("\n{} {size}", file_name(p)));
    }
    let campaign_id = gustrig_study::spec::fnv1a_hex(identity.as_bytes());

    if std::fs::metadata(table_path).is_ok() {
        if let Some(why) = complete(table_path, &campaign_id, a.shard) {
            println!("{why}");
            return Ok(());
        }
        let mut inputs: Vec<(&str, &Path)> =
            paths.iter().map(|p| ("a session", p.as_path())).collect();
        if let Some(r) = &a.rig {
            inputs.push(("--rig", r.as_path()));
        }
        crate::outputs::guard("--table", table_path, &inputs, a.force)?;
    }

    let mut table = Table {
        format: FORMAT.into(),
        version: VERSION,
        campaign_id,
        rig_fnv1a,
        verify: a.verify,
        sessions: sessions.clone(),
        shard: a.shard,
        rows: Vec::new(),
        failed: Vec::new(),
    };
    let names = gustrig_control::record::CHANNELS;
    let mine: Vec<usize> = (0..paths.len())
        .filter(|i| a.shard.is_none_or(|s| s.owns(*i)))
        .collect();
    for &i in &mine {
        match replay(a, &paths[i]) {
            Ok(r) => {
                for p in &r.points {
                    for (c, v) in p.rms.iter().enumerate() {
                        table.rows.push(Row {
                            session_index: i,
                            session: sessions[i].clone(),
                            point: p.segment,
                            label: p.label.clone(),
                            samples: p.samples,
                            channel: names[c].into(),
                            measured_rms: v[0],
                            logged_prediction_rms: v[1],
                            new_prediction_rms: v[2],
                        });
                    }
                }
                eprintln!(
                    "replay {}: {} ({} ticks, {} points)",
                    dir.display(),
                    sessions[i],
                    r.ticks,
                    r.points.len()
                );
            }
            Err(e) => table.failed.push(FailedSession {
                session_index: i,
                session: sessions[i].clone(),
                error: e.to_string(),
            }),
        }
    }
    write_table(table_path, &table)?;
    let shard = a.shard.map_or(String::new(), |s| format!(" (shard {s})"));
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
    finish(&table)
}

/// A retried shard whose table is already complete (same campaign, same shard, every
/// session it owns, none failed) is not replayed again.
fn complete(path: &Path, campaign_id: &str, shard: Option<Shard>) -> Option<String> {
    let t = read_table(path).ok()?;
    let owned = (0..t.sessions.len())
        .filter(|i| shard.is_none_or(|s| s.owns(*i)))
        .count();
    let done: BTreeSet<usize> = t.rows.iter().map(|r| r.session_index).collect();
    (t.campaign_id == campaign_id && t.shard == shard && t.failed.is_empty() && done.len() == owned)
        .then(|| {
            format!(
                "replay: {} already holds this campaign's {} ({owned} sessions); skipped \
                 (remove it or pass --force to run again)",
                path.display(),
                shard.map_or("table".to_string(), |s| format!("shard {s}"))
            )
        })
}

fn read_table(path: &Path) -> Result<Table, Failure> {
    let text =
        std::fs::read_to_string(path).map_err(|e| bad_input(anyhow!("{}: {e}", path.display())))?;
    let t: Table = serde_json::from_str(&text).map_err(|e| {
        bad_input(anyhow!(
            "{}: not a replay table ({FORMAT} version {VERSION}): {e}",
            path.display()
        ))
    })?;
    if t.format != FORMAT || t.version != VERSION {
        return Err(bad_input(anyhow!(
            "{}: format {} version {}, this gustrig reads {FORMAT} version {VERSION}",
            path.display(),
            t.format,
            t.version
        )));
    }
    if let Some(r) = t.rows.iter().find(|r| r.session_index >= t.sessions.len()) {
        return Err(bad_input(anyhow!(
            "{}: row session_index {} is outside its {} sessions",
            path.display(),
            r.session_index,
            t.sessions.len()
        )));
    }
    Ok(t)
}

fn write_table(path: &Path, t: &Table) -> CmdResult {
    let mut text = serde_json::to_string_pretty(t).map_err(runtime)?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| runtime(anyhow!("writing {}: {e}", path.display())))
}

/// Failed sessions are in the table but the run is not a success.
fn finish(t: &Table) -> CmdResult {
    match t.failed.first() {
        None => Ok(()),
        Some(f) => Err(runtime(anyhow!(
            "{} of the campaign's sessions failed to replay (first: {}: {}); see the table's \
             \"failed\"",
            t.failed.len(),
            f.session,
            f.error
        ))),
    }
}

pub fn merge(MergeCommand::Merge(m): MergeCommand) -> CmdResult {
    let inputs: Vec<(&str, &Path)> = m
        .tables
        .iter()
        .map(|p| ("a shard's table", p.as_path()))
        .collect();
    crate::outputs::guard("--out", &m.out, &inputs, m.force)?;
    let mut tables = Vec::with_capacity(m.tables.len());
    for p in &m.tables {
        tables.push((p, read_table(p)?));
    }
    let (first_path, first) = &tables[0];
    let mut owner: Vec<Option<&Path>> = vec![None; first.sessions.len()];
    for (p, t) in &tables {
        if t.campaign_id != first.campaign_id {
            return Err(bad_input(anyhow!(
                "{}: a table of another campaign (campaign_id {}) than {} ({}): shards must \
                 come from the same directory, rig file and options",
                p.display(),
                t.campaign_id,
                first_path.display(),
                first.campaign_id
            )));
        }
        let shard = t.shard.ok_or_else(|| {
            bad_input(anyhow!(
                "{}: a complete table, not a shard: nothing to merge",
                p.display()
            ))
        })?;
        for i in (0..t.sessions.len()).filter(|i| shard.owns(*i)) {
            if let Some(other) = owner[i] {
                return Err(bad_input(anyhow!(
                    "session {i} ({}) is in both {} and {}: give each shard once",
                    t.sessions[i],
                    other.display(),
                    p.display()
                )));
            }
            owner[i] = Some(p.as_path());
        }
    }
    let missing: Vec<usize> = (0..owner.len()).filter(|i| owner[*i].is_none()).collect();
    if !missing.is_empty() {
        let count = first.shard.map_or(1, |s| s.count);
        let again: BTreeSet<usize> = missing.iter().map(|i| i % count).collect();
        let list: Vec<String> = again.iter().map(|i| i.to_string()).collect();
        return Err(bad_input(anyhow!(
            "{} of {} sessions missing ({}); missing shards of {count}: {} (resubmit them: \
             --array={})",
            missing.len(),
            owner.len(),
            missing
                .iter()
                .map(|i| first.sessions[*i].clone())
                .collect::<Vec<_>>()
                .join(", "),
            list.join(", "),
            list.join(",")
        )));
    }
    let mut merged = Table {
        shard: None,
        rows: Vec::new(),
        failed: Vec::new(),
        ..first.clone()
    };
    for (_, t) in &tables {
        merged.rows.extend(t.rows.iter().cloned());
        merged.failed.extend(t.failed.iter().cloned());
    }
    // Session order as the unsharded run writes it; within a session, its own order.
    merged.rows.sort_by_key(|r| r.session_index);
    merged.failed.sort_by_key(|f| f.session_index);
    write_table(&m.out, &merged)?;
    println!(
        "replay merge: {} tables, {} sessions, {} rows -> {}",
        tables.len(),
        merged.sessions.len(),
        merged.rows.len(),
        m.out.display()
    );
    finish(&merged)
}
