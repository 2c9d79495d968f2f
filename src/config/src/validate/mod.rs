//! Value and cross-field rules. Ranges are deliberately tight "plausible for a wind-tunnel
//! model" bounds, not just "positive": their main job is to catch unit mistakes (a span in cm,
//! a stiffness in N/mm) that would otherwise load and silently predict nonsense. Every issue
//! is collected, so one run shows everything that needs fixing.

mod aero;
mod checker;
mod gust;
mod root;
mod safety;
mod sensors;
mod structure;
#[cfg(test)]
mod tests;
mod truth;

pub(crate) use checker::Checker;

use crate::error::ConfigError;
use crate::schema::{RigConfig, SensorKind};

/// The CAN protocol, SYNC and sample timestamps are all built on this rate.
pub const LOOP_RATE_HZ: u32 = 256;
/// The only schema this crate reads.
pub const SCHEMA_VERSION: u32 = 1;
/// Channels the model mapping and the safety supervisor need, with their kinds.
pub const REQUIRED_CHANNELS: [(&str, SensorKind); 4] = [
    ("root_displacement", SensorKind::Displacement),
    ("midspan_flap_accel", SensorKind::Accelerometer),
    ("tip_flap_accel", SensorKind::Accelerometer),
    ("body_flap_accel", SensorKind::Accelerometer),
];
/// Plausible range of a root spring (N/m): below it is a wing on a string, above it a clamp.
pub const KR_RANGE_N_PER_M: (f64, f64) = (0.1, 1.0e5);

pub(crate) fn quoted(s: &str) -> String {
    format!("{s:?}")
}

impl RigConfig {
    /// Re-runs every rule; `load` and `from_toml_str` already did, this is for configs that
    /// were modified in code.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut c = Checker::default();
        self.check_rig(&mut c);
        self.check_wing(&mut c);
        self.check_tip_body(&mut c);
        self.check_root(&mut c);
        self.check_structure(&mut c);
        self.check_aero(&mut c);
        self.check_integration(&mut c);
        self.check_gust_generator(&mut c);
        self.check_sensors(&mut c);
        self.check_tunnel(&mut c);
        self.check_safety(&mut c);
        self.check_realtime(&mut c);
        self.check_truth(&mut c);
        c.finish(&self.file)
    }
}
