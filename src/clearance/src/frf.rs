//! H1 frequency-response estimates, coherence and their random error.
//!
//! H1 = G_yu / G_uu is unbiased by output (sensor) noise, which is the dominant noise in
//! the rig; the gust input is reconstructed from the cylinder angle and is taken as exact.

use crate::dft::{band_lines, hann};
use nalgebra::Complex;
use serde::{Deserialize, Serialize};

/// How the record is cut into segments for spectral averaging.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum Averaging {
    /// Consecutive segments of exactly one excitation period, no window, no overlap.
    ///
    /// For a repeated sweep in steady state the response is periodic too, so the DFT of one
    /// period has no leakage and H1 is exact at the period's harmonics up to noise.
    Periodic {
        /// Excitation period in samples.
        period_samples: usize,
    },
    /// Hann-windowed Welch averaging, for random or non-periodic excitation.
    Welch {
        /// Segment length in samples.
        segment_len: usize,
        /// Overlap of consecutive segments as a fraction of `segment_len`, in [0, 0.9].
        overlap_fraction: f64,
    },
}

impl Averaging {
    /// Segment length in samples.
    pub fn segment_len(&self) -> usize {
        match *self {
            Averaging::Periodic { period_samples } => period_samples,
            Averaging::Welch { segment_len, .. } => segment_len,
        }
    }

    fn hop(&self) -> usize {
        match *self {
            Averaging::Periodic { period_samples } => period_samples,
            Averaging::Welch {
                segment_len,
                overlap_fraction,
            } => ((segment_len as f64 * (1.0 - overlap_fraction)).round() as usize).max(1),
        }
    }

    /// Number of segments a record of `samples` gives.
    pub fn segments(&self, samples: usize) -> usize {
        let len = self.segment_len();
        if len == 0 || samples < len {
            0
        } else {
            (samples - len) / self.hop() + 1
        }
    }
}

/// Averaged H1 estimate on the band's DFT lines, for every output channel.
#[derive(Debug, Clone)]
pub struct FrfEstimate {
    /// Frequency of each line (Hz).
    pub frequencies_hz: Vec<f64>,
    /// DFT line index k of each line (f = k fs / L).
    pub lines: Vec<usize>,
    /// H1 per channel and line (output unit per rad of gust angle).
    pub h1: Vec<Vec<Complex<f64>>>,
    /// Ordinary coherence per channel and line, in [0, 1].
    pub coherence: Vec<Vec<f64>>,
    /// Variance of the real (and of the imaginary) part of H1 per channel and line.
    pub component_variance: Vec<Vec<f64>>,
    /// Averaged input auto-spectrum |U|^2 per line (arbitrary but common scale).
    pub input_power: Vec<f64>,
    /// Mean input power per DFT line over the whole spectrum, on the same scale.
    pub mean_input_power_all_lines: f64,
    /// Number of segments averaged.
    pub n_averages: usize,
    /// Segment length in samples.
    pub segment_len: usize,
}

/// Relative floor on the H1 variance: with noise-free data the coherence is 1 to rounding
/// and the weights would be infinite.
const RELATIVE_VARIANCE_FLOOR: f64 = 1e-14;

/// Lines on each side over which the output noise power is averaged.
const NOISE_SMOOTHING_HALF_WIDTH: usize = 4;

