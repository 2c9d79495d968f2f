//! `gustrig mcap info FILE`: channels, schemas, message counts, time range, attachments and
//! session metadata of a session log.

use std::path::PathBuf;

use clap::Subcommand;
use gustrig_telemetry::read_summary;

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Subcommand)]
pub enum McapCommand {
    /// Summarise a session file.
    Info {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(c: McapCommand) -> CmdResult {
    match c {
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
            println!(
                "{:<28} {:<22} {:>9} {:>12} {:>12}",
                "topic", "schema", "messages", "start_s", "end_s"
            );
            let secs =
                |t: Option<u64>| t.map_or("-".to_string(), |t| format!("{:.3}", t as f64 * 1e-9));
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
            println!("attachments: {}", s.attachments.join(", "));
            for (k, v) in &s.metadata {
                println!("  {k} = {v}");
            }
            Ok(())
        }
    }
}
