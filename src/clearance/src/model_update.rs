//! The fourth estimate: the model updated to the measured modes (a flutterometer in the sense
//! of Lind & Brenner). The data-based margins extrapolate a curve through the steps, and this
//! wing's torsion mode is a hump mode whose F(q) and ζ(U) bend down near flutter faster than
//! any low-order fit through the steps below; the aeroelastic model knows that shape. So
//! scale factors of the model's uncertain parameters (stiffnesses, structural damping) are
//! fitted, by weighted Levenberg–Marquardt, to every identified (f, ζ) of the steps so far,
//! and the updated model's flutter onset is the estimate, with a lower bound from the
//! parameters' covariance (its sigma points).
//!
//! The model is behind [`ModalModel`] so this crate stays free of the aeroelastic code (the
//! session implements it with the predictor's model; tests with a synthetic pair).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::campaign::StepMode;

/// A parametrised aeroelastic model: its in-band modes at an airspeed and its flutter speed,
/// with parameter i scaled by `exp(theta[i])`.
pub trait ModalModel {
    /// The model's structure in a few words (the candidates differ in it).
    fn name(&self) -> String;
    /// Names of the scaled parameters, e.g. `wing.gj_n_m2`.
    fn parameter_names(&self) -> Vec<String>;
    /// Frequency (Hz) and damping ratio of the model's modes near the clearance band.
    fn modes(&self, theta: &[f64], airspeed_mps: f64) -> Result<Vec<(f64, f64)>, String>;
    /// The damping ratio of the band's least damped mode against airspeed, from `from_mps`
    /// upward to `to_mps` (or the model's own ceiling) or its first zero crossing.
    fn damping_curve(
        &self,
        theta: &[f64],
        from_mps: f64,
        to_mps: f64,
    ) -> Result<DampingCurve, String>;
}

/// The least damped mode of the band against airspeed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DampingCurve {
    /// (airspeed m/s, damping ratio), by increasing airspeed.
    pub points: Vec<(f64, f64)>,
    /// The same over the modes inside the identification band only, the ones a step measures
    /// and trips on; empty: the same as `points`.
    pub band_points: Vec<(f64, f64)>,
    /// The zero crossing, where the model's own search bisected one (m/s).
    pub crossing_mps: Option<f64>,
}

/// The updated model's flutter onset: the least damped mode of the band at this damping ratio.
/// This wing's torsion-like mode is a hump mode whose damping can touch zero tangentially
/// (ζ within 3e-4 of zero over 38-42 m/s at `gj_scale` 0.9), so whether and where it crosses
/// zero jumps with a 0.3 % change of EI (38.9 m/s or, the next mode, 62.5 m/s); the speed at
/// which ζ reaches a small positive value moves continuously with the parameters, and errs
/// low (safe) by about ε over the slope, 0.3-0.5 m/s.
pub const ONSET_DAMPING_RATIO: f64 = 5e-4;

impl DampingCurve {
    /// The first speed at which the damping ratio falls to `zeta` (linear between points), or
    /// the zero crossing if that comes first.
    pub fn speed_at(&self, zeta: f64) -> Option<f64> {
        Self::first_at(&self.points, zeta, self.crossing_mps)
    }

    /// [`Self::speed_at`] over the modes a step measures: where a step would trip.
    pub fn band_speed_at(&self, zeta: f64) -> Option<f64> {
        if self.band_points.is_empty() {
            return self.speed_at(zeta);
        }
        Self::first_at(&self.band_points, zeta, self.crossing_mps)
    }

