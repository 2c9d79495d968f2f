//! Sweep points in the model fit (`calibrate model --sweeps`): per sweep and channel, the
//! frequency response over the sweep's band, H1 of the channel against the gust angle the
//! predictor reconstructs from the cylinder, measured and predicted over the same record with
//! the same input, the predicted one seen through the channel's anti-alias filter. The
//! residuals are the real and imaginary parts of their difference over the measured H1's
//! random error, so sweeps and dwells enter one noise-weighted fit.

use gustrig_clearance::{Averaging, IdOptions, frequency_response};
use gustrig_config::RigConfig;
use gustrig_control::TickRecord;
use gustrig_control::plan::{Excitation, TestPlan};
use nalgebra::Complex;
use rayon::prelude::*;

use super::model::{LEAD_TICKS, N, SessionData, anti_alias_hz, predictors, record_ticks};

/// The sample rate of the records (the loop's).
const SAMPLE_RATE_HZ: f64 = 256.0;

/// Relative floor on a line's σ: where the coherence is 1 to rounding, the weight would be
/// unbounded and one line would take the fit.
const SIGMA_FLOOR_RELATIVE: f64 = 1e-3;

/// A line the measurement determines: |H1| at least this many σ of its real part.
const DETERMINED_SIGMAS: f64 = 5.0;

/// One sweep point of a session.
#[derive(Debug, Clone)]
pub(super) struct Sweep {
    pub label: String,
    pub session: usize,
    pub run_from: usize,
    pub ticks: Vec<usize>,
    pub period_samples: usize,
    pub band_hz: (f64, f64),
}

/// One sweep's lines at one parameter set: [channel][line].
#[derive(Debug, Clone)]
pub(super) struct SweepLines {
    pub measured: Vec<Vec<Complex<f64>>>,
    pub sigma: Vec<Vec<f64>>,
    pub predicted: Vec<Vec<Complex<f64>>>,
}

/// The session's sweep points with at least two whole periods recorded (the H1 averages
/// whole periods of the repeated sweep).
pub(super) fn sweeps_of(plan: &TestPlan, records: &[TickRecord], session: usize) -> Vec<Sweep> {
    let mut out = Vec::new();
    for (i, seg) in plan.segments.iter().enumerate() {
        let Excitation::Sweep {
            f1_hz,
            f2_hz,
            period_s,
        } = seg.excitation
        else {
            continue;
        };
        if seg.clearance.is_some() {
            continue;
        }
        let ticks = record_ticks(records, i);
        let period_samples = (period_s * SAMPLE_RATE_HZ).round() as usize;
        if period_samples == 0 || ticks.len() < 2 * period_samples {
            continue;
        }
        // Whole periods only: the periodic H1 needs no window.
        let whole = ticks.len() / period_samples * period_samples;
        let ticks = ticks[ticks.len() - whole..].to_vec();
        let run_from = ticks[0].saturating_sub(LEAD_TICKS);
        out.push(Sweep {
            label: seg.label.clone(),
            session,
            run_from,
            ticks,
            period_samples,
            band_hz: (f1_hz.min(f2_hz).max(0.5), f1_hz.max(f2_hz)),
        });
    }
    out
}

