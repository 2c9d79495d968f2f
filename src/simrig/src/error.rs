//! Typed errors of the virtual rig.

use std::path::PathBuf;

use gustrig_frames::EncodeError;
use gustrig_model::ModelError;
use gustrig_rig::CanError;

/// Why a fault schedule was rejected. Entry errors name the `[[fault]]`
/// index (0-based, in file order) and the offending field, so a typo points
/// at one line of the file.
#[derive(Debug, thiserror::Error)]
pub enum FaultError {
    #[error("cannot read fault schedule {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("fault schedule is not valid TOML: {0}")]
    Syntax(String),
    #[error("fault schedule: top-level key {key:?} is not allowed (only [[fault]] entries)")]
    UnknownTopLevel { key: String },
    #[error("fault schedule: `fault` must be an array of tables ([[fault]])")]
    NotAnArray,
    #[error("fault[{index}].{field}: {message}")]
    Entry {
        index: usize,
        field: &'static str,
        message: String,
    },
    #[error(
        "fault[{index}]: unknown field {field:?}; allowed: at_s, duration_s, kind, node, channel, magnitude"
    )]
    UnknownField { index: usize, field: String },
}

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("rig configuration: {0}")]
    Config(#[from] gustrig_config::ConfigError),
    #[error("truth plant: {0}")]
    Model(#[from] ModelError),
    #[error("fault schedule: {0}")]
    Faults(#[from] FaultError),
    #[error("CAN port of the {node} node: {source}")]
    Can {
        node: &'static str,
        #[source]
        source: CanError,
    },
    #[error("encoding a frame of the {node} node: {source}")]
    Encode {
        node: &'static str,
        #[source]
        source: EncodeError,
    },
    /// The plant rate must divide the SYNC period exactly, or DAQ samples
    /// would drift against the SYNC instants.
    #[error("integration.dt_s = {dt_s} s is not 1/N s with N a multiple of 256")]
    PlantRate { dt_s: f64 },
    #[error("{0} is not attached to a bus: call attach() first")]
    NotAttached(&'static str),
    #[error("invalid simulation option {name} = {value}: {expected}")]
    Option {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}
