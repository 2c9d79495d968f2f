#![forbid(unsafe_code)]
//! Flutter clearance for the gust rig: input-aware modal identification of the coupled
//! flap-bending / torsion pair, the Zimmerman–Weissenburger flutter margin with its
//! uncertainty, its extrapolation against dynamic pressure, a damping-trend second
//! estimate and the airspeed step rule.
//!
//! # Method
//!
//! 1. [`identify()`]: H1 frequency responses (cross-spectrum over input auto-spectrum) of
//!    every output to the known gust angle of attack, averaged over segments. With the
//!    rig's repeated sweep, segments of exactly one period (no window) make the steady
//!    response periodic and the DFT leakage-free ([`Averaging::Periodic`]); otherwise a
//!    Hann-windowed Welch average ([`Averaging::Welch`]). The random error of H1 per line
//!    is the Bendat & Piersol coherence formula (1 - γ²)/(2 n γ²)|H|², with the output
//!    noise power (1 - γ²)G_yy averaged over ±4 neighbouring lines: from 2-4 averages the
//!    per-line value is too noisy to weight with (weights then favour lines whose noise
//!    happened to be small and the σ comes out 1.5-2× too small).
//!    A common-denominator least-squares fit in the discrete-time domain (z = e^{iωT},
//!    LSCF/PolyMAX style) at several model orders seeds a weighted nonlinear least
//!    squares (Levenberg–Marquardt, variable projection) on (f_n, ζ) of the `n_modes`
//!    poles, with each channel's residues and 5 complex polynomial compensation terms
//!    (out-of-band modes, feed-through) eliminated linearly. The inverse normal matrix of
//!    the projected Jacobian, scaled by the weighted residual variance, is the joint
//!    covariance of all (f_n, ζ); it is propagated to (decay rate, ω_d) for the margin.
//! 2. [`flutter_margin()`]: F = A2 (A1/A3) - (A1/A3)² - A0 of the pair's quartic, also in
//!    the Zimmerman–Weissenburger closed form (see [`margin`] for the corrected last
//!    bracket), with first-order σ_F from its gradient and the joint pole covariance.
//! 3. [`fit_margin()`]: weighted quadratic F(q) (Price & Lee), its zero crossing beyond the
//!    last step, U_F = sqrt(2 q_F / ρ), σ by implicit differentiation, and a lower bound
//!    from seeded Monte-Carlo sampling of the coefficients (the 2.3 % quantile).
//! 4. [`damping_trend()`]: ζ(U) extrapolated to zero per mode, with a hump-mode warning.
//! 5. [`next_step_allowed`] / [`shrink_step`]: the step rule.
//! 6. [`Campaign`]: a clearance as it runs, step by step: the samples of each recorded step,
//!    the three estimates and the decision on the next step, live and offline alike.
//!
//! # Why input-aware
//!
//! The gust is the first and second harmonic of the slotted cylinder's rotation, swept
//! through the band. An output-only method (e.g. stochastic subspace identification of
//! the accelerations alone) sees the gust's spectral shape and harmonics in the response
//! and can take them for modes, and it needs white broadband excitation that the rig does
//! not provide. The input is known per tick from the cylinder angle and its calibration,
//! so the FRF removes the excitation's shape and the fit sees only the structure.
//!
//! # Assumptions
//!
//! The aeroelastic system is linear and time-invariant over one airspeed step (small gust
//! amplitude about the trimmed state); the reconstructed gust angle is exact (errors in it
//! bias H1 low, they are not in the σ); the noise is on the outputs; for periodic averaging
//! the record starts after the response to the sweep has settled (several time constants
//! 1/(ζ ω_n) of the lightest damped mode: drop the first sweeps of a step); the band holds
//! `n_modes` modes whose poles are distinct by more than half a frequency line.
//!
//! # Accuracy measured (tests/identification.rs)
//!
//! At 256 Hz with 4-channel records of 4 s sweeps (15-40 Hz, 0.01 + 0.003 rad), sensor
//! noise 0.02 m/s² white plus 0.005 m/s² quantisation: with **4 sweeps (16 s) per step**
//! the worst |ζ error| over 20 seeds is 0.0014 at ζ = 0.12 (σ_ζ 0.0006), 1.0e-4 at
//! ζ = 0.044 and below 2e-5 for ζ ≤ 0.0175; 92-100 % of f and ζ errors lie within 2σ.
//! Over the wider table (2-32 sweeps, with out-of-band modes) a few errors reach 3.0-3.2σ,
//! and for the 0.12-damped mode σ_ζ is about 25 % smaller than the scatter. Two sweeps
//! already give ±0.002 at the nominal noise (worst 0.0020 at ζ = 0.12); four are
//! recommended for margin. With five times the white noise (0.1 m/s²) the lightly damped
//! modes still meet ±0.002 with 4 sweeps, but the 0.12-damped bending mode has
//! σ_ζ ≈ 0.0029 √(4/sweeps), so it needs about 32 sweeps (σ_ζ 0.0010).
//!
//! # Units
//!
//! SI throughout: Hz for f, rad/s for ω, 1/s for decay rates, Pa for dynamic pressure,
//! m/s for airspeed, kg/m³ for density, rad for the gust angle; F is in 1/s⁴. The crate
//! does no I/O and reads no clock.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod campaign;
mod dft;
pub mod error;
pub mod fit_q;
pub mod frf;
pub mod identify;
mod lscf;
pub mod margin;
mod modal_fit;
pub mod model_update;
pub mod order;
pub mod prng;
pub mod step;
pub mod synthetic;
pub mod trend;

pub use campaign::{
    Action, Campaign, CampaignOptions, Decision, IdentifiedStep, StepMode, StepReport, StepSample,
    StopKind, identify_record,
};
pub use error::{FitError, IdError, MarginError, TrendError};
pub use fit_q::{
    LowerBoundMethod, MarginFit, MarginFitOptions, MarginModel, MarginPoint, fit_margin,
    fit_margin_with,
};
pub use frf::Averaging;
pub use frf::FrfEstimate;
pub use identify::{
    FitQuality, IdOptions, Identification, ModeEstimate, frequency_response, identify,
};
pub use margin::{
    MarginEstimate, PolePair, flutter_margin, flutter_margin_closed_form, flutter_margin_gradient,
    flutter_margin_polynomial, flutter_margin_with_covariance,
};
pub use model_update::{
    Candidate, DampingCurve, FittedScale, ModalModel, ModelUpdate, ONSET_DAMPING_RATIO,
    UpdateError, UpdateOptions, UpdateStep, update_model, update_or_reason,
};
pub use order::{BandModes, EXTRA_MODE_MIN_F, EXTRA_MODE_MIN_LINES, identify_band};
pub use step::{StepDecision, StepProposal, StepRule, next_step_allowed, shrink_step};
pub use trend::{
    DAMPING_EXTRAPOLATION_CAVEAT, DampingPoint, DampingTrend, TrendFit, TrendOptions, damping_trend,
};