/// Measured and predicted lines of every sweep at `x`, the sweeps in parallel.
pub(super) fn predict_sweeps(
    base: &RigConfig,
    keys: &[String],
    x: &[f64],
    sessions: &[SessionData],
    sweeps: &[&Sweep],
) -> Result<Vec<SweepLines>, String> {
    if sweeps.is_empty() {
        return Ok(Vec::new());
    }
    let (cfgs, fresh) = predictors(base, keys, x, sessions)?;
    sweeps
        .par_iter()
        .map(|w| {
            let sd = &sessions[w.session];
            let cfg = &cfgs[w.session];
            let mut p = fresh[w.session].clone();
            let last = *w.ticks.last().ok_or("empty sweep")?;
            let t0 = sd.records[w.run_from].time_ns;
            let n = w.ticks.len();
            let mut input = Vec::with_capacity(n);
            let mut measured: Vec<Vec<f64>> = (0..N).map(|_| Vec::with_capacity(n)).collect();
            let mut predicted: Vec<Vec<f64>> = (0..N).map(|_| Vec::with_capacity(n)).collect();
            let mut next = 0;
            for k in w.run_from..=last {
                let r = &sd.records[k];
                let pr = p
                    .on_tick_at(r, r.time_ns - t0)
                    .map_err(|e| format!("{}: tick {k}: {e}", sd.name))?;
                if w.ticks.get(next) == Some(&k) {
                    input.push(pr.gust_angle_rad);
                    for c in 0..N {
                        measured[c].push(r.values[c]);
                        predicted[c].push(pr.predicted[c]);
                    }
                    next += 1;
                }
            }
            let opts = IdOptions {
                band_low_hz: w.band_hz.0,
                band_high_hz: w.band_hz.1,
                averaging: Averaging::Periodic {
                    period_samples: w.period_samples,
                },
                ..IdOptions::default()
            };
            let frf = |ys: &[Vec<f64>]| {
                let refs: Vec<&[f64]> = ys.iter().map(Vec::as_slice).collect();
                frequency_response(&input, &refs, SAMPLE_RATE_HZ, &opts)
                    .map_err(|e| format!("{}: {}: {e}", sd.name, w.label))
            };
            let m = frf(&measured)?;
            let q = frf(&predicted)?;
            let mut pred_h = q.h1;
            for (c, row) in pred_h.iter_mut().enumerate() {
                let cut = anti_alias_hz(cfg, c);
                for (h, f) in row.iter_mut().zip(&q.frequencies_hz) {
                    let (g, ph) = gustrig_model::harmonics::butterworth2(*f, cut);
                    *h *= Complex::from_polar(g, ph);
                }
            }
            let sigma = m
                .component_variance
                .iter()
                .zip(&m.h1)
                .map(|(v, h)| {
                    v.iter()
                        .zip(h)
                        .map(|(v, h)| v.max(0.0).sqrt().max(SIGMA_FLOOR_RELATIVE * h.norm()))
                        .collect()
                })
                .collect();
            Ok(SweepLines {
                measured: m.h1,
                sigma,
                predicted: pred_h,
            })
        })
        .collect()
}

/// The σ-weighted real and imaginary differences of every sweep line, in a fixed order.
pub(super) fn sweep_residuals(lines: &[SweepLines]) -> Vec<f64> {
    let mut r = Vec::new();
    for w in lines {
        for ((m, q), s) in w.measured.iter().zip(&w.predicted).zip(&w.sigma) {
            for ((m, q), s) in m.iter().zip(q).zip(s) {
                let d = (q - m) / s.max(1e-300);
                r.push(d.re);
                r.push(d.im);
            }
        }
    }
    r
}

/// Per channel, the RMS over sweeps and lines of |H predicted - H measured| relative to
/// the RMS of |H measured| (1): how much of the sweeps' frequency response the model misses.
/// Over the lines the measurement determines (|H| above `DETERMINED_SIGMAS` σ): where the
/// gust is weak (below 10 Hz it falls to 0 at 0 Hz) the root and lag channels' H1 is noise.
pub(super) fn frf_misfit(
    lines: &[SweepLines],
    channels: &[&str],
) -> serde_json::Map<String, serde_json::Value> {
    let mut out = serde_json::Map::new();
    if lines.is_empty() {
        return out;
    }
    for (c, name) in channels.iter().enumerate() {
        let (mut dd, mut mm) = (0.0, 0.0);
        for w in lines {
            for ((m, q), s) in w.measured[c].iter().zip(&w.predicted[c]).zip(&w.sigma[c]) {
                if m.norm() > DETERMINED_SIGMAS * s {
                    dd += (q - m).norm_sqr();
                    mm += m.norm_sqr();
                }
            }
        }
        out.insert(
            (*name).to_string(),
            serde_json::json!((dd / mm.max(1e-300)).sqrt()),
        );
    }
    out
}