fn running_mean(x: &[f64], half: usize) -> Vec<f64> {
    (0..x.len())
        .map(|k| {
            let lo = k.saturating_sub(half);
            let hi = (k + half + 1).min(x.len());
            x[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
        })
        .collect()
}

/// H1, coherence and variance on the lines `lines` of segments defined by `averaging`.
///
/// The caller has validated lengths, finiteness and that at least two segments fit.
pub(crate) fn estimate_h1(
    input: &[f64],
    outputs: &[&[f64]],
    sample_rate_hz: f64,
    averaging: &Averaging,
    lines: &[usize],
) -> FrfEstimate {
    let len = averaging.segment_len();
    let hop = averaging.hop();
    let n_avg = averaging.segments(input.len());
    let window = match averaging {
        Averaging::Periodic { .. } => None,
        Averaging::Welch { .. } => Some(hann(len)),
    };
    let n_lines = lines.len();
    let n_ch = outputs.len();
    let mut guu = vec![0.0; n_lines];
    let mut gyu = vec![vec![Complex::new(0.0, 0.0); n_lines]; n_ch];
    let mut gyy = vec![vec![0.0; n_lines]; n_ch];
    let mut total_power = 0.0;
    for s in 0..n_avg {
        let range = s * hop..s * hop + len;
        let seg = &input[range.clone()];
        total_power += match &window {
            Some(w) => seg
                .iter()
                .zip(w)
                .map(|(x, w)| (x * w) * (x * w))
                .sum::<f64>(),
            None => seg.iter().map(|x| x * x).sum::<f64>(),
        };
        let u = band_lines(seg, window.as_deref(), lines);
        for (g, uk) in guu.iter_mut().zip(&u) {
            *g += uk.norm_sqr();
        }
        for c in 0..n_ch {
            let y = band_lines(&outputs[c][range.clone()], window.as_deref(), lines);
            for k in 0..n_lines {
                gyu[c][k] += y[k] * u[k].conj();
                gyy[c][k] += y[k].norm_sqr();
            }
        }
    }
    let mut h1 = vec![Vec::with_capacity(n_lines); n_ch];
    let mut coherence = vec![Vec::with_capacity(n_lines); n_ch];
    let mut variance = vec![Vec::with_capacity(n_lines); n_ch];
    for c in 0..n_ch {
        // Output noise power per line, sum_i |Y_i - H1 U_i|^2 / (n - 1) = (1 - gamma^2)
        // G_yy n / (n - 1): H1 uses one complex degree of freedom of the n averages.
        let mut noise = Vec::with_capacity(n_lines);
        for k in 0..n_lines {
            let (h, gamma2) = if guu[k] > 0.0 && gyy[c][k] > 0.0 {
                (
                    gyu[c][k] / guu[k],
                    (gyu[c][k].norm_sqr() / (guu[k] * gyy[c][k])).clamp(0.0, 1.0),
                )
            } else {
                (Complex::new(0.0, 0.0), 0.0)
            };
            h1[c].push(h);
            coherence[c].push(gamma2);
            noise.push((1.0 - gamma2) * gyy[c][k] / (n_avg as f64 - 1.0).max(1.0));
        }
        // From a few averages the per-line noise power scatters like chi^2 with 2 (n - 1)
        // degrees of freedom, and weights taken from it favour the lines where the noise
        // happened to be small, which biases the fit and shrinks its sigma. Sensor noise is
        // broadband, so its spectrum is averaged over neighbouring lines.
        let smoothed = running_mean(&noise, NOISE_SMOOTHING_HALF_WIDTH);
        for k in 0..n_lines {
            // Bendat & Piersol: per component Var = (1 - gamma^2) / (2 n gamma^2) |H|^2,
            // i.e. noise power over 2 sum_i |U_i|^2.
            let var = if guu[k] > 0.0 {
                smoothed[k] / (2.0 * guu[k])
            } else {
                f64::INFINITY
            };
            let floor = RELATIVE_VARIANCE_FLOOR * h1[c][k].norm_sqr();
            let var = var.max(floor);
            variance[c].push(if var > 0.0 { var } else { f64::MIN_POSITIVE });
        }
    }
    let scale = 1.0 / n_avg as f64;
    FrfEstimate {
        frequencies_hz: lines
            .iter()
            .map(|&k| k as f64 * sample_rate_hz / len as f64)
            .collect(),
        lines: lines.to_vec(),
        h1,
        coherence,
        component_variance: variance,
        input_power: guu.iter().map(|g| g * scale).collect(),
        mean_input_power_all_lines: total_power * scale,
        n_averages: n_avg,
        segment_len: len,
    }
}
