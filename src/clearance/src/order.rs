//! How many modes the band holds: the flutter pair, and a further mode when the data resolve
//! one (the virtual rig's bi-beam support mode sits between the pair, 2 Hz from each).
//!
//! An extra pole always lowers the cost, and this wing's fits are dominated by model error
//! (reduced χ² of 30-400 from the nonlinear response), so a significance test alone accepts
//! a pole that fits one noisy line. The extra mode is kept only when it is a mode a modal
//! engineer would sign in a stabilisation diagram: the cost drop is significant against the
//! model error, the pair survives the added pole (same poles, so the extra one is additive,
//! not a split of one peak into two), the extra mode spans two frequency lines at half power (a pole
//! narrower than that is seen on a line or two and its damping is set by those lines' error,
//! not by the shape of a peak), it is separated from its neighbours by more than their
//! half-power half-widths, and its frequency and damping are determined to better than half.

use crate::error::IdError;
use crate::identify::{IdOptions, Identification, ModeEstimate, identify};

/// The extra mode's cost drop, per parameter it adds, over the larger fit's cost per degree of
/// freedom: an F statistic. 10 is three times the 0.1 % critical value of F(8, 400) (≈ 3.3),
/// because the residual is model error rather than independent noise.
pub const EXTRA_MODE_MIN_F: f64 = 10.0;

/// Frequency lines the extra mode's half-power band must span. The pair is tracked however
/// narrow it gets, but a further mode seen on fewer than two lines is one whose damping the
/// peak's shape does not determine; on the virtual rig every such pole was spurious (ζ 0.002
/// to 0.005 beside the torsion peak), and a spurious mode below `min_damping_ratio` would
/// trip the clearance.
pub const EXTRA_MODE_MIN_LINES: f64 = 2.0;

/// The band's modes: the flutter pair, and any extra mode the data resolve.
#[derive(Debug, Clone, PartialEq)]
pub struct BandModes {
    /// The fit whose modes are reported: the pair's, or the pair's with the extra mode.
    pub identification: Identification,
    /// Indices in `identification.modes` of the flutter pair, by frequency.
    pub pair: [usize; 2],
    /// Indices of the extra modes.
    pub extra: Vec<usize>,
    /// Why the fit with one more mode was not kept (None when it was).
    pub extra_rejected: Option<String>,
}

impl BandModes {
    /// The pair's fit alone, with why no further mode is reported.
    pub fn pair_only(identification: Identification, why: String) -> Self {
        Self {
            identification,
            pair: [0, 1],
            extra: Vec::new(),
            extra_rejected: Some(why),
        }
    }

    /// The pair's two modes.
    pub fn pair_modes(&self) -> [&ModeEstimate; 2] {
        [
            &self.identification.modes[self.pair[0]],
            &self.identification.modes[self.pair[1]],
        ]
    }

    /// The extra modes.
    pub fn extra_modes(&self) -> impl Iterator<Item = &ModeEstimate> {
        self.extra.iter().map(|&i| &self.identification.modes[i])
    }
}

/// Identifies the pair (`options.n_modes` must be 2), then tries one more mode and keeps it
/// when the data resolve it (see the module's note).
pub fn identify_band(
    input: &[f64],
    outputs: &[&[f64]],
    sample_rate_hz: f64,
    options: &IdOptions,
) -> Result<BandModes, IdError> {
    if options.n_modes != 2 {
        return Err(IdError::InvalidOptions {
            reason: format!(
                "n_modes is {}; the band's identification starts from the flutter pair (2)",
                options.n_modes
            ),
        });
    }
    let pair = identify(input, outputs, sample_rate_hz, options)?;
    let more = IdOptions {
        n_modes: 3,
        ..options.clone()
    };
    let three = match identify(input, outputs, sample_rate_hz, &more) {
        Ok(t) => t,
        Err(e) => {
            return Ok(BandModes::pair_only(
                pair,
                format!("no fit with three modes: {e}"),
            ));
        }
    };
    Ok(match extra_mode(&pair, &three, outputs.len()) {
        Ok((pair_idx, extra)) => BandModes {
            identification: three,
            pair: pair_idx,
            extra: vec![extra],
            extra_rejected: None,
        },
        Err(why) => BandModes::pair_only(pair, why),
    })
}

fn half_width_hz(m: &ModeEstimate) -> f64 {
    m.damping_ratio * m.frequency_hz
}

