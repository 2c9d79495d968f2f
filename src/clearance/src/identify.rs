//! One airspeed step's record in, the band's modes with their covariance out.

use crate::error::IdError;
use crate::frf::{Averaging, FrfEstimate, estimate_h1};
use crate::lscf::candidate_poles;
use crate::modal_fit::{FitData, NlsSolution, refine};
use nalgebra::{Complex, DMatrix};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Options of [`identify()`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct IdOptions {
    /// Lower edge of the fitted band (Hz).
    pub band_low_hz: f64,
    /// Upper edge of the fitted band (Hz).
    pub band_high_hz: f64,
    /// Modes to identify in the band.
    pub n_modes: usize,
    /// Segmenting for the spectral averages.
    pub averaging: Averaging,
    /// Complex polynomial terms per channel standing for out-of-band modes (1 = constant).
    pub compensation_terms: usize,
    /// Extra denominator degree tried above 2 n_modes when seeding (even numbers tried).
    pub max_extra_order: usize,
    /// Levenberg–Marquardt iteration cap per start.
    pub max_iterations: usize,
}

impl Default for IdOptions {
    /// 18-36 Hz, 2 modes, periodic segments of one 4 s sweep at 256 Hz (1024 samples).
    fn default() -> Self {
        Self {
            band_low_hz: 18.0,
            band_high_hz: 36.0,
            n_modes: 2,
            averaging: Averaging::Periodic {
                period_samples: 1024,
            },
            compensation_terms: 5,
            max_extra_order: 8,
            max_iterations: 100,
        }
    }
}

impl IdOptions {
    /// Defaults with periodic segments of `period_samples` (the sweep period).
    pub fn periodic(period_samples: usize) -> Self {
        Self {
            averaging: Averaging::Periodic { period_samples },
            ..Self::default()
        }
    }

    /// Defaults with Hann-windowed Welch segments of `segment_len`, 50 % overlap.
    pub fn welch(segment_len: usize) -> Self {
        Self {
            averaging: Averaging::Welch {
                segment_len,
                overlap_fraction: 0.5,
            },
            ..Self::default()
        }
    }
}

/// One identified mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ModeEstimate {
    /// Undamped natural frequency f_n (Hz).
    pub frequency_hz: f64,
    /// Viscous damping ratio zeta.
    pub damping_ratio: f64,
    /// Standard deviation of `frequency_hz` (Hz).
    pub frequency_sigma_hz: f64,
    /// Standard deviation of `damping_ratio`.
    pub damping_ratio_sigma: f64,
    /// Real part of the continuous pole, -zeta omega_n (1/s): negative when stable.
    pub pole_real_per_s: f64,
    /// Imaginary part of the continuous pole, the damped frequency omega_d (rad/s).
    pub pole_imag_rad_s: f64,
    /// Covariance of (f_n, zeta), row-major.
    pub covariance_f_zeta: [[f64; 2]; 2],
    /// Covariance of (decay rate zeta omega_n in 1/s, omega_d in rad/s), row-major.
    pub covariance_decay_omega: [[f64; 2]; 2],
    /// Residue per output channel (re, im) of the discrete-time pole, output unit per rad.
    pub residues: Vec<(f64, f64)>,
}

impl ModeEstimate {
    /// Decay rate zeta omega_n (1/s), positive when stable.
    pub fn decay_rate_per_s(&self) -> f64 {
        -self.pole_real_per_s
    }
}

/// How well the fit matches the data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct FitQuality {
    /// ||H_model - H1|| / ||H1|| over channels and lines.
    pub normalized_residual: f64,
    /// Weighted residual sum of squares over its degrees of freedom (1 if the
    /// coherence-based variances are right); the covariances are scaled by it.
    pub reduced_chi_square: f64,
    /// Mean coherence over channels and fitted lines.
    pub mean_coherence: f64,
    /// Segments averaged.
    pub n_averages: usize,
    /// Frequency lines fitted.
    pub n_lines: usize,
    /// Denominator degree of the linear fit whose poles seeded the best refinement.
    pub seed_order: usize,
    /// Levenberg–Marquardt iterations of the best refinement.
    pub iterations: usize,
    /// Real equations minus unknowns of the refinement (the divisor of `reduced_chi_square`).
    #[serde(default)]
    pub degrees_of_freedom: usize,
    /// Spacing of the fitted frequency lines (Hz).
    #[serde(default)]
    pub line_spacing_hz: f64,
}

/// Result of [`identify()`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Identification {
    /// Modes sorted by frequency.
    pub modes: Vec<ModeEstimate>,
    /// Joint covariance of (f_1, zeta_1, f_2, zeta_2, ...) in the order of `modes`.
    pub covariance_f_zeta: Vec<Vec<f64>>,
    /// Joint covariance of (decay_1, omega_d1, decay_2, omega_d2, ...).
    pub covariance_decay_omega: Vec<Vec<f64>>,
    /// Fit quality.
    pub quality: FitQuality,
}

