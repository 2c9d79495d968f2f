//! `gustrig mcap info FILE`: channels, schemas, message counts, time range, attachments and
//! session metadata of a session log. `gustrig mcap unpack FILE --out NEW`: the same session
//! with its blocks unpacked to a JSON message per tick, for plotting in Foxglove/Lichtblick.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Subcommand;
use gustrig_telemetry::{SessionInfo, SessionWriter, Topic, read_summary};

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Subcommand)]
pub enum McapCommand {
    /// Summarise a session file.
    Info {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Write the session with one JSON message per tick on every topic (about six times the
    /// size): each value plots over time in Foxglove or Lichtblick. Replay and reports read
    /// both forms.
    Unpack {
        file: PathBuf,
        #[arg(long, value_name = "NEW.mcap")]
        out: PathBuf,
        /// Replace an existing --out file (never the session itself).
        #[arg(long)]
        force: bool,
    },
}

fn unpack(file: &Path, out: &Path, force: bool) -> CmdResult {
    crate::outputs::guard("--out", out, &[("the session", file)], force)?;
    let s = gustrig_session::read_session(file).map_err(bad_input)?;
    let mut info = SessionInfo::default();
    info.entries.extend(s.metadata.clone());
    info.entries
        .insert("unpacked_from".into(), file.display().to_string());
    let mut w = SessionWriter::create_per_tick(out, &info).map_err(runtime)?;
    for (n, d) in &s.attachments {
        w.attach(n, s.media_type_of(n), d).map_err(runtime)?;
    }
    // The blocks' per-tick records unpack at origin + tick x period; a tick's own log time
    // is its `/controller/signals` message's (on the real clock the loop's SYNC time, so the
    // copy lines up with the frames' arrival times and the candump log as the file does).
    let origin = gustrig_telemetry::log_time_origin_of(&s.metadata);
    let tick_time: std::collections::HashMap<u64, u64> = s
        .topic(Topic::Signals.name())
        .iter()
        .filter_map(|(lt, d)| gustrig_telemetry::signals::tick_of(d).map(|t| (t, *lt)))
        .collect();
    let logged_at = |t: Topic, lt: u64| -> u64 {
        if !t.is_block() || tick_time.is_empty() {
            return lt;
        }
        let Some(since) = lt.checked_sub(origin) else {
            return lt;
        };
        let tick = since / gustrig_control::TICK_NS;
        match tick_time.get(&tick) {
            Some(&at) if since % gustrig_control::TICK_NS == 0 => at,
            _ => lt,
        }
    };
    // One time-ordered stream, as a run would have logged it per tick.
    let mut all: Vec<(u64, Topic, &[u8])> = Vec::new();
    // The writer derives `/controller/log` from the events again (older sessions have none).
    for t in Topic::SOURCES {
        all.extend(
            s.topic(t.name())
                .iter()
                .map(|(lt, d)| (logged_at(t, *lt), t, d.as_slice())),
        );
    }
    all.sort_by_key(|(lt, _, _)| *lt);
    for (lt, t, d) in all {
        w.write(t, lt, d).map_err(runtime)?;
    }
    let counts = w
        .finish()
        .context("finishing the unpacked session")
        .map_err(runtime)?;
    let ticks = counts.get(&Topic::Tick).copied().unwrap_or(0);
    println!("{}: {ticks} ticks, one message per tick", out.display());
    Ok(())
}

fn origin_of(s: &gustrig_telemetry::SessionSummary) -> u64 {
    gustrig_telemetry::log_time_origin_of(&s.metadata)
}

pub fn run(c: McapCommand) -> CmdResult {
    match c {
        McapCommand::Unpack { file, out, force } => unpack(&file, &out, force),
        McapCommand::Info { file, json } => {
            if !file.exists() {
                return Err(bad_input(anyhow::anyhow!(
                    "{}: no such file",
                    file.display()
                )));
            }
            let s = read_summary(&file).map_err(bad_input)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s).map_err(runtime)?);
                return Ok(());
            }
            println!("{}: {} messages", file.display(), s.messages);
            if s.metadata
                .contains_key(gustrig_telemetry::LOG_TIME_ORIGIN_KEY)
            {
                println!(
                    "session start: {} (log times are ns since the Unix epoch; start_s and \
                     end_s below are seconds into the session)",
                    gustrig_telemetry::utc::format_rfc3339(origin_of(&s))
                );
            }
            println!(
                "{:<28} {:<22} {:>9} {:>12} {:>12}",
                "topic", "schema", "messages", "start_s", "end_s"
            );
            // Seconds into the session: from v4 log times are on the Unix epoch.
            let origin = gustrig_telemetry::log_time_origin_of(&s.metadata);
            let secs = |t: Option<u64>| {
                t.map_or("-".to_string(), |t| {
                    format!("{:.3}", t.saturating_sub(origin) as f64 * 1e-9)
                })
            };
            for c in &s.channels {
                println!(
                    "{:<28} {:<22} {:>9} {:>12} {:>12}",
                    c.topic,
                    c.schema,
                    c.messages,
                    secs(c.first_log_time_ns),
                    secs(c.last_log_time_ns)
                );
            }
            if s.metadata.get("session_layout").map(String::as_str) == Some("blocks") {
                println!(
                    "tick-rate topics hold one gustrig.Block (256 ticks) per second; \
                     `gustrig mcap unpack` writes a message per tick for plotting"
                );
            }
            println!("attachments: {}", s.attachments.join(", "));
            for (k, v) in &s.metadata {
                println!("  {k} = {v}");
            }
            Ok(())
        }
    }
}
