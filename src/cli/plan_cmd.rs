//! `gustrig plan check PLAN --rig RIG [--json]`: the dry run of a test plan against a rig.

use std::path::PathBuf;

use clap::Subcommand;
use gustrig_config::RigConfig;
use gustrig_control::TestPlan;

use crate::exit::{CmdResult, bad_input, runtime};
use crate::run::plan_check;

#[derive(Debug, Subcommand)]
pub enum PlanCommand {
    /// Check a plan against a rig before anything moves: expanded points, durations, total
    /// time, drive speed and predicted flutter margin per point (exit 2 naming file, point
    /// and key; 3 when the flutter rule refuses a point).
    Check {
        plan: PathBuf,
        #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
        rig: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(c: PlanCommand) -> CmdResult {
    match c {
        PlanCommand::Check { plan, rig, json } => {
            let cfg = RigConfig::load(&rig).map_err(bad_input)?;
            let plan = crate::run::plan_for_rig(TestPlan::load(&plan).map_err(bad_input)?, &cfg);
            let checked = plan_check::check(&cfg, &plan, true)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&checked).map_err(runtime)?
                );
            } else {
                println!("{}", checked.table());
            }
            Ok(())
        }
    }
}
