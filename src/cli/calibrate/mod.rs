//! `gustrig calibrate`: fit the rig's inputs to sessions. `gust`: the gust generator's
//! calibration from gust-probe dwells.

mod gust;
mod harmonics;
mod model;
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
}

pub fn run(c: CalibrateCommand) -> CmdResult {
    match c {
        CalibrateCommand::Gust(a) => gust::run(a),
        CalibrateCommand::Model(a) => model::run(a),
    }
}

/// `v` rounded to `digits` decimals, for the values a rig file is written with.
pub(crate) fn round_to(v: f64, digits: i32) -> f64 {
    let p = 10f64.powi(digits);
    (v * p).round() / p
}

/// Today's UTC date (YYYY-MM-DD), for provenance.
pub(crate) fn today() -> String {
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    // Civil from days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}
