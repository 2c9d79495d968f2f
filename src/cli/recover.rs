//! `gustrig recover DAMAGED.mcap -o FIXED.mcap`: salvage a session whose writer died.
//! Exit 0 when nothing was lost, 3 when some was, 1 when nothing could be recovered.

use std::path::PathBuf;

use clap::Args;
use gustrig_telemetry::{TelemetryError, recover};

use crate::exit::{CmdResult, Failure, bad_input, runtime};

#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged or unfinished session file.
    pub input: PathBuf,
    /// Where to write the repaired session.
    #[arg(short = 'o', long = "out")]
    pub output: PathBuf,
}

pub fn run(a: RecoverArgs) -> CmdResult {
    if !a.input.is_file() {
        return Err(bad_input(anyhow::anyhow!(
            "{}: no such file",
            a.input.display()
        )));
    }
    if a.input.canonicalize().ok() == a.output.canonicalize().ok() {
        // Recovery reads everything first, but a crash mid-write would destroy the only copy.
        return Err(bad_input(anyhow::anyhow!(
            "output must differ from the input"
        )));
    }
    let r = match recover(&a.input, &a.output) {
        Ok(r) => r,
        Err(e @ TelemetryError::NothingRecovered { .. }) => return Err(runtime(e)),
        Err(e @ TelemetryError::NotMcap { .. }) => return Err(bad_input(e)),
        Err(e) => return Err(runtime(e)),
    };
    println!(
        "recovered {} messages, {} chunks, {} attachments, {} metadata records into {}",
        r.messages_recovered,
        r.chunks_recovered,
        r.attachments_recovered,
        r.metadata_recovered,
        a.output.display()
    );
    let lost = if r.complete || r.messages_lost_estimate > 0 {
        format!("about {}", r.messages_lost_estimate)
    } else {
        // Cut exactly between chunks: whatever the writer still held is unknowable.
        "unknown (the file ends between chunks)".into()
    };
    println!("lost: {lost} messages, {} damaged chunks", r.chunks_damaged);
    for n in &r.notes {
        eprintln!("  {n}");
    }
    if r.lossy() {
        return Err(Failure::Interlock(anyhow::anyhow!(
            "partial recovery: {} is incomplete",
            a.input.display()
        )));
    }
    Ok(())
}
