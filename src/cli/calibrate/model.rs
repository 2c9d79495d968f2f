//! `gustrig calibrate model SESSION.mcap... --rig RIG --fit KEY,... --out FITTED.toml`:
//! model updating. The sessions' harmonic dwells give, per channel, the measured first and
//! second harmonic against the gust phase (the same regression as the gust calibration); the
//! predictor, run over each session's ticks (re-simulated by the control step from the logged
//! frames, as replay does) with the rig file's parameters changed, gives the predicted ones.
//! Levenberg–Marquardt on the parameters' relative changes minimises the noise-weighted
//! difference; σ and correlations come from the Jacobian at the optimum, widened to the noise
//! the records show at their lines (`model_sigma.rs`), so a parameter the dwells do not
//! determine shows as such instead of a confident value. With `--sweeps` the
//! sweep points' frequency response over their band joins the fit (`model_sweep.rs`).

use std::path::PathBuf;

use anyhow::{Context, anyhow};
use clap::Args;
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::plan::Excitation;
use gustrig_control::{CHANNELS, Controller, TestPlan, TickRecord};
use gustrig_telemetry::Topic;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use super::model_sigma;
use super::model_sweep::{Sweep, SweepLines, frf_misfit, predict_sweeps, sweep_residuals};
use crate::exit::{CmdResult, Failure, bad_input, runtime};
use gustrig_model::harmonics::HarmonicAccumulator;

/// Channels the predictor predicts (the gust angle, the sixth, is its input).
pub(super) const N: usize = 5;

#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Sessions with harmonic dwells (e.g. rig-config/plans/ten-minutes.toml); a directory
    /// stands for the `*.mcap` files in it, in name order.
    #[arg(required = true)]
    pub sessions: Vec<PathBuf>,
    /// The rig file whose parameters are updated.
    #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
    pub rig: PathBuf,
    /// Rig-file keys to fit, comma-separated: wing.gj_n_m2, wing.ei_flap_n_m2,
    /// wing.damping_ratio_flap, wing.damping_ratio_lag, wing.damping_ratio_torsion,
    /// root.kr_n_per_m (the sessions' support), gust.amplitude_scale.
    #[arg(long, value_delimiter = ',', required = true)]
    pub fit: Vec<String>,
    /// The fitted rig file (one fit over all the sessions' dwells).
    #[arg(long, required_unless_present = "per_session")]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub force: bool,
    #[arg(long)]
    pub json: bool,
    /// Fit the sweep points too: their frequency response over the sweep's band, beside the
    /// dwells' lines.
    #[arg(long)]
    pub sweeps: bool,
    /// Fit each session of one campaign directory on its own, into --table (a row per
    /// session: the fitted values, σ, residuals), instead of one fit into --out.
    #[arg(long, requires = "table", conflicts_with = "out")]
    pub per_session: bool,
    /// With --per-session: the campaign's table (JSON); shards join with `calibrate merge`.
    #[arg(long, value_name = "TABLE.json")]
    pub table: Option<PathBuf>,
    /// With --per-session: fit only shard I of N of the directory's sessions (index % N ==
    /// I); `auto` from SLURM_ARRAY_TASK_ID/_COUNT or JOB_COMPLETION_INDEX/JOB_COMPLETIONS.
    #[arg(long, value_name = "I/N|auto", requires = "per_session", value_parser = gustrig_study::record::parse_shard)]
    pub shard: Option<gustrig_study::record::Shard>,
}

const KEYS: [&str; 7] = [
    "wing.gj_n_m2",
    "wing.ei_flap_n_m2",
    "wing.damping_ratio_flap",
    "wing.damping_ratio_lag",
    "wing.damping_ratio_torsion",
    "root.kr_n_per_m",
    "gust.amplitude_scale",
];

/// One dwell: its session, frequency and the record's tick indices.
#[derive(Debug, Clone)]
struct Dwell {
    label: String,
    frequency_hz: f64,
    airspeed_mps: Option<f64>,
    /// Index of the session in the list, and the tick the predictor starts at for this dwell
    /// (a lead before its record: the model starts from its static equilibrium).
    session: usize,
    run_from: usize,
    ticks: Vec<usize>,
    /// Measured (sin, cos) coefficients of the 1f and 2f lines per channel, and their σ.
    measured: [[f64; 4]; N],
    sigma: [f64; N],
    /// The measured coefficients' covariance from the record's blocks (`model_sigma.rs`).
    block_cov: Option<model_sigma::LineCovariance>,
}