/// Validates the record and options; returns the DFT lines of the band.
fn validate(
    input: &[f64],
    outputs: &[&[f64]],
    sample_rate_hz: f64,
    options: &IdOptions,
) -> Result<Vec<usize>, IdError> {
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(IdError::InvalidSampleRate { sample_rate_hz });
    }
    if outputs.is_empty() {
        return Err(IdError::NoOutputs);
    }
    if input.is_empty() {
        return Err(IdError::EmptySeries {
            series: "input".into(),
        });
    }
    for (c, y) in outputs.iter().enumerate() {
        if y.is_empty() {
            return Err(IdError::EmptySeries {
                series: format!("output {c}"),
            });
        }
        if y.len() != input.len() {
            return Err(IdError::LengthMismatch {
                channel: c,
                len: y.len(),
                expected: input.len(),
            });
        }
    }
    let check = |s: &[f64], name: String| -> Result<(), IdError> {
        match s.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(IdError::NonFinite {
                series: name,
                index,
            }),
            None => Ok(()),
        }
    };
    check(input, "input".into())?;
    for (c, y) in outputs.iter().enumerate() {
        check(y, format!("output {c}"))?;
    }
    let nyquist_hz = sample_rate_hz / 2.0;
    let (lo, hi) = (options.band_low_hz, options.band_high_hz);
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi && hi < nyquist_hz) {
        return Err(IdError::InvalidBand {
            low_hz: lo,
            high_hz: hi,
            nyquist_hz,
        });
    }
    if options.n_modes == 0 || options.n_modes > 8 {
        return Err(IdError::InvalidOptions {
            reason: format!("n_modes is {}; expected 1 to 8", options.n_modes),
        });
    }
    if options.compensation_terms > 6 {
        return Err(IdError::InvalidOptions {
            reason: format!(
                "compensation_terms is {}; expected 0 to 6",
                options.compensation_terms
            ),
        });
    }
    if options.max_iterations == 0 {
        return Err(IdError::InvalidOptions {
            reason: "max_iterations is 0; expected at least 1".into(),
        });
    }
    let len = options.averaging.segment_len();
    if len < 16 {
        return Err(IdError::InvalidOptions {
            reason: format!("segment length is {len} samples; expected at least 16"),
        });
    }
    if let Averaging::Welch {
        overlap_fraction, ..
    } = options.averaging
        && !(0.0..=0.9).contains(&overlap_fraction)
    {
        return Err(IdError::InvalidOptions {
            reason: format!("overlap_fraction is {overlap_fraction}; expected 0 to 0.9"),
        });
    }
    // Two averages at least: with one, the coherence is 1 and the FRF has no error estimate.
    if options.averaging.segments(input.len()) < 2 {
        let needed_samples = match options.averaging {
            Averaging::Periodic { period_samples } => 2 * period_samples,
            Averaging::Welch {
                overlap_fraction, ..
            } => len + ((len as f64 * (1.0 - overlap_fraction)).round() as usize).max(1),
        };
        return Err(IdError::TooFewSamples {
            samples: input.len(),
            segment_len: len,
            needed_segments: 2,
            needed_samples,
        });
    }
    let df = sample_rate_hz / len as f64;
    let first = (lo / df).ceil() as usize;
    let last = ((hi / df).floor() as usize).min(len / 2 - 1);
    let lines: Vec<usize> = (first.max(1)..=last).collect();
    let needed = 2 * options.n_modes + options.compensation_terms + 3;
    if lines.len() < needed {
        return Err(IdError::TooFewBins {
            bins: lines.len(),
            needed,
        });
    }
    Ok(lines)
}

/// Lines whose input power is above a floor relative to the whole input spectrum: lines
/// between the harmonics of a periodic input carry only rounding and must not be fitted.
fn usable_lines(frf: &FrfEstimate) -> Vec<usize> {
    let floor = 1e-6 * frf.mean_input_power_all_lines;
    (0..frf.lines.len())
        .filter(|&k| frf.input_power[k] > floor && frf.input_power[k] > 0.0)
        .collect()
}

fn combinations(n: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut idx: Vec<usize> = (0..k).collect();
    if k == 0 || k > n {
        return out;
    }
    loop {
        out.push(idx.clone());
        let mut i = k;
        while i > 0 && idx[i - 1] == n - k + i - 1 {
            i -= 1;
        }
        if i == 0 {
            return out;
        }
        idx[i - 1] += 1;
        for j in i..k {
            idx[j] = idx[j - 1] + 1;
        }
    }
}