    fn first_at(points: &[(f64, f64)], zeta: f64, crossing_mps: Option<f64>) -> Option<f64> {
        // Already there at the curve's first speed.
        let mut at = points.first().filter(|p| p.1 <= zeta).map(|p| p.0);
        for w in points.windows(2) {
            let ((u0, z0), (u1, z1)) = (w[0], w[1]);
            if at.is_none() && z0 > zeta && z1 <= zeta {
                at = Some(u0 + (z0 - zeta) / (z0 - z1) * (u1 - u0));
                break;
            }
        }
        match (at, crossing_mps) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

/// The measured modes of one step, as the update sees them.
#[derive(Debug, Clone, Copy)]
pub struct UpdateStep<'a> {
    /// Mean airspeed of the step (m/s).
    pub airspeed_mps: f64,
    /// Its identified pair.
    pub modes: &'a [StepMode],
    /// Further identified modes (a support mode): fitted like the pair; a structure without
    /// such a mode cannot explain them.
    pub extra_modes: &'a [StepMode],
}

impl UpdateStep<'_> {
    fn all_modes(&self) -> impl Iterator<Item = &StepMode> {
        self.modes.iter().chain(self.extra_modes)
    }
}

/// Model-error floors on the residuals: the identification's σ alone would let one
/// well-identified but nonlinearly biased step take all the weight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct UpdateOptions {
    /// Relative floor on σ_f (1).
    pub frequency_floor: f64,
    /// Relative floor on σ_ζ (1).
    pub damping_floor_relative: f64,
    /// Absolute floor on σ_ζ (1).
    pub damping_floor_absolute: f64,
    /// Levenberg–Marquardt iterations at most.
    pub max_iterations: usize,
    /// Factor of the lower bound's σ (2: about a 97.7 % one-sided bound).
    pub lower_bound_sigmas: f64,
    /// A candidate fitting worse than this χ² per degree of freedom does not explain the data.
    pub max_chi2_per_dof: f64,
    /// `safety.min_damping_ratio`: the update says where the damping reaches it.
    pub trip_damping_ratio: f64,
    /// The onset is searched up to this factor times the highest measured step (1), the margin
    /// fit's range (4× its dynamic pressure): what lies further out decides no step, and a
    /// stable sigma point would otherwise sweep the model to the tunnel's ceiling.
    pub search_factor: f64,
}

impl UpdateOptions {
    /// The defaults, with the rig's `safety.min_damping_ratio` as the trip level.
    pub fn tripping_at(min_damping_ratio: f64) -> Self {
        Self {
            trip_damping_ratio: min_damping_ratio,
            ..Self::default()
        }
    }
}

impl Default for UpdateOptions {
    fn default() -> Self {
        Self {
            frequency_floor: 0.003,
            damping_floor_relative: 0.05,
            damping_floor_absolute: 5e-4,
            max_iterations: 12,
            lower_bound_sigmas: 2.0,
            max_chi2_per_dof: 4.0,
            trip_damping_ratio: 0.005,
            search_factor: 2.0,
        }
    }
}

/// One fitted scale factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct FittedScale {
    /// The parameter's name.
    pub name: String,
    /// Fitted factor on the model's value (1).
    pub scale: f64,
    /// Its standard deviation (1).
    pub scale_sigma: f64,
}

/// One candidate structure and how well it fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Candidate {
    /// [`ModalModel::name`].
    pub model: String,
    /// χ² per degree of freedom after its update (1).
    pub chi2_per_dof: f64,
    /// It explains the measured modes about as well as the best candidate.
    #[serde(default)]
    pub consistent: bool,
    /// Its updated flutter speed, for a consistent candidate (m/s).
    #[serde(default)]
    pub flutter_speed_mps: Option<f64>,
    /// Its lower bound (m/s).
    #[serde(default)]
    pub flutter_speed_lower_mps: Option<f64>,
    /// The fitted θ (natural logarithms of the scales): the next step's fit starts there.
    #[serde(default)]
    pub log_scales: Vec<f64>,
}

/// A candidate is consistent with the data while its χ² is within this factor of the best
/// one's (or within the errors, χ²/dof ≤ 1) and within [`UpdateOptions::max_chi2_per_dof`]:
/// on the virtual rig the wrong support model fits 1.3-1.7x worse than the right one over 4-9
/// steps, too little to choose by, so the consistent candidate with the lowest bound decides
/// (the safe side).
pub const CONSISTENT_CHI2_RATIO: f64 = 3.0;

