//! A campaign over a directory of sessions, one table row set per session, shardable like a
//! study: `replay DIR` and `calibrate model DIR --per-session` write one of these, a shard
//! (`--shard I/N|auto`) the rows of the sessions whose index % N == I, and their `merge`
//! joins the shards into exactly the bytes of the unsharded table. A table names its
//! campaign by the FNV-1a of its format, options and session list (names and sizes), so a
//! merge never mixes campaigns and a retried shard whose table is complete skips.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::anyhow;
use clap::Args;
use gustrig_study::record::Shard;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::exit::{CmdResult, Failure, bad_input, runtime};

/// A row of a campaign table: it belongs to one session of the list.
pub trait Row: Serialize + DeserializeOwned + Clone {
    fn session_index(&self) -> usize;
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, bound = "R: Row")]
pub struct Table<R> {
    pub format: String,
    pub version: u32,
    pub campaign_id: String,
    /// What besides the sessions decides the rows (the rig override's FNV-1a, the fitted
    /// keys ...), part of the identity.
    pub options: serde_json::Value,
    /// Every session of the directory, in name order: a row's session index is its place here.
    pub sessions: Vec<String>,
    pub shard: Option<Shard>,
    pub rows: Vec<R>,
    pub failed: Vec<FailedSession>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FailedSession {
    pub session_index: usize,
    pub session: String,
    pub error: String,
}

/// `... merge TABLE... --out TABLE.json`.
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

/// A number, or null where there is none (the σ of a parameter the data cannot determine, the
/// RMS of a channel that lost its samples): JSON has no NaN or infinity, and a table must
/// read back as it was written.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The `*.mcap` files directly in `dir`, in name order.
pub fn sessions_in(dir: &Path) -> Result<Vec<PathBuf>, Failure> {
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

pub fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

impl<R: Row> Table<R> {
    /// An empty table of the campaign over `paths` with `options`.
    pub fn new(
        format: &str,
        version: u32,
        options: serde_json::Value,
        paths: &[PathBuf],
        shard: Option<Shard>,
    ) -> Self {
        let mut identity = format!("{format} {version} {options}");
        for p in paths {
            let size = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
            identity.push_str(&format!("\n{} {size}", file_name(p)));
        }
        Self {
            format: format.into(),
            version,
            campaign_id: gustrig_study::spec::fnv1a_hex(identity.as_bytes()),
            options,
            sessions: paths.iter().map(|p| file_name(p)).collect(),
            shard,
            rows: Vec::new(),
            failed: Vec::new(),
        }
    }

    /// Session `i` failed: it goes into the table's `failed` with its reason.
    pub fn fail(&mut self, i: usize, error: String) {
        self.failed.push(FailedSession {
            session_index: i,
            session: self.sessions[i].clone(),
            error,
        });
    }

    /// " (shard I/N)" for a shard's table, nothing for a complete one.
    pub fn shard_text(&self) -> String {
        self.shard
            .map_or(String::new(), |s| format!(" (shard {s})"))
    }

    /// The session indices this table's shard owns.
    pub fn owned(&self) -> Vec<usize> {
        (0..self.sessions.len())
            .filter(|i| self.shard.is_none_or(|s| s.owns(*i)))
            .collect()
    }

    /// The reason to skip, when `path` already holds this campaign's complete table for the
    /// same shard (every owned session has rows, none failed).
    pub fn already_complete(&self, path: &Path) -> Option<String> {
        let t = read::<R>(path, &self.format, self.version).ok()?;
        let done: BTreeSet<usize> = t.rows.iter().map(Row::session_index).collect();
        let owned = self.owned().len();
        (t.campaign_id == self.campaign_id
            && t.shard == self.shard
            && t.failed.is_empty()
            && done.len() == owned)
            .then(|| {
                format!(
                    "{} already holds this campaign's {} ({owned} sessions); skipped (remove \
                     it or pass --force to run again)",
                    path.display(),
                    self.shard
                        .map_or("table".to_string(), |s| format!("shard {s}"))
                )
            })
    }

    pub fn write(&self, path: &Path) -> CmdResult {
        let mut text = serde_json::to_string_pretty(self).map_err(runtime)?;
        text.push('\n');
        std::fs::write(path, text).map_err(|e| runtime(anyhow!("writing {}: {e}", path.display())))
    }

    /// Failed sessions are in the table, but the run is not a success.
    pub fn finish(&self) -> CmdResult {
        match self.failed.first() {
            None => Ok(()),
            Some(f) => Err(runtime(anyhow!(
                "{} of the campaign's sessions failed (first: {}: {}); see the table's \
                 \"failed\"",
                self.failed.len(),
                f.session,
                f.error
            ))),
        }
    }
}

pub fn read<R: Row>(path: &Path, format: &str, version: u32) -> Result<Table<R>, Failure> {
    let text =
        std::fs::read_to_string(path).map_err(|e| bad_input(anyhow!("{}: {e}", path.display())))?;
    // The format first, so another kind of table gets a message about its kind.
    #[derive(Deserialize)]
    struct Head {
        format: Option<String>,
        version: Option<u32>,
    }
    let head: Head = serde_json::from_str(&text).map_err(|e| {
        bad_input(anyhow!(
            "{}: not a {format} table (JSON expected): {e}",
            path.display()
        ))
    })?;
    if head.format.as_deref() != Some(format) || head.version != Some(version) {
        return Err(bad_input(anyhow!(
            "{}: format {:?} version {:?}, expected {format} version {version}",
            path.display(),
            head.format,
            head.version
        )));
    }
    let t: Table<R> = serde_json::from_str(&text)
        .map_err(|e| bad_input(anyhow!("{}: a damaged {format} table: {e}", path.display())))?;
    if let Some(r) = t
        .rows
        .iter()
        .find(|r| r.session_index() >= t.sessions.len())
    {
        return Err(bad_input(anyhow!(
            "{}: a row's session index {} is outside its {} sessions",
            path.display(),
            r.session_index(),
            t.sessions.len()
        )));
    }
    Ok(t)
}

/// Joins shards of one campaign: same identity, every session's shard exactly once.
pub fn merge<R: Row>(m: &MergeArgs, format: &str, version: u32) -> Result<Table<R>, Failure> {
    let inputs: Vec<(&str, &Path)> = m
        .tables
        .iter()
        .map(|p| ("a shard's table", p.as_path()))
        .collect();
    crate::outputs::guard("--out", &m.out, &inputs, m.force)?;
    let mut tables = Vec::with_capacity(m.tables.len());
    for p in &m.tables {
        tables.push((p, read::<R>(p, format, version)?));
    }
    let (first_path, first) = &tables[0];
    let mut owner: Vec<Option<&Path>> = vec![None; first.sessions.len()];
    for (p, t) in &tables {
        if t.campaign_id != first.campaign_id {
            return Err(bad_input(anyhow!(
                "{}: a table of another campaign (campaign_id {}) than {} ({}): shards must \
                 come from the same directory, files and options",
                p.display(),
                t.campaign_id,
                first_path.display(),
                first.campaign_id
            )));
        }
        if t.shard.is_none() {
            return Err(bad_input(anyhow!(
                "{}: a complete table, not a shard: nothing to merge",
                p.display()
            )));
        }
        for i in t.owned() {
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
    merged.rows.sort_by_key(Row::session_index);
    merged.failed.sort_by_key(|f| f.session_index);
    merged.write(&m.out)?;
    println!(
        "merge: {} tables, {} sessions, {} rows -> {}",
        tables.len(),
        merged.sessions.len(),
        merged.rows.len(),
        m.out.display()
    );
    Ok(merged)
}
