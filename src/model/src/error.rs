//! Typed errors of the model.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    #[error("parameter {name} = {value}: expected {expected}")]
    Parameter {
        name: &'static str,
        value: f64,
        expected: String,
    },
    #[error(
        "time step dt_s = {dt_s} is too large for RK4 stability: the fastest mode ({fastest_hz:.1} Hz) needs dt_s <= {max_dt_s:.3e}"
    )]
    UnstableTimeStep {
        dt_s: f64,
        fastest_hz: f64,
        max_dt_s: f64,
    },
    #[error("simulation diverged at t = {time_s:.6} s: state {state} = {value}")]
    Diverged {
        time_s: f64,
        state: String,
        value: f64,
    },
    #[error("static equilibrium not found at U = {airspeed_mps} m/s: {reason}")]
    NoEquilibrium { airspeed_mps: f64, reason: String },
    #[error("mass matrix is not positive definite (check masses and inertias)")]
    SingularMass,
    #[error("gust input: {0}")]
    Gust(String),
}

impl ModelError {
    pub(crate) fn param(name: &'static str, value: f64, expected: &str) -> Self {
        ModelError::Parameter {
            name,
            value,
            expected: expected.to_string(),
        }
    }
}