pub(super) struct SessionData {
    pub(super) name: String,
    pub(super) plan: TestPlan,
    pub(super) records: Vec<TickRecord>,
    /// The support the plan runs (the fitted kr is this one's).
    pub(super) support: SupportSelect,
    dwells: Vec<Dwell>,
    sweeps: Vec<Sweep>,
}

#[derive(Debug, Clone, Serialize)]
pub(super) struct ParamOut {
    pub key: String,
    pub initial: f64,
    pub fitted: f64,
    pub sigma: f64,
    /// σ relative to the fitted value above 20 % or a correlation above 0.95: the dwells do
    /// not determine it.
    pub determined: bool,
}

#[derive(Debug, Serialize)]
struct ModelOut {
    parameters: Vec<ParamOut>,
    residual_rms_before: serde_json::Map<String, serde_json::Value>,
    residual_rms_after: serde_json::Map<String, serde_json::Value>,
    /// Per channel, the sweeps' FRF misfit |H pred - H meas| over |H meas| (RMS over lines),
    /// before and after (empty without --sweeps).
    frf_misfit_before: serde_json::Map<String, serde_json::Value>,
    frf_misfit_after: serde_json::Map<String, serde_json::Value>,
    sweeps: usize,
    /// Every dwell and channel's first-harmonic misfit after the fit, largest first.
    residuals_after: Vec<PointResidual>,
    /// The misfits above `UNEXPLAINED_SIGMAS` and `UNEXPLAINED_FRACTION` of the line: what
    /// no fitted parameter removes.
    unexplained: Vec<PointResidual>,
    unexplained_sigmas: f64,
    unexplained_fraction: f64,
    correlations: Vec<Vec<f64>>,
    dwells: usize,
    model_evaluations: usize,
    iterations: usize,
    reduced_chi_square: f64,
    wall_s: f64,
    sessions: Vec<String>,
    out: String,
}

/// Harmonic coefficients of each channel against the gust phase over a dwell's ticks.
fn lines(values: &mut dyn Iterator<Item = (f64, [f64; N])>) -> Option<([[f64; 4]; N], [f64; N])> {
    let mut acc: [HarmonicAccumulator; N] = std::array::from_fn(|_| HarmonicAccumulator::default());
    for (psi, v) in values {
        for c in 0..N {
            acc[c].push(psi, v[c], 0.0);
        }
    }
    let mut out = [[0.0; 4]; N];
    let mut sigma = [0.0; N];
    for c in 0..N {
        let (coef, s) = acc[c].coefficients()?;
        out[c] = coef;
        sigma[c] = s;
    }
    Some((out, sigma))
}

/// The lines of each of `model_sigma::BLOCKS` consecutive blocks of a record.
fn block_lines(values: &[(f64, [f64; N])]) -> Vec<[[f64; 4]; N]> {
    values
        .chunks(values.len().div_ceil(model_sigma::BLOCKS).max(1))
        .filter_map(|b| lines(&mut b.iter().copied()).map(|(l, _)| l))
        .collect()
}

/// The ticks segment `i` recorded, in order.
pub(super) fn record_ticks(records: &[TickRecord], i: usize) -> Vec<usize> {
    records
        .iter()
        .enumerate()
        .filter(|(_, r)| r.recording && r.segment as usize == i)
        .map(|(k, _)| k)
        .collect()
}

/// Rig time the predictor runs before a dwell's record, for its start from the static
/// equilibrium to settle (the record itself then averages whole cycles).
pub(super) const LEAD_TICKS: usize = 3 * 256;

pub(super) fn read_session(
    path: &std::path::Path,
    index: usize,
    ratio: f64,
) -> Result<SessionData, Failure> {
    let name = path.display().to_string();
    let s = gustrig_session::read_session(path).map_err(bad_input)?;
    let inputs = crate::replay::StepInputs::read(&s, &name)?;
    if s.metadata
        .get(gustrig_session::PREDICTOR_TIME_KEY)
        .map(String::as_str)
        == Some(gustrig_session::PREDICTOR_TIME_SYNC)
    {
        return Err(bad_input(anyhow!(
            "{name}: a real-clock session (predictor fed at SYNC times): model updating reads \
             virtual-clock sessions only so far; replay it first or use a virtual rehearsal"
        )));
    }
    let n = s.topic(Topic::Tick.name()).len();
    let mut controller = Controller::new(&inputs.plan, inputs.limits.clone());
    let records: Vec<TickRecord> = (0..n as u64)
        .map(|k| controller.step(&inputs.tick(k)).record)
        .collect();
    let plan = inputs.plan.clone();
    let mut dwells = Vec::new();
    for (i, seg) in plan.segments.iter().enumerate() {
        let Excitation::Harmonic { frequency_hz } = seg.excitation else {
            continue;
        };
        let ticks = record_ticks(&records, i);
        let vals: Vec<(f64, [f64; N])> = ticks
            .iter()
            .map(|&k| {
                let r = &records[k];
                let mut v = [0.0; N];
                v.copy_from_slice(&r.values[..N]);
                (ratio * r.cylinder_angle_rad, v)
            })
            .collect();
        if let Some((measured, sigma)) = lines(&mut vals.iter().copied()) {
            let run_from = ticks.first().map_or(0, |t| t.saturating_sub(LEAD_TICKS));
            dwells.push(Dwell {
                label: seg.label.clone(),
                frequency_hz,
                airspeed_mps: seg.airspeed_mps,
                session: index,
                run_from,
                ticks,
                measured,
                sigma,
                block_cov: model_sigma::block_covariance(&block_lines(&vals)),
            });
        }
    }
    let support = plan
        .segments
        .iter()
        .find_map(|s| s.support.clone())
        .map(SupportSelect::Named)
        .unwrap_or(SupportSelect::Default);
    let sweeps = super::model_sweep::sweeps_of(&plan, &records, index);
    Ok(SessionData {
        name,
        plan,
        records,
        support,
        dwells,
        sweeps,
    })
}

