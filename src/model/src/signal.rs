//! Signal analysis used by reports and tests: RMS, FFT amplitude spectra and averaged PSDs,
//! following the paper's protocol (256 Hz, 1024-point records, averages over sweep periods).

use std::f64::consts::PI;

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

/// In-place iterative radix-2 FFT; `re.len()` must be a power of two. Twiddles come from one
/// table (a sin_cos per butterfly would cost more than the butterflies).
fn fft_pow2(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    if n < 2 {
        return;
    }
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let (tw_c, tw_s): (Vec<f64>, Vec<f64>) = (0..n / 2)
        .map(|k| {
            let (s, c) = (-2.0 * PI * k as f64 / n as f64).sin_cos();
            (c, s)
        })
        .unzip();
    let mut len = 2;
    while len <= n {
        let stride = n / len;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (c, s) = (tw_c[k * stride], tw_s[k * stride]);
                let (a, b) = (start + k, start + k + len / 2);
                let tr = re[b] * c - im[b] * s;
                let ti = re[b] * s + im[b] * c;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
}

/// Discrete Fourier transform of a real signal of any length: radix-2 directly, other
/// lengths (a 10 s record at 256 Hz is 2560 samples) by Bluestein's chirp-z algorithm on a
/// power-of-two convolution, O(n log n) either way.
fn dft(x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n.is_power_of_two() {
        let mut re = x.to_vec();
        let mut im = vec![0.0; n];
        fft_pow2(&mut re, &mut im);
        return (re, im);
    }
    // Chirp w_k = exp(-i pi k^2 / n); k^2 mod 2n keeps the angle exact for long records.
    let chirp: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let k2 = (k as u128 * k as u128 % (2 * n as u128)) as f64;
            let (s, c) = (-PI * k2 / n as f64).sin_cos();
            (c, s)
        })
        .collect();
    let m = (2 * n - 1).next_power_of_two();
    let (mut ar, mut ai) = (vec![0.0; m], vec![0.0; m]);
    for (k, (&v, &(c, s))) in x.iter().zip(&chirp).enumerate() {
        ar[k] = v * c;
        ai[k] = v * s;
    }
    let (mut br, mut bi) = (vec![0.0; m], vec![0.0; m]);
    for (k, &(c, s)) in chirp.iter().enumerate() {
        br[k] = c;
        bi[k] = -s;
        if k > 0 {
            br[m - k] = c;
            bi[m - k] = -s;
        }
    }
    fft_pow2(&mut ar, &mut ai);
    fft_pow2(&mut br, &mut bi);
    // Pointwise product, then the inverse transform as a forward one of the conjugate.
    for k in 0..m {
        let (r, i) = (ar[k] * br[k] - ai[k] * bi[k], ar[k] * bi[k] + ai[k] * br[k]);
        ar[k] = r;
        ai[k] = -i;
    }
    fft_pow2(&mut ar, &mut ai);
    let inv_m = 1.0 / m as f64;
    let mut re = vec![0.0; n];
    let mut im = vec![0.0; n];
    for (k, &(c, s)) in chirp.iter().enumerate() {
        let (yr, yi) = (ar[k] * inv_m, -ai[k] * inv_m);
        re[k] = yr * c - yi * s;
        im[k] = yr * s + yi * c;
    }
    (re, im)
}

/// Single-sided amplitude spectrum: (frequencies Hz, amplitude in signal units), so that a
/// sinusoid of amplitude A shows a peak of A.
pub fn amplitude_spectrum(x: &[f64], sample_rate_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n < 2 {
        return (vec![], vec![]);
    }
    let (re, im) = dft(x);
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
        a.push(scale * (re[k] * re[k] + im[k] * im[k]).sqrt() / n as f64);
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
        let (re, im) = dft(&seg);
        for k in 0..=half {
            let scale = if k == 0 || k == half { 1.0 } else { 2.0 };
            psd[k] +=
                scale * (re[k] * re[k] + im[k] * im[k]) / (sample_rate_hz * segment_len as f64);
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

    /// Bluestein and radix-2 against the textbook O(n^2) sum, to 1e-9 of the largest line.
    #[test]
    fn fast_transforms_match_the_direct_sum() {
        for n in [1usize, 2, 3, 12, 16, 100, 1000, 2560] {
            let x: Vec<f64> = (0..n)
                .map(|i| ((i * 7) % 5) as f64 + (0.3 * i as f64).sin())
                .collect();
            let (re, im) = dft(&x);
            let mut worst = 0.0f64;
            let mut peak = 0.0f64;
            for k in 0..n {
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