/// The updated model and its flutter speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ModelUpdate {
    /// The chosen structure: of the candidates consistent with the data, the one with the
    /// lowest lower bound.
    pub model: String,
    /// Every candidate fitted.
    pub candidates: Vec<Candidate>,
    /// The fitted scale factors.
    pub scales: Vec<FittedScale>,
    /// Weighted residual sum of squares per degree of freedom, after the update (1).
    pub chi2_per_dof: f64,
    /// The same before it (all scales 1).
    pub chi2_per_dof_initial: f64,
    /// The updated model's flutter speed (m/s).
    pub flutter_speed_mps: Option<f64>,
    /// Its σ: the distance to the lower bound over `lower_bound_sigmas` (m/s).
    pub flutter_speed_sigma_mps: Option<f64>,
    /// The lowest flutter speed at the parameters' sigma points, `lower_bound_sigmas` standard
    /// deviations along each principal axis of their covariance (m/s).
    pub flutter_speed_lower_mps: Option<f64>,
    /// Where the updated model's least damped mode reaches `trip_damping_ratio`
    /// (`safety.min_damping_ratio`), the speed at which a step would trip (m/s).
    #[serde(default)]
    pub trip_damping_speed_mps: Option<f64>,
    /// The lowest such speed at the same sigma points as the flutter speed's lower bound (m/s).
    #[serde(default)]
    pub trip_damping_speed_lower_mps: Option<f64>,
    /// Model evaluations spent (modes at one airspeed, or one flutter search).
    pub evaluations: usize,
}

/// Why no update.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UpdateError {
    /// Fewer observations than parameters.
    #[error("{observations} measured frequencies and damping ratios for {parameters} parameters")]
    TooFewObservations {
        /// (f, ζ) values available.
        observations: usize,
        /// Parameters to fit.
        parameters: usize,
    },
    /// The model failed.
    #[error("model: {0}")]
    Model(String),
    /// The normal matrix is singular (a parameter the data do not see).
    #[error("the data do not determine the parameters (singular normal matrix)")]
    Singular,
}

struct Residuals<'a> {
    model: &'a dyn ModalModel,
    steps: &'a [UpdateStep<'a>],
    opts: UpdateOptions,
    evaluations: usize,
}

impl Residuals<'_> {
    fn observations(&self) -> usize {
        self.steps.iter().map(|s| 2 * s.all_modes().count()).sum()
    }

    /// Normalised residuals: each measured mode against the model mode nearest in frequency
    /// (one model mode per measured mode).
    fn eval(&mut self, theta: &[f64]) -> Result<DVector<f64>, UpdateError> {
        let o = self.opts;
        let mut r = Vec::with_capacity(self.observations());
        for s in self.steps {
            self.evaluations += 1;
            let model = self
                .model
                .modes(theta, s.airspeed_mps)
                .map_err(UpdateError::Model)?;
            let mut used = vec![false; model.len()];
            for m in s.all_modes() {
                let sf = m
                    .frequency_sigma_hz
                    .hypot(o.frequency_floor * m.frequency_hz);
                let sz = m.damping_ratio_sigma.hypot(
                    o.damping_floor_relative * m.damping_ratio.abs() + o.damping_floor_absolute,
                );
                let best = model
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !used[*i])
                    .min_by(|a, b| {
                        (a.1.0 - m.frequency_hz)
                            .abs()
                            .total_cmp(&(b.1.0 - m.frequency_hz).abs())
                    });
                match best {
                    Some((i, &(f, z))) => {
                        used[i] = true;
                        r.push((m.frequency_hz - f) / sf);
                        r.push((m.damping_ratio - z) / sz);
                    }
                    // A measured mode the model lacks: a large, constant residual that no
                    // parameter can reduce, so it weighs on χ² but not on the fit.
                    None => r.extend([10.0, 10.0]),
                }
            }
        }
        Ok(DVector::from_vec(r))
    }

    fn jacobian(&mut self, theta: &[f64], r0: &DVector<f64>) -> Result<DMatrix<f64>, UpdateError> {
        const H: f64 = 1e-3;
        let mut j = DMatrix::zeros(r0.len(), theta.len());
        for k in 0..theta.len() {
            let mut t = theta.to_vec();
            t[k] += H;
            let rk = self.eval(&t)?;
            j.set_column(k, &((rk - r0) / H));
        }
        Ok(j)
    }
}