/// The rig with the parameters at `base × (1 + x)`.
pub(super) fn rig_at(
    base: &RigConfig,
    keys: &[String],
    x: &[f64],
    support: &SupportSelect,
) -> Result<RigConfig, String> {
    let mut cfg = base.clone();
    for (k, dx) in keys.iter().zip(x) {
        let f = 1.0 + dx;
        if f <= 0.05 {
            return Err(format!(
                "{k}: the fit drove it below 5 % of its initial value"
            ));
        }
        match k.as_str() {
            "wing.gj_n_m2" => cfg.wing.gj_n_m2 *= f,
            "wing.ei_flap_n_m2" => cfg.wing.ei_flap_n_m2 *= f,
            "wing.damping_ratio_flap" => cfg.wing.damping_ratio_flap *= f,
            "wing.damping_ratio_lag" => cfg.wing.damping_ratio_lag *= f,
            "wing.damping_ratio_torsion" => cfg.wing.damping_ratio_torsion *= f,
            "root.kr_n_per_m" => {
                let name = support_name(&cfg, support);
                let s = cfg
                    .root
                    .support
                    .iter_mut()
                    .find(|s| s.name == name)
                    .ok_or_else(|| {
                        "root.kr_n_per_m: the sessions' support is not in the rig file".to_string()
                    })?;
                s.kr_n_per_m *= f;
            }
            "gust.amplitude_scale" => {
                for c in &mut cfg.gust_generator.calibration {
                    c.a1_deg.iter_mut().for_each(|v| *v *= f);
                    c.a2_deg.iter_mut().for_each(|v| *v *= f);
                }
            }
            other => return Err(format!("unknown key {other}")),
        }
    }
    Ok(cfg)
}

