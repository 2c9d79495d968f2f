//! `gustrig calibrate`: fit the rig's inputs to sessions. `gust`: the gust generator's
//! calibration from gust-probe dwells.

mod gust;
mod model;
mod model_campaign;
mod model_sigma;
mod model_sweep;
mod rig_text;

use clap::Subcommand;

use crate::exit::CmdResult;

#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Fit the gust generator's calibration (first and second harmonic per airspeed and
    /// frequency, convection delay) to gust-probe dwells; write a calibrated rig file.
    Gust(gust::GustArgs),
    /// Fit rig-file parameters (stiffness, damping, support, gust scale) to the sessions'
    /// harmonic dwells; write the fitted rig file with σ and correlations.
    Model(model::ModelArgs),
    /// Join the tables of `calibrate model DIR --per-session --shard I/N` runs into the
    /// campaign's table.
    Merge(crate::campaign_table::MergeArgs),
}

pub fn run(c: CalibrateCommand) -> CmdResult {
    match c {
        CalibrateCommand::Gust(a) => gust::run(a),
        CalibrateCommand::Model(a) => model::run(a),
        CalibrateCommand::Merge(m) => model_campaign::merge(m),
    }
}

/// `v` rounded to `digits` decimals, for the values a rig file is written with.
pub(crate) fn round_to(v: f64, digits: i32) -> f64 {
    let p = 10f64.powi(digits);
    (v * p).round() / p
}

/// Today's UTC date (YYYY-MM-DD), for provenance.
pub(crate) fn today() -> String {
    let now_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    gustrig_telemetry::utc::format_rfc3339(now_ns)[..10].to_string()
}
