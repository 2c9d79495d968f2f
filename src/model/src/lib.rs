// One exception: the call into the AVX2 instance of the right-hand side (system/simd.rs).
#![deny(unsafe_code)]
//! The aeroelastic model of the flexibly suspended HALE wing (Tang & Dowell): Hodges–Dowell
//! beam in modal form with a flexible root support and tip slender body, ONERA strips, gust
//! inputs, fixed-step RK4, statics, linearisation and flutter; plus signal analysis.
//!
//! Invariant: this crate does no I/O and depends on no runtime crate. Every quantity is SI
//! unless its name says otherwise.

// Index loops mirror the summations of the equations (sum_j M_ij q_j ...); iterator chains
// over several parallel arrays would hide the indices the physics is written in.
#![allow(clippy::needless_range_loop)]

pub mod aero;
pub mod bibeam;
pub mod error;
pub mod gust;
pub mod harmonics;
pub mod linear;
pub mod modes;
pub mod numerics;
pub mod params;
pub mod quadrature;
pub mod signal;
pub mod statics;
pub mod structure;
pub mod system;

pub use bibeam::{Bibeam, BibeamMode};
pub use error::ModelError;
pub use gust::{GustCalibration, GustInput, GustSignal, SampledGust, Side, SpanDistribution};
pub use linear::{FlutterResult, NaturalMode, flutter_sweep, natural_modes};
pub use modes::ModeKind;
pub use numerics::{NUMERICS_REVISION, numerics_identity};
pub use params::{DampingModel, InertiaAssignment, ModelParams};
pub use statics::{StaticSolution, static_equilibrium};
pub use system::{Flow, HarmonicGust, Model, RhsData, SensorOutputs, Snapshot};
