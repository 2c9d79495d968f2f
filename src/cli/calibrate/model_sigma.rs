//! Honest σ for the model fit. The least-squares σ of a dwell's lines takes the residual as
//! white; the tunnel's turbulence drives the wing at its resonances, where the dwells are,
//! so the noise at a line is above the residual's average, and the fitted parameters'
//! scatter over seeds came out 3-4 times their least-squares σ (EXPERIMENTS.md). Each
//! dwell's lines are therefore also fitted over blocks of its record; the blocks' scatter is
//! the covariance of the lines at their own frequency, and the parameters' covariance is the
//! sandwich (J'J)⁻¹ J'ΣJ (J'J)⁻¹ over it, never below the least-squares one.

use nalgebra::{DMatrix, Matrix4};

use super::model::N;

/// Blocks a record is cut into: each keeps 10 cycles or more of the slowest (2 Hz) dwell of
/// a 10-15 s record, enough for lines of its own.
pub(super) const BLOCKS: usize = 8;

/// Per channel, the covariance of a dwell's four line coefficients.
pub(super) type LineCovariance = [Matrix4<f64>; N];

/// A dwell's line noise: the blocks' covariance where there are enough blocks, and the
/// channels' least-squares σ (the residuals' weights).
pub(super) type LineNoise = (Option<LineCovariance>, [f64; N]);

/// Covariance of the mean of per-block coefficient vectors (None below four blocks).
pub(super) fn block_covariance(blocks: &[[[f64; 4]; N]]) -> Option<LineCovariance> {
    let nb = blocks.len();
    if nb < 4 {
        return None;
    }
    let nbf = nb as f64;
    Some(std::array::from_fn(|c| {
        let mean = blocks.iter().fold([0.0; 4], |mut m, b| {
            for j in 0..4 {
                m[j] += b[c][j] / nbf;
            }
            m
        });
        let mut cov = Matrix4::zeros();
        for b in blocks {
            for j in 0..4 {
                for k in 0..4 {
                    cov[(j, k)] += (b[c][j] - mean[j]) * (b[c][k] - mean[k]);
                }
            }
        }
        cov / (nbf * (nbf - 1.0))
    }))
}

/// The parameters' covariance: the least-squares one, (J'J)⁻¹ scaled by the reduced χ² where
/// that exceeds 1, widened to the sandwich over the dwells' block covariances (infinite where
/// J'J is singular: the data do not determine the parameters). `jac` holds the noise-weighted
/// residuals' Jacobian, the dwells' rows first (dwell, channel, 4 coefficients, each divided
/// by the channel's σ), then rows that stay white (the sweeps' lines).
pub(super) fn covariance(jac: &DMatrix<f64>, chi2: f64, lines: &[LineNoise]) -> DMatrix<f64> {
    let p = jac.ncols();
    let Some(bread) = (jac.transpose() * jac).try_inverse() else {
        return DMatrix::from_element(p, p, f64::INFINITY);
    };
    let white = &bread * chi2.max(1.0);
    let mut meat = DMatrix::<f64>::zeros(p, p);
    let dwell_rows = lines.len() * N * 4;
    for (d, (cov, sigma)) in lines.iter().enumerate() {
        for c in 0..N {
            let row0 = (d * N + c) * 4;
            let block = jac.rows(row0, 4);
            // Without blocks the lines' own (white) σ stands: identity in weighted units.
            let s = cov.map_or_else(Matrix4::identity, |m| m[c] / sigma[c].max(1e-12).powi(2));
            meat += block.transpose() * s * block;
        }
    }
    for i in dwell_rows..jac.nrows() {
        let row = jac.row(i);
        meat += row.transpose() * row;
    }
    let mut cov = &bread * meat * &bread;
    // Never below the least-squares σ: scale a parameter's row and column, which keeps the
    // sandwich's correlations and its positive definiteness.
    for i in 0..p {
        let (w, s) = (white[(i, i)], cov[(i, i)]);
        if w.is_finite() && s.is_finite() && s < w && s > 0.0 {
            let f = (w / s).sqrt();
            for j in 0..p {
                cov[(i, j)] *= f;
                cov[(j, i)] *= f;
            }
        }
    }
    cov
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A residual whose noise is the same at every line gives the least-squares covariance
    /// back; noise four times the white σ at the lines widens σ fourfold.
    #[test]
    fn the_sandwich_widens_to_the_noise_at_the_lines() {
        let rows = 2 * N * 4;
        let jac = DMatrix::from_fn(rows, 2, |i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
        let white = (jac.transpose() * &jac).try_inverse().expect("inverse");
        // A reduced χ² below 1 leaves the least-squares covariance as it is.
        let widened = |lines: &[LineNoise]| covariance(&jac, 0.5, lines);
        let sigma = [0.5; N];
        let same: [Matrix4<f64>; N] = std::array::from_fn(|_| Matrix4::identity() * 0.25);
        let got = widened(&[(Some(same), sigma), (None, sigma)]);
        assert!((got - &white).abs().max() < 1e-12);
        let four: [Matrix4<f64>; N] = std::array::from_fn(|_| Matrix4::identity() * 4.0);
        let got = widened(&[(Some(four), sigma), (Some(four), sigma)]);
        for i in 0..2 {
            assert!((got[(i, i)] / white[(i, i)] - 16.0).abs() < 1e-9);
        }
        // Less noise at the lines than the white σ says: never narrower.
        let tiny: [Matrix4<f64>; N] = std::array::from_fn(|_| Matrix4::identity() * 1e-6);
        let got = widened(&[(Some(tiny), sigma), (Some(tiny), sigma)]);
        for i in 0..2 {
            assert!((got[(i, i)] / white[(i, i)] - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn block_covariance_is_the_variance_of_the_mean() {
        let blocks: Vec<[[f64; 4]; N]> = (0..8)
            .map(|b| std::array::from_fn(|_| [if b % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0, 0.0]))
            .collect();
        let cov = block_covariance(&blocks).expect("eight blocks");
        // Sample variance 8/7 over eight blocks: the mean's is 1/7.
        assert!((cov[0][(0, 0)] - 1.0 / 7.0).abs() < 1e-12);
        assert_eq!(cov[0][(1, 1)], 0.0);
        assert!(block_covariance(&blocks[..3]).is_none());
    }
}