/// The pair's indices in `three` and the extra mode's, or why the third mode is not kept.
fn extra_mode(
    two: &Identification,
    three: &Identification,
    channels: usize,
) -> Result<([usize; 2], usize), String> {
    let (q2, q3) = (&two.quality, &three.quality);
    let (c2, c3) = (
        q2.reduced_chi_square * q2.degrees_of_freedom as f64,
        q3.reduced_chi_square * q3.degrees_of_freedom as f64,
    );
    let added = (2 + 2 * channels) as f64;
    let f_stat = (c2 - c3) / added / q3.reduced_chi_square.max(f64::MIN_POSITIVE);
    // NaN (no cost drop to speak of) rejects as well.
    if f_stat.is_nan() || f_stat < EXTRA_MODE_MIN_F {
        return Err(format!(
            "a third mode lowers the cost by F = {f_stat:.1}, below {EXTRA_MODE_MIN_F}"
        ));
    }
    // Each pair mode must reappear in the larger fit within its half-power half-width.
    let mut used = [false; 3];
    let mut pair_idx = [0usize; 2];
    for (k, m) in two.modes.iter().enumerate() {
        let best = (0..3)
            .filter(|&i| !used[i])
            .min_by(|&a, &b| {
                (three.modes[a].frequency_hz - m.frequency_hz)
                    .abs()
                    .total_cmp(&(three.modes[b].frequency_hz - m.frequency_hz).abs())
            })
            .ok_or("the three-mode fit has fewer than three modes")?;
        let shift = (three.modes[best].frequency_hz - m.frequency_hz).abs();
        if shift > half_width_hz(m) {
            return Err(format!(
                "the pair's {:.2} Hz mode moves {shift:.2} Hz with a third mode, more than its \
                 half-power half-width {:.2} Hz: one peak split, not a further mode",
                m.frequency_hz,
                half_width_hz(m)
            ));
        }
        used[best] = true;
        pair_idx[k] = best;
    }
    let extra = (0..3).find(|&i| !used[i]).ok_or("no third mode left")?;
    let e = &three.modes[extra];
    let line = q3.line_spacing_hz;
    if 2.0 * half_width_hz(e) < EXTRA_MODE_MIN_LINES * line {
        return Err(format!(
            "the third mode ({:.2} Hz, ζ {:.4}) is {:.3} Hz wide at half power, narrower than \
             {EXTRA_MODE_MIN_LINES} lines of {line:.3} Hz",
            e.frequency_hz,
            e.damping_ratio,
            2.0 * half_width_hz(e)
        ));
    }
    let determined = e.damping_ratio_sigma <= 0.5 * e.damping_ratio
        && e.frequency_sigma_hz <= 0.5 * half_width_hz(e);
    if !determined {
        return Err(format!(
            "the third mode ({:.2} Hz, ζ {:.4}) is not determined: σ_ζ {:.4}, σ_f {:.3} Hz",
            e.frequency_hz, e.damping_ratio, e.damping_ratio_sigma, e.frequency_sigma_hz
        ));
    }
    for &p in &pair_idx {
        let m = &three.modes[p];
        let gap = (m.frequency_hz - e.frequency_hz).abs();
        if gap <= half_width_hz(m) + half_width_hz(e) {
            return Err(format!(
                "the third mode ({:.2} Hz) overlaps the {:.2} Hz mode: {gap:.2} Hz apart, \
                 within their half-power half-widths",
                e.frequency_hz, m.frequency_hz
            ));
        }
    }
    pair_idx.sort_unstable();
    Ok((pair_idx, extra))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{RscSweep, SensorNoise, SyntheticMode, sweep_record, wing_pair};

    fn band(third: Option<(f64, f64, f64)>, seed: u64) -> BandModes {
        let mut sys = wing_pair(25.0, 0.045, 29.5, 0.015, true);
        if let Some((f, z, gain)) = third {
            sys.modes.push(SyntheticMode {
                frequency_hz: f,
                damping_ratio: z,
                input_gain: gain,
                shape: vec![0.3, 0.2, 0.4, 0.05],
            });
        }
        let rec = sweep_record(
            &sys,
            &RscSweep::default(),
            256.0,
            8,
            4,
            &SensorNoise::ACCELEROMETER,
            seed,
        );
        identify_band(
            &rec.input,
            &rec.output_slices(),
            256.0,
            &IdOptions::periodic(1024),
        )
        .expect("identified")
    }

    #[test]
    fn a_resolved_third_mode_is_kept_and_the_pair_is_found_in_it() {
        for seed in 1..=3 {
            let b = band(Some((27.4, 0.02, 8.0)), seed);
            assert!(
                b.extra_rejected.is_none(),
                "seed {seed}: {:?}",
                b.extra_rejected
            );
            let [lo, hi] = b.pair_modes();
            assert!((lo.frequency_hz - 25.0).abs() < 0.05, "{}", lo.frequency_hz);
            assert!((hi.frequency_hz - 29.5).abs() < 0.05, "{}", hi.frequency_hz);
            let e = b.extra_modes().next().expect("extra");
            assert!(
                (e.frequency_hz - 27.4).abs() < 3.0 * e.frequency_sigma_hz,
                "{} ± {}",
                e.frequency_hz,
                e.frequency_sigma_hz
            );
            assert!(
                (e.damping_ratio - 0.02).abs() < 3.0 * e.damping_ratio_sigma,
                "{} ± {}",
                e.damping_ratio,
                e.damping_ratio_sigma
            );
        }
    }

    #[test]
    fn two_modes_stay_two() {
        for seed in 1..=4 {
            let b = band(None, seed);
            assert!(
                b.extra.is_empty(),
                "seed {seed}: kept {:?}",
                b.extra_modes().next()
            );
            assert!(b.extra_rejected.is_some());
            assert_eq!(b.pair, [0, 1]);
        }
    }

    #[test]
    fn the_pair_must_be_asked_for() {
        let opts = IdOptions {
            n_modes: 3,
            ..IdOptions::default()
        };
        let u = vec![0.0; 4096];
        let y = [u.as_slice()];
        assert!(matches!(
            identify_band(&u, &y, 256.0, &opts),
            Err(IdError::InvalidOptions { .. })
        ));
    }
}