/// Fit each candidate structure's scale factors to the measured modes and give the flutter
/// speed of the consistent candidate (see [`CONSISTENT_CHI2_RATIO`]) with the lowest bound.
/// `previous`: the candidates of the last update, whose fits start this one's (a step adds
/// little, so the fit converges in an iteration or two instead of a dozen).
pub fn update_model(
    models: &[&dyn ModalModel],
    steps: &[UpdateStep<'_>],
    opts: &UpdateOptions,
    previous: &[Candidate],
) -> Result<ModelUpdate, UpdateError> {
    let mut fits = Vec::new();
    let mut last_err = UpdateError::Model("no candidate model".into());
    for m in models {
        let name = m.name();
        let start = previous
            .iter()
            .find(|c| c.model == name)
            .map(|c| c.log_scales.as_slice());
        match fit(*m, steps, opts, start) {
            Ok(f) => fits.push((*m, f)),
            Err(e) => last_err = e,
        }
    }
    let best = fits
        .iter()
        .map(|(_, f)| f.chi2 / f.dof)
        .fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        return Err(last_err);
    }
    let mut candidates = Vec::new();
    let mut chosen: Option<ModelUpdate> = None;
    let mut evaluations = 0;
    for (m, f) in fits {
        let chi2 = f.chi2 / f.dof;
        evaluations += f.evaluations;
        // Within the errors (χ² per dof up to 1) is consistent whatever the best achieved.
        let consistent =
            chi2 <= (CONSISTENT_CHI2_RATIO * best).max(1.0) && chi2 <= opts.max_chi2_per_dof;
        // The best fit is always finished, so there is an update to report even when it does
        // not explain the data (the decision then ignores it).
        if !(consistent || chi2 == best) {
            candidates.push(Candidate {
                model: m.name(),
                chi2_per_dof: chi2,
                consistent,
                flutter_speed_mps: None,
                flutter_speed_lower_mps: None,
                log_scales: f.theta.clone(),
            });
            continue;
        }
        let log_scales = f.theta.clone();
        let u = finish(m, steps, f, opts)?;
        evaluations += u.evaluations;
        candidates.push(Candidate {
            model: u.model.clone(),
            chi2_per_dof: chi2,
            consistent,
            flutter_speed_mps: u.flutter_speed_mps,
            flutter_speed_lower_mps: u.flutter_speed_lower_mps,
            log_scales,
        });
        let key = |u: &ModelUpdate| u.flutter_speed_lower_mps.unwrap_or(f64::INFINITY);
        let take = match &chosen {
            None => true,
            Some(c) => consistent && key(&u) < key(c),
        };
        if take {
            chosen = Some(u);
        }
    }
    let mut u = chosen.ok_or(last_err)?;
    u.candidates = candidates;
    u.evaluations = evaluations;
    Ok(u)
}