/// The H1 estimate [`identify()`] fits, for inspection: same validation, same lines.
pub fn frequency_response(
    input: &[f64],
    outputs: &[&[f64]],
    sample_rate_hz: f64,
    options: &IdOptions,
) -> Result<FrfEstimate, IdError> {
    let lines = validate(input, outputs, sample_rate_hz, options)?;
    Ok(estimate_h1(
        input,
        outputs,
        sample_rate_hz,
        &options.averaging,
        &lines,
    ))
}

/// Identifies `options.n_modes` modes in the band from a record with a known input.
///
/// `input` is the gust angle of attack (rad) per sample, `outputs` the response channels
/// (any units: accelerometers in m/s^2, displacement in m), all of the same length and
/// sampled at `sample_rate_hz`. The record must be in steady state for periodic averaging:
/// drop the samples before the response to the sweep has settled.
///
/// Steps: H1 and coherence on the band's lines; linear common-denominator fits of several
/// orders give candidate poles; each candidate set is refined by weighted nonlinear least
/// squares on (f_n, zeta) with the residues and compensation terms eliminated; the lowest
/// weighted cost with `n_modes` stable oscillatory poles in the band wins.
pub fn identify(
    input: &[f64],
    outputs: &[&[f64]],
    sample_rate_hz: f64,
    options: &IdOptions,
) -> Result<Identification, IdError> {
    let lines = validate(input, outputs, sample_rate_hz, options)?;
    let frf = estimate_h1(input, outputs, sample_rate_hz, &options.averaging, &lines);
    let use_lines = usable_lines(&frf);
    let (lo, hi) = (options.band_low_hz, options.band_high_hz);
    if use_lines.is_empty() || use_lines.len() * 2 < lines.len() {
        return Err(IdError::NoInputEnergy {
            low_hz: lo,
            high_hz: hi,
            usable_bins: use_lines.len(),
        });
    }
    let needed = 2 * options.n_modes + options.compensation_terms + 3;
    if use_lines.len() < needed {
        return Err(IdError::TooFewBins {
            bins: use_lines.len(),
            needed,
        });
    }
    let dt_s = 1.0 / sample_rate_hz;
    let (centre, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
    let data = FitData {
        z: use_lines
            .iter()
            .map(|&k| Complex::new(0.0, 2.0 * PI * frf.frequencies_hz[k] * dt_s).exp())
            .collect(),
        nu: use_lines
            .iter()
            .map(|&k| (frf.frequencies_hz[k] - centre) / half)
            .collect(),
        h: frf
            .h1
            .iter()
            .map(|h| use_lines.iter().map(|&k| h[k]).collect())
            .collect(),
        sigma: frf
            .component_variance
            .iter()
            .map(|v| use_lines.iter().map(|&k| v[k].sqrt()).collect())
            .collect(),
        dt_s,
        n_comp: options.compensation_terms,
    };
    let n = options.n_modes;
    let line_spacing_hz = sample_rate_hz / frf.segment_len as f64;
    let mut best: Option<(NlsSolution, usize)> = None;
    let mut most_found = 0;
    let mut tried: Vec<Vec<f64>> = Vec::new();
    let mut order = 2 * n;
    let mut previous_best: Option<Vec<f64>> = None;
    while order <= 2 * n + options.max_extra_order {
        let mut cands = candidate_poles(&data, order, lo, hi);
        most_found = most_found.max(cands.len());
        if cands.len() >= n {
            // The lightest damped candidates are the physical ones; spurious poles of an
            // over-specified linear fit tend to be heavily damped.
            if cands.len() > 6 {
                cands.sort_by(|a, b| a.damping_ratio.total_cmp(&b.damping_ratio));
                cands.truncate(6);
                cands.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
            }
            for combo in combinations(cands.len(), n) {
                let theta0: Vec<f64> = combo
                    .iter()
                    .flat_map(|&i| [cands[i].frequency_hz, cands[i].damping_ratio])
                    .collect();
                // Starts this close converge to the same minimum.
                let seen = tried.iter().any(|t| {
                    t.chunks(2).zip(theta0.chunks(2)).all(|(a, b)| {
                        (a[0] - b[0]).abs() <= 0.01 * a[0] && (a[1] - b[1]).abs() <= 0.3 * a[1]
                    })
                });
                if seen {
                    continue;
                }
                tried.push(theta0.clone());
                let Some(sol) =
                    refine(&data, &theta0, sample_rate_hz / 2.0, options.max_iterations)
                else {
                    continue;
                };
                let ok = sol
                    .theta
                    .chunks(2)
                    .all(|p| p[0] >= lo && p[0] <= hi && p[1] < 0.5)
                    && distinct(&sol.theta, line_spacing_hz);
                if ok && best.as_ref().is_none_or(|(b, _)| sol.cost < b.cost) {
                    best = Some((sol, order));
                }
            }
        }
        // Two consecutive orders agreeing on the optimum: higher orders only add
        // spurious candidates.
        let current = best.as_ref().map(|(b, _)| b.theta.clone());
        if let (Some(prev), Some(cur)) = (&previous_best, &current)
            && prev
                .iter()
                .zip(cur)
                .all(|(a, b)| (a - b).abs() <= 1e-7 * a.abs().max(1e-6))
        {
            break;
        }
        previous_best = current;
        order += 2;
    }
    let Some((sol, seed_order)) = best else {
        return Err(IdError::FitFailed {
            n_modes: n,
            found: most_found,
            detail: format!(
                "linear fits of degree {} to {} gave at most {} candidates and no refinement kept {} distinct poles inside the band",
                2 * n,
                2 * n + options.max_extra_order,
                most_found,
                n
            ),
        });
    };
    Ok(assemble(
        &sol,
        &frf,
        &use_lines,
        seed_order,
        line_spacing_hz,
    ))
}

fn distinct(theta: &[f64], line_spacing_hz: f64) -> bool {
    let f: Vec<f64> = theta.chunks(2).map(|p| p[0]).collect();
    (0..f.len()).all(|i| (i + 1..f.len()).all(|j| (f[i] - f[j]).abs() > 0.5 * line_spacing_hz))
}

/// d(decay, omega_d)/d(f, zeta) for one mode.
fn pole_jacobian(f_hz: f64, zeta: f64) -> [[f64; 2]; 2] {
    let s = (1.0 - zeta * zeta).sqrt();
    [
        [2.0 * PI * zeta, 2.0 * PI * f_hz],
        [2.0 * PI * s, -2.0 * PI * f_hz * zeta / s],
    ]
}

fn assemble(
    sol: &NlsSolution,
    frf: &FrfEstimate,
    use_lines: &[usize],
    seed_order: usize,
    line_spacing_hz: f64,
) -> Identification {
    let n = sol.theta.len() / 2;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| sol.theta[2 * a].total_cmp(&sol.theta[2 * b]));
    let perm: Vec<usize> = order.iter().flat_map(|&m| [2 * m, 2 * m + 1]).collect();
    let cov = DMatrix::from_fn(2 * n, 2 * n, |i, j| sol.covariance[(perm[i], perm[j])]);
    let mut jac = DMatrix::<f64>::zeros(2 * n, 2 * n);
    let mut modes = Vec::with_capacity(n);
    for (new, &old) in order.iter().enumerate() {
        let (f, z) = (sol.theta[2 * old], sol.theta[2 * old + 1]);
        let j = pole_jacobian(f, z);
        for a in 0..2 {
            for b in 0..2 {
                jac[(2 * new + a, 2 * new + b)] = j[a][b];
            }
        }
        let wn = 2.0 * PI * f;
        let block = |m: &DMatrix<f64>| {
            [
                [m[(2 * new, 2 * new)], m[(2 * new, 2 * new + 1)]],
                [m[(2 * new + 1, 2 * new)], m[(2 * new + 1, 2 * new + 1)]],
            ]
        };
        let c_fz = block(&cov);
        let jm = DMatrix::from_fn(2, 2, |a, b| j[a][b]);
        let cm = DMatrix::from_fn(2, 2, |a, b| c_fz[a][b]);
        let cbo = &jm * cm * jm.transpose();
        modes.push(ModeEstimate {
            frequency_hz: f,
            damping_ratio: z,
            frequency_sigma_hz: c_fz[0][0].max(0.0).sqrt(),
            damping_ratio_sigma: c_fz[1][1].max(0.0).sqrt(),
            pole_real_per_s: -z * wn,
            pole_imag_rad_s: wn * (1.0 - z * z).sqrt(),
            covariance_f_zeta: c_fz,
            covariance_decay_omega: [[cbo[(0, 0)], cbo[(0, 1)]], [cbo[(1, 0)], cbo[(1, 1)]]],
            residues: sol
                .residues
                .iter()
                .map(|r| (r[old].re, r[old].im))
                .collect(),
        });
    }
    let cov_bo = &jac * &cov * jac.transpose();
    let to_rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect()
    };
    let coh: Vec<f64> = frf
        .coherence
        .iter()
        .flat_map(|c| use_lines.iter().map(|&k| c[k]))
        .collect();
    Identification {
        modes,
        covariance_f_zeta: to_rows(&cov),
        covariance_decay_omega: to_rows(&cov_bo),
        quality: FitQuality {
            normalized_residual: sol.normalized_residual,
            reduced_chi_square: sol.cost / sol.dof as f64,
            mean_coherence: coh.iter().sum::<f64>() / coh.len().max(1) as f64,
            n_averages: frf.n_averages,
            n_lines: use_lines.len(),
            seed_order,
            iterations: sol.iterations,
            degrees_of_freedom: sol.dof,
            line_spacing_hz,
        },
    }
}
