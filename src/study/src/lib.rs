#![forbid(unsafe_code)]
//! The paper's computations (Figs. 4-30) with the model alone, as lists of independent cases:
//! `spec` says what decides a study's result and expands it into cases, `cases` runs one,
//! [`execute`] runs many on a rayon pool in case order, `record` is `cases.json` and the merge
//! of shards, `render` the CSV, figures and `summary.json` of a complete study, `emit` the
//! scheduler scripts of a sharded campaign. The binary's `study` command is the arguments and
//! the wiring.

pub mod cases;
pub mod emit;
mod error;
pub mod findings;
mod paper;
pub mod record;
pub mod render;
pub mod spec;

use rayon::prelude::*;

use cases::Context;
pub use error::StudyError;
use record::CaseRecord;
use spec::{Case, Spec};

/// The rig's sample rate: studies (and `gustrig simulate`'s CSV) are sampled like the
/// experiment.
pub const OUTPUT_RATE_HZ: f64 = 256.0;

/// The model outputs a study records, in [`channel_values`] order: the paper's figures'
/// channels, then the rig's tip-body accelerometer (so a session's report draws the model's
/// curve under every accelerometer the rig has).
pub const CHANNELS: [&str; 6] = [
    "root_displacement_m",
    "midspan_flap_accel_mps2",
    "tip_flap_accel_mps2",
    "tip_lag_accel_mps2",
    "tip_twist_rad",
    "body_flap_accel_mps2",
];

pub fn channel_values(o: &gustrig_model::SensorOutputs) -> [f64; 6] {
    [
        o.root_displacement_m,
        o.midspan_flap_accel_mps2,
        o.tip_flap_accel_mps2,
        o.tip_lag_accel_mps2,
        o.tip_twist_rad,
        o.body_flap_accel_mps2,
    ]
}

/// Runs the cases on a pool of `threads` workers (all cores by default), in case order;
/// `on_case` is called as each one finishes (a progress bar). A failed case is a record with
/// its error, not a failed run: the study's outputs show the gap.
pub fn execute(
    spec: &Spec,
    ctx: &Context,
    cases: &[(usize, Case)],
    threads: Option<usize>,
    on_case: &(dyn Fn() + Sync),
) -> Result<Vec<CaseRecord>, StudyError> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        pool = pool.num_threads(n);
    }
    let pool = pool
        .build()
        .map_err(|e| StudyError::Invalid(format!("starting {threads:?} worker threads: {e}")))?;
    Ok(pool.install(|| {
        cases
            .par_iter()
            .map(|(index, case)| {
                let outcome = cases::run(spec, ctx, case);
                on_case();
                let (result, error) = match outcome {
                    Ok(r) => (Some(r), None),
                    Err(e) => (None, Some(e)),
                };
                CaseRecord {
                    index: *index,
                    label: case.label(),
                    result,
                    error,
                }
            })
            .collect()
    }))
}
