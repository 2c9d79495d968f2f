//! `gustrig config check FILE`: validate a rig file and print the resolved configuration.

use std::path::PathBuf;

use clap::Subcommand;
use gustrig_config::RigConfig;

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Validate a rig configuration and print it resolved (exit 2 with the reason if invalid).
    Check {
        file: PathBuf,
        /// Print the resolved configuration as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(c: ConfigCommand) -> CmdResult {
    match c {
        ConfigCommand::Check { file, json } => {
            let cfg = RigConfig::load(&file).map_err(bad_input)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&cfg.resolved()).map_err(runtime)?
                );
            } else {
                println!("{}: valid", file.display());
                println!("{}", cfg.resolved_summary());
            }
            Ok(())
        }
    }
}