/// Each session's rig at `x` and its predictor. Building a predictor (modes, static
/// equilibria) costs far more than a point's ticks: one per session, cloned fresh per point.
pub(super) fn predictors(
    base: &RigConfig,
    keys: &[String],
    x: &[f64],
    sessions: &[SessionData],
) -> Result<(Vec<RigConfig>, Vec<gustrig_control::predictor::Predictor>), String> {
    let cfgs: Vec<RigConfig> = sessions
        .iter()
        .map(|sd| rig_at(base, keys, x, &sd.support))
        .collect::<Result<_, _>>()?;
    let fresh = sessions
        .iter()
        .zip(&cfgs)
        .map(|(sd, cfg)| gustrig_session::predictor_for(cfg, &sd.plan).map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    Ok((cfgs, fresh))
}

/// Predicted lines of every dwell at `x`, the dwells in parallel (each its own predictor),
/// seen through each channel's anti-alias filter as the DAQ measures them.
fn predict(
    base: &RigConfig,
    keys: &[String],
    x: &[f64],
    sessions: &[SessionData],
    dwells: &[&Dwell],
    ratio: f64,
) -> Result<Vec<[[f64; 4]; N]>, String> {
    let (cfgs, fresh) = predictors(base, keys, x, sessions)?;
    dwells
        .par_iter()
        .map(|d| {
            let sd = &sessions[d.session];
            let cfg = &cfgs[d.session];
            let mut p = fresh[d.session].clone();
            let last = *d.ticks.last().ok_or("empty dwell")?;
            let mut preds: Vec<(f64, [f64; N])> = Vec::with_capacity(d.ticks.len());
            let mut next = 0;
            // The dwell's model time starts at its first tick (the model would otherwise
            // integrate from the session's start); the gust's phase is the cylinder's.
            let t0 = sd.records[d.run_from].time_ns;
            for k in d.run_from..=last {
                let r = &sd.records[k];
                let pr = p
                    .on_tick_at(r, r.time_ns - t0)
                    .map_err(|e| format!("{}: tick {k}: {e}", sd.name))?;
                if d.ticks.get(next) == Some(&k) {
                    preds.push((ratio * r.cylinder_angle_rad, pr.predicted.map(f64::from)));
                    next += 1;
                }
            }
            let (mut l, _) = lines(&mut preds.into_iter())
                .ok_or_else(|| format!("{}: {}: no prediction", sd.name, d.label))?;
            let exc = sd.plan.segments[sd.records[last].segment as usize].excitation;
            if let Excitation::Harmonic { frequency_hz } = exc {
                for (c, line) in l.iter_mut().enumerate() {
                    let cut = anti_alias_hz(cfg, c);
                    for (h, j) in [(1.0, 0), (2.0, 2)] {
                        let (g, ph) = gustrig_model::harmonics::butterworth2(h * frequency_hz, cut);
                        // (s + i k) x g e^{i ph}: y = A sin(ψ + φ) with s + i k = A e^{iφ}.
                        let (s, k) = (line[j], line[j + 1]);
                        let (cs, sn) = (ph.cos(), ph.sin());
                        line[j] = g * (s * cs - k * sn);
                        line[j + 1] = g * (s * sn + k * cs);
                    }
                }
            }
            Ok(l)
        })
        .collect()
}

/// The DAQ anti-alias cutoff of record channel `c` (0: none fitted, no filter).
pub(super) fn anti_alias_hz(cfg: &RigConfig, c: usize) -> f64 {
    let name = CHANNELS[c]
        .trim_end_matches("_mps2")
        .trim_end_matches("_m")
        .trim_end_matches("_rad");
    cfg.sensors
        .channel
        .iter()
        .find(|ch| ch.name == name)
        .map_or(0.0, |ch| ch.anti_alias_hz)
}

fn residuals(pred: &[[[f64; 4]; N]], dwells: &[&Dwell]) -> DVector<f64> {
    let mut r = Vec::with_capacity(pred.len() * N * 4);
    for (p, d) in pred.iter().zip(dwells) {
        for ((pc, mc), sc) in p.iter().zip(&d.measured).zip(&d.sigma) {
            for (pj, mj) in pc.iter().zip(mc) {
                r.push((pj - mj) / sc.max(1e-12));
            }
        }
    }
    DVector::from_vec(r)
}

/// Per channel, the RMS over dwells of |predicted - measured| first-harmonic amplitude (SI).
fn residual_rms(
    pred: &[[[f64; 4]; N]],
    dwells: &[&Dwell],
) -> serde_json::Map<String, serde_json::Value> {
    let mut m = serde_json::Map::new();
    if dwells.is_empty() {
        return m;
    }
    for c in 0..N {
        let ss: f64 = pred
            .iter()
            .zip(dwells)
            .map(|(p, d)| {
                (p[c][0] - d.measured[c][0]).powi(2) + (p[c][1] - d.measured[c][1]).powi(2)
            })
            .sum();
        m.insert(
            CHANNELS[c].to_string(),
            serde_json::json!((ss / dwells.len().max(1) as f64).sqrt()),
        );
    }
    m
}

/// One dwell's first-harmonic misfit on one channel after the fit.
#[derive(Debug, Clone, Serialize)]
pub(super) struct PointResidual {
    pub session: String,
    pub point: String,
    pub frequency_hz: f64,
    pub airspeed_mps: Option<f64>,
    pub channel: String,
    /// First-harmonic amplitudes, measured and predicted (the channel's SI unit).
    pub measured_amplitude: f64,
    pub predicted_amplitude: f64,
    /// |predicted - measured| of the complex line (SI), and in the line's measured σ.
    pub residual: f64,
    pub residual_sigmas: f64,
}

/// A misfit the fitted parameters leave that is more than noise and the model's small errors:
/// a parameter left out of the fit, or structure the model lacks (a mode, a nonlinearity);
/// above this many σ of the measured line and this fraction of its amplitude. On the virtual rig the lines' σ are tiny (a
/// reduced χ² of 670 with the right structure, misfits up to 4 % of the line), so σ alone
/// flags every line; the bi-beam mode the predictor lacks leaves 16-27 % near 25-27 Hz.
pub(super) const UNEXPLAINED_SIGMAS: f64 = 10.0;
pub(super) const UNEXPLAINED_FRACTION: f64 = 0.10;

impl PointResidual {
    fn unexplained(&self) -> bool {
        self.residual_sigmas > UNEXPLAINED_SIGMAS
            && self.residual > UNEXPLAINED_FRACTION * self.measured_amplitude
    }
}

/// Per dwell and channel, what the fit leaves: where a missing mode shows (which channel,
/// which frequency), with the largest first.
fn point_residuals(
    pred: &[[[f64; 4]; N]],
    dwells: &[&Dwell],
    sessions: &[SessionData],
) -> Vec<PointResidual> {
    let mut out = Vec::with_capacity(dwells.len() * N);
    for (p, d) in pred.iter().zip(dwells) {
        for c in 0..N {
            let (m, q) = (&d.measured[c], &p[c]);
            let residual = (q[0] - m[0]).hypot(q[1] - m[1]);
            out.push(PointResidual {
                session: sessions[d.session].name.clone(),
                point: d.label.clone(),
                frequency_hz: d.frequency_hz,
                airspeed_mps: d.airspeed_mps,
                channel: CHANNELS[c].to_string(),
                measured_amplitude: m[0].hypot(m[1]),
                predicted_amplitude: q[0].hypot(q[1]),
                residual,
                residual_sigmas: residual / d.sigma[c].max(1e-12),
            });
        }
    }
    out.sort_by(|a, b| b.residual_sigmas.total_cmp(&a.residual_sigmas));
    out
}

/// The predicted lines at one parameter set: every dwell's, and every sweep's FRF.
type Predicted = (Vec<[[f64; 4]; N]>, Vec<SweepLines>);

/// Levenberg–Marquardt on the parameters' relative changes over every dwell of `sessions`;
/// σ and correlations from the Jacobian at the optimum.
pub(super) fn fit(
    base: &RigConfig,
    keys: &[String],
    sessions: &[SessionData],
    ratio: f64,
    use_sweeps: bool,
) -> Result<Fit, Failure> {
    let dwells: Vec<&Dwell> = sessions.iter().flat_map(|s| s.dwells.iter()).collect();
    let sweeps: Vec<&Sweep> = if use_sweeps {
        sessions.iter().flat_map(|s| s.sweeps.iter()).collect()
    } else {
        Vec::new()
    };
    if use_sweeps && sweeps.is_empty() {
        return Err(bad_input(anyhow!(
            "--sweeps: {} have no sweep point with two whole periods recorded",
            sessions
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    // A sweep gives a line per frequency of its band; a dwell gives one.
    if sweeps.is_empty() && dwells.len() < keys.len() {
        return Err(bad_input(anyhow!(
            "{}: {} harmonic dwell(s) for {} parameter(s): model updating needs harmonic points \
             (e.g. rig-config/plans/ten-minutes.toml), or sweep points with --sweeps",
            sessions
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            dwells.len(),
            keys.len()
        )));
    }
    // Dwells' lines and sweeps' FRF lines, one residual vector.
    let eval = |x: &[f64]| -> Result<Predicted, String> {
        Ok((
            predict(base, keys, x, sessions, &dwells, ratio)?,
            predict_sweeps(base, keys, x, sessions, &sweeps)?,
        ))
    };
    let all_residuals = |(d, w): &Predicted| {
        let mut v = residuals(d, &dwells).data.as_vec().clone();
        v.extend(sweep_residuals(w));
        DVector::from_vec(v)
    };
    let p = keys.len();
    let mut x = vec![0.0; p];
    let pred0 = eval(&x).map_err(|e| runtime(anyhow!(e)))?;
    let before = residual_rms(&pred0.0, &dwells);
    let frf_before = frf_misfit(&pred0.1, &CHANNELS[..N]);
    let mut r = all_residuals(&pred0);
    let mut cost = r.norm_squared();
    let mut evaluations = 1;
    let mut lambda = 1e-3;
    let h = 1e-3;
    let mut jac = DMatrix::<f64>::zeros(r.len(), p);
    let mut iterations = 0;
    for _ in 0..15 {
        iterations += 1;
        // The Jacobian's columns in parallel: one predictor run per parameter.
        let cols: Vec<Result<DVector<f64>, String>> = (0..p)
            .map(|j| {
                let mut xj = x.clone();
                xj[j] += h;
                Ok((all_residuals(&eval(&xj)?) - &r) / h)
            })
            .collect();
        evaluations += p;
        for (j, c) in cols.into_iter().enumerate() {
            jac.set_column(j, &c.map_err(|e| runtime(anyhow!(e)))?);
        }
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let mut improved = false;
        for _ in 0..8 {
            let mut a_m = jtj.clone();
            for i in 0..p {
                a_m[(i, i)] *= 1.0 + lambda;
            }
            let Some(step) = a_m.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let xn: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            evaluations += 1;
            let Ok(pn) = eval(&xn) else {
                lambda *= 10.0;
                continue;
            };
            let rn = all_residuals(&pn);
            let cn = rn.norm_squared();
            if cn < cost {
                let rel = (cost - cn) / cost.max(1e-300);
                x = xn;
                r = rn;
                cost = cn;
                lambda = (lambda / 3.0).max(1e-9);
                improved = rel > 1e-4;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let pred = eval(&x).map_err(|e| runtime(anyhow!(e)))?;
    evaluations += 1;
    let after = residual_rms(&pred.0, &dwells);
    let frf_after = frf_misfit(&pred.1, &CHANNELS[..N]);
    let residuals_after = point_residuals(&pred.0, &dwells, sessions);
    let dof = (r.len() as f64 - p as f64).max(1.0);
    let chi2 = cost / dof;
    let line_noise: Vec<_> = dwells.iter().map(|d| (d.block_cov, d.sigma)).collect();
    let cov = model_sigma::covariance(&jac, chi2, &line_noise);
    let initial: Vec<f64> = keys
        .iter()
        .map(|k| value_of(base, k, &sessions[0].support))
        .collect();
    let mut correlations = vec![vec![0.0; p]; p];
    for i in 0..p {
        for j in 0..p {
            correlations[i][j] = cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt();
        }
    }
    let parameters: Vec<ParamOut> = (0..p)
        .map(|i| {
            let fitted = initial[i] * (1.0 + x[i]);
            let sigma = initial[i] * cov[(i, i)].sqrt();
            let correlated = (0..p).any(|j| j != i && correlations[i][j].abs() > 0.95);
            ParamOut {
                key: keys[i].clone(),
                initial: initial[i],
                fitted,
                sigma,
                determined: sigma.is_finite() && sigma < 0.2 * fitted.abs() && !correlated,
            }
        })
        .collect();
    Ok(Fit {
        x,
        parameters,
        before,
        after,
        frf_before,
        frf_after,
        residuals_after,
        correlations,
        dwells: dwells.len(),
        sweeps: sweeps.len(),
        evaluations,
        iterations,
        chi2,
    })
}

/// What a fit found.
pub(super) struct Fit {
    /// Relative changes of the keys.
    pub x: Vec<f64>,
    pub parameters: Vec<ParamOut>,
    pub before: serde_json::Map<String, serde_json::Value>,
    pub after: serde_json::Map<String, serde_json::Value>,
    /// Per channel, the sweeps' FRF misfit relative to the measured FRF (empty without
    /// sweeps).
    pub frf_before: serde_json::Map<String, serde_json::Value>,
    pub frf_after: serde_json::Map<String, serde_json::Value>,
    /// Every dwell and channel's misfit after the fit, largest first.
    pub residuals_after: Vec<PointResidual>,
    pub correlations: Vec<Vec<f64>>,
    pub dwells: usize,
    pub sweeps: usize,
    pub evaluations: usize,
    pub iterations: usize,
    pub chi2: f64,
}

/// The `--fit` keys, each known and once, in the order given.
pub(super) fn checked_keys(fit: &[String]) -> Result<Vec<String>, Failure> {
    let mut keys: Vec<String> = Vec::with_capacity(fit.len());
    for k in fit {
        if !KEYS.contains(&k.as_str()) {
            return Err(bad_input(anyhow!(
                "--fit {k}: expected keys among {}",
                KEYS.join(", ")
            )));
        }
        if !keys.contains(k) {
            keys.push(k.clone());
        }
    }
    Ok(keys)
}

/// The rig file's text and its parsed form.
pub(super) fn load_rig(path: &std::path::Path) -> Result<(String, RigConfig), Failure> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading {}", path.display()))
        .map_err(bad_input)?;
    let cfg = RigConfig::from_toml_str(&text, &path.display().to_string()).map_err(bad_input)?;
    Ok((text, cfg))
}

pub fn run(a: ModelArgs) -> CmdResult {
    let wall = std::time::Instant::now();
    let keys = checked_keys(&a.fit)?;
    if a.per_session {
        return super::model_campaign::run(&a, &keys);
    }
    let Some(out) = &a.out else {
        return Err(bad_input(anyhow!(
            "--out FITTED.toml: where the fitted rig file goes (or --per-session --table T.json)"
        )));
    };
    let mut paths = Vec::new();
    for p in &a.sessions {
        if p.is_dir() {
            paths.extend(crate::campaign_table::sessions_in(p)?);
        } else {
            paths.push(p.clone());
        }
    }
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("--rig", a.rig.as_path())];
    for s in &paths {
        inputs.push(("the session", s.as_path()));
    }
    crate::outputs::guard("--out", out, &inputs, a.force)?;
    let (rig_text, base) = load_rig(&a.rig)?;
    let ratio = base.gust_generator.frequency_ratio;
    let sessions: Vec<SessionData> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| read_session(p, i, ratio))
        .collect::<Result<_, _>>()?;
    let Fit {
        x,
        parameters,
        before,
        after,
        frf_before,
        frf_after,
        residuals_after,
        correlations,
        dwells,
        sweeps,
        evaluations,
        iterations,
        chi2,
    } = fit(&base, &keys, &sessions, ratio, a.sweeps)?;
    let fitted_cfg =
        rig_at(&base, &keys, &x, &sessions[0].support).map_err(|e| runtime(anyhow!(e)))?;
    let text = fitted_rig(&rig_text, &base, &fitted_cfg, &keys, &parameters, &sessions)?;
    RigConfig::from_toml_str(&text, &out.display().to_string())
        .context("the fitted rig file does not validate (a gustrig bug)")
        .map_err(runtime)?;
    std::fs::write(out, &text)
        .with_context(|| format!("writing {}", out.display()))
        .map_err(runtime)?;
    let out = ModelOut {
        parameters,
        residual_rms_before: before,
        residual_rms_after: after,
        frf_misfit_before: frf_before,
        frf_misfit_after: frf_after,
        sweeps,
        unexplained: residuals_after
            .iter()
            .filter(|r| r.unexplained())
            .cloned()
            .collect(),
        unexplained_sigmas: UNEXPLAINED_SIGMAS,
        unexplained_fraction: UNEXPLAINED_FRACTION,
        residuals_after,
        correlations,
        dwells,
        model_evaluations: evaluations,
        iterations,
        reduced_chi_square: chi2,
        wall_s: wall.elapsed().as_secs_f64(),
        sessions: sessions.iter().map(|s| s.name.clone()).collect(),
        out: out.display().to_string(),
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out).map_err(runtime)?);
    } else {
        for q in &out.parameters {
            println!(
                "{:<28} {:>12.6} -> {:>12.6} (sigma {:.6}){}",
                q.key,
                q.initial,
                q.fitted,
                q.sigma,
                if q.determined {
                    ""
                } else {
                    "  NOT DETERMINED by these dwells"
                }
            );
        }
        if !out.residual_rms_before.is_empty() {
            println!("first-harmonic residual RMS per channel (before -> after):");
        }
        for (k, v) in &out.residual_rms_before {
            println!(
                "  {k:<28} {:.4e} -> {:.4e}",
                v.as_f64().unwrap_or(f64::NAN),
                out.residual_rms_after[k].as_f64().unwrap_or(f64::NAN)
            );
        }
        if out.sweeps > 0 {
            println!(
                "sweep frequency-response misfit per channel, relative (before -> after), {} sweep(s):",
                out.sweeps
            );
            for (k, v) in &out.frf_misfit_before {
                println!(
                    "  {k:<28} {:.4} -> {:.4}",
                    v.as_f64().unwrap_or(f64::NAN),
                    out.frf_misfit_after[k].as_f64().unwrap_or(f64::NAN)
                );
            }
        }
        if out.unexplained.is_empty() {
            let worst = out.residuals_after.first();
            println!(
                "no line's misfit exceeds {UNEXPLAINED_SIGMAS} sigma and {:.0} % of the line after \
                 the fit{}",
                100.0 * UNEXPLAINED_FRACTION,
                worst.map_or(String::new(), |r| format!(
                    " (the largest: {} at {:.2} Hz, {:.1} sigma, {:.1} %)",
                    r.channel,
                    r.frequency_hz,
                    r.residual_sigmas,
                    100.0 * r.residual / r.measured_amplitude.max(1e-300)
                ))
            );
        } else {
            println!(
                "left after the fit, not explained by the fitted parameters (a parameter left out, \
                 or structure the model lacks): above {UNEXPLAINED_SIGMAS} sigma and {:.0} % of the \
                 line ({} of {} lines; the largest):",
                100.0 * UNEXPLAINED_FRACTION,
                out.unexplained.len(),
                out.residuals_after.len()
            );
            for r in out.unexplained.iter().take(8) {
                println!(
                    "  {:<24} {:>6.2} Hz  {:<28} {:>8.1} sigma  ({:.1} % of the measured {:.4e})",
                    r.point,
                    r.frequency_hz,
                    r.channel,
                    r.residual_sigmas,
                    100.0 * r.residual / r.measured_amplitude.max(1e-300),
                    r.measured_amplitude
                );
            }
        }
        println!(
            "{} dwells, {} iterations, {} model evaluations, reduced chi-square {:.2}, {:.1} s; wrote {}",
            out.dwells,
            out.iterations,
            out.model_evaluations,
            out.reduced_chi_square,
            out.wall_s,
            out.out
        );
    }
    Ok(())
}

/// The table support the sessions run (a named one, or the rig file's default).
fn support_name(cfg: &RigConfig, support: &SupportSelect) -> String {
    match support {
        SupportSelect::Named(n) => n.clone(),
        _ => cfg.root.default_support.clone(),
    }
}

fn value_of(cfg: &RigConfig, key: &str, support: &SupportSelect) -> f64 {
    match key {
        "wing.gj_n_m2" => cfg.wing.gj_n_m2,
        "wing.ei_flap_n_m2" => cfg.wing.ei_flap_n_m2,
        "wing.damping_ratio_flap" => cfg.wing.damping_ratio_flap,
        "wing.damping_ratio_lag" => cfg.wing.damping_ratio_lag,
        "wing.damping_ratio_torsion" => cfg.wing.damping_ratio_torsion,
        "root.kr_n_per_m" => {
            let name = support_name(cfg, support);
            cfg.root
                .support
                .iter()
                .find(|s| s.name == name)
                .map_or(f64::NAN, |s| s.kr_n_per_m)
        }
        // A scale on the file's calibration: 1 as written.
        _ => 1.0,
    }
}

/// The rig file with each fitted key's line replaced (and the calibration tables scaled for
/// the gust scale), with a provenance comment above each.
fn fitted_rig(
    text: &str,
    base: &RigConfig,
    fitted: &RigConfig,
    keys: &[String],
    params: &[ParamOut],
    sessions: &[SessionData],
) -> Result<String, Failure> {
    let date = super::today();
    let from = sessions
        .iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let mut out = text.to_string();
    for (k, q) in keys.iter().zip(params) {
        let note = format!(
            "# fitted by `gustrig calibrate model` on {date} from {from}: {} -> {:.6} (sigma {:.6}){}",
            q.initial,
            q.fitted,
            q.sigma,
            if q.determined {
                ""
            } else {
                "; NOT determined by the dwells"
            }
        );
        match k.as_str() {
            "gust.amplitude_scale" => {
                let tables: Vec<super::rig_text::Table> = fitted
                    .gust_generator
                    .calibration
                    .iter()
                    .map(|c| super::rig_text::Table {
                        airspeed_mps: c.airspeed_mps,
                        frequency_hz: c.frequency_hz.clone(),
                        a1_deg: c.a1_deg.iter().map(|v| super::round_to(*v, 5)).collect(),
                        a2_deg: c.a2_deg.iter().map(|v| super::round_to(*v, 5)).collect(),
                    })
                    .collect();
                out = super::rig_text::rewrite_gust_calibration(
                    &out,
                    &[format!(
                        "Gust calibration scaled by {:.6} (sigma {:.6}), fitted by `gustrig calibrate model` on {date} from {from}.",
                        q.fitted, q.sigma
                    )],
                    &tables,
                    None,
                )
                .map_err(|e| bad_input(anyhow!(e)))?;
            }
            "root.kr_n_per_m" => {
                let old = value_of(base, k, &sessions[0].support);
                out = replace_value(&out, "kr_n_per_m", old, q.fitted, &note)?;
            }
            key => {
                let name = key.trim_start_matches("wing.");
                out = replace_value(&out, name, q.initial, q.fitted, &note)?;
            }
        }
    }
    Ok(out)
}

/// The first `name = value` line whose value equals `old`, set to `new` under `note`.
fn replace_value(
    text: &str,
    name: &str,
    old: f64,
    new: f64,
    note: &str,
) -> Result<String, Failure> {
    let mut done = false;
    let mut out = String::with_capacity(text.len() + note.len() + 16);
    for l in text.lines() {
        if !done
            && let Some((k, v)) = l.split_once('=')
            && k.trim() == name
            && v.split('#')
                .next()
                .and_then(|v| v.trim().replace('_', "").parse::<f64>().ok())
                .is_some_and(|v| (v - old).abs() <= 1e-12 * old.abs().max(1.0))
        {
            out.push_str(note);
            out.push('\n');
            out.push_str(&format!("{name} = {new:?}\n"));
            done = true;
            continue;
        }
        out.push_str(l);
        out.push('\n');
    }
    if !done {
        return Err(bad_input(anyhow!(
            "the rig file has no line `{name} = {old}` to update"
        )));
    }
    Ok(out)
}