/// [`update_model`] as a clearance reports it: the update, or why there is none (fewer than two
/// identified steps, or the fit's error).
pub fn update_or_reason(
    models: &[&dyn ModalModel],
    steps: &[UpdateStep<'_>],
    opts: &UpdateOptions,
    previous: &[Candidate],
) -> (Option<ModelUpdate>, Option<String>) {
    if steps.len() < 2 {
        return (None, Some("one step: the update needs at least two".into()));
    }
    match update_model(models, steps, opts, previous) {
        Ok(u) => (Some(u), None),
        Err(e) => (None, Some(e.to_string())),
    }
}

struct Fit {
    theta: Vec<f64>,
    cov: DMatrix<f64>,
    chi2: f64,
    chi2_initial: f64,
    dof: f64,
    evaluations: usize,
}

fn fit(
    model: &dyn ModalModel,
    steps: &[UpdateStep<'_>],
    opts: &UpdateOptions,
    start: Option<&[f64]>,
) -> Result<Fit, UpdateError> {
    let p = model.parameter_names().len();
    let mut res = Residuals {
        model,
        steps,
        opts: *opts,
        evaluations: 0,
    };
    let n = res.observations();
    if n <= p {
        return Err(UpdateError::TooFewObservations {
            observations: n,
            parameters: p,
        });
    }
    let dof = (n - p) as f64;
    let mut theta = vec![0.0; p];
    let mut r = res.eval(&theta)?;
    let chi2_initial = r.norm_squared();
    if let Some(s) = start.filter(|s| s.len() == p && s.iter().all(|t| t.abs() <= 1.0)) {
        theta = s.to_vec();
        r = res.eval(&theta)?;
    }
    let mut lambda = 1e-2;
    let mut j = res.jacobian(&theta, &r)?;
    for _ in 0..opts.max_iterations {
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let mut accepted = false;
        let mut converged = false;
        for _ in 0..8 {
            let mut a = jtj.clone();
            for k in 0..p {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = theta.iter().zip(step.iter()).map(|(t, d)| t + d).collect();
            // A factor beyond e^±1 is not an update but a different wing.
            if trial.iter().any(|t| t.abs() > 1.0) {
                lambda *= 10.0;
                continue;
            }
            let rt = res.eval(&trial)?;
            if rt.norm_squared() < r.norm_squared() {
                // Converged: a step far inside the parameters' σ, or no χ² left to gain.
                converged = step.amax() < 1e-4
                    || r.norm_squared() - rt.norm_squared() < 1e-6 * r.norm_squared();
                theta = trial;
                r = rt;
                lambda = (lambda * 0.3).max(1e-7);
                accepted = true;
                break;
            }
            lambda *= 10.0;
        }
        if !accepted || converged {
            break;
        }
        j = res.jacobian(&theta, &r)?;
        let g = j.transpose() * &r;
        if g.amax() < 1e-9 {
            break;
        }
    }
    let chi2 = r.norm_squared();
    let jtj = j.transpose() * &j;
    let cov = jtj
        .try_inverse()
        .ok_or(UpdateError::Singular)?
        .scale((chi2 / dof).max(1.0));
    Ok(Fit {
        theta,
        cov,
        chi2,
        chi2_initial,
        dof,
        evaluations: res.evaluations,
    })
}

/// The chosen fit's flutter speed and its lower bound.
fn finish(
    model: &dyn ModalModel,
    steps: &[UpdateStep<'_>],
    fit: Fit,
    opts: &UpdateOptions,
) -> Result<ModelUpdate, UpdateError> {
    let Fit {
        theta,
        cov,
        chi2,
        chi2_initial,
        dof,
        evaluations: _,
    } = fit;
    let mut evaluations = 0;
    let scales = model
        .parameter_names()
        .into_iter()
        .enumerate()
        .map(|(k, name)| FittedScale {
            name,
            scale: theta[k].exp(),
            scale_sigma: theta[k].exp() * cov[(k, k)].max(0.0).sqrt(),
        })
        .collect();
    // From the highest measured step: below it the wing was seen to be stable, and each
    // damping curve is most of the update's cost.
    let from = steps
        .iter()
        .map(|s| s.airspeed_mps)
        .fold(f64::NEG_INFINITY, f64::max);
    let to = opts.search_factor * from;
    evaluations += 1;
    let curve = model
        .damping_curve(&theta, from, to)
        .map_err(UpdateError::Model)?;
    let uf = curve.speed_at(ONSET_DAMPING_RATIO);
    let trip_speed = curve.band_speed_at(opts.trip_damping_ratio);
    // The lower bound at the sigma points θ ± k·√λ·v along the covariance's principal axes,
    // not by a gradient: the onset of a hump mode whose damping barely touches the onset level
    // jumps with the parameters (to the next mode, 20 m/s higher, in one direction), and the
    // minimum over the points sees the side that matters.
    let eig = nalgebra::SymmetricEigen::new(cov.clone());
    let mut lower = uf;
    let mut trip_lower = trip_speed;
    if uf.is_some() || trip_speed.is_some() {
        for (k, lam) in eig.eigenvalues.iter().enumerate() {
            let d = eig.eigenvectors.column(k) * (opts.lower_bound_sigmas * lam.max(0.0).sqrt());
            for sign in [1.0, -1.0] {
                let t: Vec<f64> = theta
                    .iter()
                    .zip(d.iter())
                    .map(|(t, d)| t + sign * d)
                    .collect();
                evaluations += 1;
                let c = model
                    .damping_curve(&t, from, to)
                    .map_err(UpdateError::Model)?;
                if let (Some(u0), Some(u)) = (uf, c.speed_at(ONSET_DAMPING_RATIO)) {
                    lower = Some(lower.unwrap_or(u0).min(u));
                }
                if let (Some(u0), Some(u)) = (trip_speed, c.band_speed_at(opts.trip_damping_ratio))
                {
                    trip_lower = Some(trip_lower.unwrap_or(u0).min(u));
                }
            }
        }
    }
    let sigma = match (uf, lower) {
        (Some(u), Some(l)) => Some((u - l) / opts.lower_bound_sigmas),
        _ => None,
    };
    Ok(ModelUpdate {
        model: model.name(),
        candidates: Vec::new(),
        scales,
        chi2_per_dof: chi2 / dof,
        chi2_per_dof_initial: chi2_initial / dof,
        flutter_speed_mps: uf,
        flutter_speed_sigma_mps: sigma,
        flutter_speed_lower_mps: lower,
        trip_damping_speed_mps: trip_speed,
        trip_damping_speed_lower_mps: trip_lower,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::BinarySection;

    /// The Wright & Cooper binary wing with its bending and torsion stiffness scaled.
    struct Binary {
        base: BinarySection,
        name: &'static str,
    }

    impl Binary {
        fn section(&self, theta: &[f64]) -> BinarySection {
            let mut s = self.base.clone();
            s.stiffness[(0, 0)] *= theta[0].exp();
            s.stiffness[(1, 1)] *= theta[1].exp();
            s
        }
    }

    fn modes_of(s: &BinarySection, u: f64) -> Vec<(f64, f64)> {
        s.eigenvalues(u)
            .into_iter()
            .filter(|l| l.im > 0.0)
            .map(|l| (l.im / (2.0 * std::f64::consts::PI), -l.re / l.norm()))
            .collect()
    }

    impl ModalModel for Binary {
        fn name(&self) -> String {
            self.name.into()
        }
        fn parameter_names(&self) -> Vec<String> {
            vec!["ei".into(), "gj".into()]
        }
        fn modes(&self, theta: &[f64], u: f64) -> Result<Vec<(f64, f64)>, String> {
            Ok(modes_of(&self.section(theta), u))
        }
        fn damping_curve(&self, theta: &[f64], from: f64, to: f64) -> Result<DampingCurve, String> {
            let s = self.section(theta);
            let mut c = DampingCurve::default();
            let mut u = from;
            while u <= to {
                let z = modes_of(&s, u)
                    .iter()
                    .map(|m| m.1)
                    .fold(f64::INFINITY, f64::min);
                c.points.push((u, z));
                if z < 0.0 {
                    c.crossing_mps = s.flutter_speed_bisection(u - 1.0, u);
                    break;
                }
                u += 1.0;
            }
            Ok(c)
        }
    }

    fn measured(truth: &BinarySection, speeds: &[f64]) -> Vec<Vec<StepMode>> {
        speeds
            .iter()
            .map(|&u| {
                modes_of(truth, u)
                    .into_iter()
                    .map(|(f, z)| StepMode {
                        frequency_hz: f,
                        frequency_sigma_hz: 1e-3 * f,
                        damping_ratio: z,
                        damping_ratio_sigma: 2e-3,
                    })
                    .collect()
            })
            .collect()
    }

    fn steps_of<'a>(speeds: &[f64], modes: &'a [Vec<StepMode>]) -> Vec<UpdateStep<'a>> {
        speeds
            .iter()
            .zip(modes)
            .map(|(&u, m)| UpdateStep {
                airspeed_mps: u,
                modes: m,
                extra_modes: &[],
            })
            .collect()
    }

    #[test]
    fn the_update_recovers_the_stiffness_and_the_flutter_onset() {
        let model = Binary {
            base: BinarySection::wright_cooper(),
            name: "binary",
        };
        let truth = model.section(&[0.05f64.ln_1p(), (-0.07f64).ln_1p()]);
        let uf_truth = truth
            .flutter_speed_bisection(50.0, 250.0)
            .expect("flutters");
        // Steps at 50-75 % of the truth's flutter speed only.
        let speeds: Vec<f64> = (0..6).map(|k| uf_truth * (0.5 + 0.05 * k as f64)).collect();
        let modes = measured(&truth, &speeds);
        let steps = steps_of(&speeds, &modes);
        let u = update_model(&[&model], &steps, &UpdateOptions::default(), &[]).expect("update");
        assert!((u.scales[0].scale - 1.05).abs() < 1e-4, "{:?}", u.scales);
        assert!((u.scales[1].scale - 0.93).abs() < 1e-4, "{:?}", u.scales);
        assert!(u.chi2_per_dof < 1e-6 && u.chi2_per_dof_initial > 1.0);
        let onset = u.flutter_speed_mps.expect("onset");
        // The onset (ζ = 5e-4) is just below the crossing, and the bound below both.
        assert!(
            onset < uf_truth && onset > 0.98 * uf_truth,
            "{onset} vs {uf_truth}"
        );
        let lower = u.flutter_speed_lower_mps.expect("lower bound");
        assert!(lower < onset && lower > 0.8 * uf_truth, "{lower}");
        let trip = u.trip_damping_speed_mps.expect("trip speed");
        assert!(trip < onset);
        let trip_lower = u.trip_damping_speed_lower_mps.expect("trip bound");
        assert!(
            trip_lower <= trip && trip_lower > 0.8 * trip,
            "{trip_lower} vs {trip}"
        );
    }

    #[test]
    fn of_two_models_the_data_cannot_tell_apart_the_lower_bound_decides() {
        let a = Binary {
            base: BinarySection::wright_cooper(),
            name: "a",
        };
        // A second structure with 3 % more aerodynamic damping fits the measured modes within
        // their errors but flutters later: both are consistent and the lower bound decides.
        let mut b_base = BinarySection::wright_cooper();
        b_base.aero_damping_per_mps *= 1.03;
        let b = Binary {
            base: b_base,
            name: "b",
        };
        let truth = a.section(&[0.0, 0.0]);
        let uf = truth
            .flutter_speed_bisection(50.0, 250.0)
            .expect("flutters");
        let speeds = [0.55 * uf, 0.6 * uf, 0.65 * uf, 0.7 * uf];
        let modes = measured(&truth, &speeds);
        let steps = steps_of(&speeds, &modes);
        let u = update_model(&[&a, &b], &steps, &UpdateOptions::default(), &[]).expect("update");
        assert_eq!(u.candidates.len(), 2);
        assert!(u.candidates.iter().all(|c| c.consistent));
        let lowest = u
            .candidates
            .iter()
            .filter_map(|c| c.flutter_speed_lower_mps)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(u.flutter_speed_lower_mps, Some(lowest));
        assert_eq!(u.model, "a");
        let speeds_of = |n: &str| {
            u.candidates
                .iter()
                .find(|c| c.model == n)
                .and_then(|c| c.flutter_speed_mps)
        };
        assert!(speeds_of("b") > speeds_of("a"));
    }

    #[test]
    fn too_few_measurements_are_an_error() {
        let a = Binary {
            base: BinarySection::wright_cooper(),
            name: "a",
        };
        let one = [StepMode {
            frequency_hz: 2.0,
            frequency_sigma_hz: 0.01,
            damping_ratio: 0.02,
            damping_ratio_sigma: 0.001,
        }];
        let steps = [UpdateStep {
            airspeed_mps: 50.0,
            modes: &one,
            extra_modes: &[],
        }];
        assert!(matches!(
            update_model(&[&a], &steps, &UpdateOptions::default(), &[]),
            Err(UpdateError::TooFewObservations { .. })
        ));
    }
}
