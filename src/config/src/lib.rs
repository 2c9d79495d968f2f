#![forbid(unsafe_code)]
//! gustrig-config: the typed rig description (`rig-config/*.toml`), validated on load and
//! mapped onto the model crate's parameters.
//!
//! Loading is all-or-nothing: a `RigConfig` only exists once every value and cross-field rule
//! has passed, and every rejection names the file, the dotted key, the value and what was
//! expected. Nothing here panics on input.

mod error;
mod parse;
mod resolve;
mod schema;
mod summary;
mod validate;

pub use error::{ConfigError, Issue, Location};
pub use resolve::{SupportRef, SupportSelect};
pub use schema::{
    Aero, Calibration, DampingModel, GustGenerator, InertiaAssignment, Integration, OneraSet,
    Polar, Realtime, RigConfig, RigInfo, Root, Safety, SensorChannel, SensorKind, SensorUnit,
    Sensors, SpeedControl, StallLaw, Structure, Support, TipBody, Truth, Tunnel, Wing,
};
pub use summary::{Derived, Resolved, SupportCheck};
pub use validate::{KR_RANGE_N_PER_M, LOOP_RATE_HZ, REQUIRED_CHANNELS, SCHEMA_VERSION};
