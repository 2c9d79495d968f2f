//! Identity of the model's floating-point code path. Sessions record it so that a replay
//! knows whether the logged predictions can be reproduced bit for bit or only closely.

/// Bump whenever a change may alter any bit of a prediction: another operation order, a new
/// formulation of the same maths, another quadrature, a change in the predictor's use of the
/// model (`gustrig-rig`'s `predictor.rs`). Replays of sessions written under another revision
/// compare predictions by size of difference instead of bits. (Revision 1 is the
/// structure-of-arrays right-hand side; 2, the predictor feeding the gust at the model's step
/// from the cylinder's phase instead of a chord between 256 Hz samples; 3, a sampled gust's
/// rate at a step's ends taken from the step's own segment, and the virtual DAQ's filter
/// stepped exactly.)
pub const NUMERICS_REVISION: u32 = 3;

/// The revision and the target: the same source may round differently on another
/// architecture or with another libm.
pub fn numerics_identity() -> String {
    format!(
        "gustrig-model numerics {NUMERICS_REVISION} ({}-{})",
        std::env::consts::ARCH,
        std::env::consts::OS
    )
}
