#![forbid(unsafe_code)]
//! Theory-versus-test figures of a session, as in the paper: RMS per point, frequency
//! responses of the harmonic points, their time histories and spectra, sweep PSDs averaged
//! over sweep periods, the gust calibration check, the flutter-test figures and, given a
//! `calibrate model` fit, the model update's residuals. PNG, SVG and
//! CSV per figure and an `index.html` tying them together. The binary's `report` command is
//! this crate's arguments and file writing; `study` draws its figures with [`figure`].

pub mod campaign;
mod data;
mod error;
pub mod figure;
mod figures;
mod flutter;
mod gust_cal;
mod html;
mod model_fit;

pub use data::{Kind, Session, load};
pub use error::ReportError;
pub use figures::{Built, ModelCurve, RATIO_TOLERANCE, build, build_with_curve, ratio_outside};
pub use html::index;
pub use model_fit::{ModelFit, read_model_fit};

/// The model-update section and its figure, from a fit's JSON.
pub mod model_update {
    pub use super::model_fit::{figures, section};
}
