//! Signal analysis used by reports and tests: RMS, FFT amplitude spectra and averaged PSDs,
//! following the paper's protocol (256 Hz, 1024-point records, averages over sweep periods).

use realfft::RealFftPlanner;
use realfft::num_complex::Complex;

pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Removes the mean (the paper's RMS is of the oscillation about the static state).
pub fn detrend_mean(x: &[f64]) -> Vec<f64> {
    let m = x.iter().sum::<f64>() / x.len().max(1) as f64;
    x.iter().map(|v| v - m).collect()
}

/// The half spectrum X\[0..=n/2\] of a real signal (n ≥ 1) by `realfft` (rustfft's
/// mixed-radix and Bluestein kernels under it), in place of our own radix-2 and chirp-z
/// transforms: reports transform a few records of any length (2560 samples for 10 s), and a
/// maintained library is faster and better tested. Not on the prediction path, so replay
/// bits do not depend on it. A plan per call: a report makes a handful of transforms.
fn half_spectrum(x: &[f64]) -> Vec<Complex<f64>> {
    let mut planner = RealFftPlanner::<f64>::new();
    let r2c = planner.plan_fft_forward(x.len());
    let mut input = x.to_vec();
    let mut out = r2c.make_output_vec();
    // The buffers are the plan's own sizes, the only thing realfft checks.
    if r2c.process(&mut input, &mut out).is_err() {
        out.fill(Complex::new(0.0, 0.0));
    }
    out
}

/// Single-sided amplitude spectrum: (frequencies Hz, amplitude in signal units), so that a
/// sinusoid of amplitude A shows a peak of A.
pub fn amplitude_spectrum(x: &[f64], sample_rate_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n < 2 {
        return (vec![], vec![]);
    }
    let spectrum = half_spectrum(x);
    let half = n / 2;
    let mut f = Vec::with_capacity(half + 1);
    let mut a = Vec::with_capacity(half + 1);
    for k in 0..=half {
        f.push(k as f64 * sample_rate_hz / n as f64);
        let scale = if k == 0 || (n.is_multiple_of(2) && k == half) {
            1.0
        } else {
            2.0
        };
        a.push(scale * spectrum[k].norm() / n as f64);
    }
    (f, a)
}

/// Frequency of the largest non-DC spectral line.
pub fn dominant_frequency_hz(x: &[f64], sample_rate_hz: f64) -> f64 {
    let (f, a) = amplitude_spectrum(&detrend_mean(x), sample_rate_hz);
    f.iter()
        .zip(&a)
        .skip(1)
        .max_by(|p, q| p.1.total_cmp(q.1))
        .map(|(f, _)| *f)
        .unwrap_or(0.0)
}

/// Amplitude of the spectral line nearest to `frequency_hz`.
pub fn amplitude_at(x: &[f64], sample_rate_hz: f64, frequency_hz: f64) -> f64 {
    let (f, a) = amplitude_spectrum(&detrend_mean(x), sample_rate_hz);
    f.iter()
        .zip(&a)
        .min_by(|p, q| {
            (p.0 - frequency_hz)
                .abs()
                .total_cmp(&(q.0 - frequency_hz).abs())
        })
        .map(|(_, a)| *a)
        .unwrap_or(0.0)
}

/// One-sided power spectral density (units^2/Hz) averaged over consecutive segments of
/// `segment_len` samples (the paper averages over 10 sweep periods of 1024 points).
pub fn averaged_psd(x: &[f64], sample_rate_hz: f64, segment_len: usize) -> (Vec<f64>, Vec<f64>) {
    let segs = x.len().checked_div(segment_len).unwrap_or(0);
    if segs == 0 {
        return (vec![], vec![]);
    }
    let half = segment_len / 2;
    let mut psd = vec![0.0; half + 1];
    for s in 0..segs {
        let seg = detrend_mean(&x[s * segment_len..(s + 1) * segment_len]);
        let spectrum = half_spectrum(&seg);
        for k in 0..=half {
            let scale = if k == 0 || k == half { 1.0 } else { 2.0 };
            psd[k] += scale * spectrum[k].norm_sqr() / (sample_rate_hz * segment_len as f64);
        }
    }
    let f = (0..=half)
        .map(|k| k as f64 * sample_rate_hz / segment_len as f64)
        .collect();
    (f, psd.into_iter().map(|p| p / segs as f64).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn sine_amplitude_and_rms() {
        let fs = 256.0;
        let x: Vec<f64> = (0..1024)
            .map(|i| 2.0 * (2.0 * PI * 25.0 * i as f64 / fs).sin())
            .collect();
        assert!((rms(&x) - 2.0 / 2f64.sqrt()).abs() < 1e-9);
        assert!((dominant_frequency_hz(&x, fs) - 25.0).abs() < 1e-9);
        assert!((amplitude_at(&x, fs, 25.0) - 2.0).abs() < 1e-9);
    }

    #[test]
    fn psd_integrates_to_variance() {
        let fs = 256.0;
        let x: Vec<f64> = (0..4096)
            .map(|i| (2.0 * PI * 10.0 * i as f64 / fs).sin())
            .collect();
        let (f, p) = averaged_psd(&x, fs, 1024);
        let df = f[1] - f[0];
        let var: f64 = p.iter().sum::<f64>() * df;
        assert!((var - 0.5).abs() < 1e-9, "{var}");
    }

    /// The library's transform against the textbook O(n^2) sum, to 1e-9 of the largest line,
    /// at powers of two, primes and the record lengths reports use.
    #[test]
    fn fast_transforms_match_the_direct_sum() {
        for n in [1usize, 2, 3, 12, 16, 100, 1000, 1021, 2560] {
            let x: Vec<f64> = (0..n)
                .map(|i| ((i * 7) % 5) as f64 + (0.3 * i as f64).sin())
                .collect();
            let spectrum = half_spectrum(&x);
            assert_eq!(spectrum.len(), n / 2 + 1);
            let (re, im): (Vec<f64>, Vec<f64>) = spectrum.iter().map(|c| (c.re, c.im)).unzip();
            let mut worst = 0.0f64;
            let mut peak = 0.0f64;
            for k in 0..=n / 2 {
                let (mut r, mut m) = (0.0, 0.0);
                for (t, v) in x.iter().enumerate() {
                    let ang = -2.0 * PI * ((k * t) % n) as f64 / n as f64;
                    r += v * ang.cos();
                    m += v * ang.sin();
                }
                peak = peak.max(r.hypot(m));
                worst = worst.max((re[k] - r).hypot(im[k] - m));
            }
            assert!(
                worst <= 1e-9 * peak.max(1.0),
                "n = {n}: {worst:e} of {peak}"
            );
        }
    }
}
