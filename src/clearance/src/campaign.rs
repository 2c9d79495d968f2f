//! A clearance as it runs: the samples of each recorded airspeed step, their identification,
//! the margin fit over the steps so far, and the decision on the next step. The same code
//! runs beside the loop (live) and over a logged session (`gustrig clearance`), so the table
//! a researcher gets afterwards is the one the run decided on.

use serde::{Deserialize, Serialize};

use crate::fit_q::{MarginPoint, fit_margin};
use crate::identify::{IdOptions, identify};
use crate::margin::flutter_margin;
use crate::model_update::{ModalModel, ModelUpdate, UpdateOptions, UpdateStep, update_or_reason};
use crate::order::{BandModes, identify_band};
use crate::step::{StepRule, shrink_step};
use crate::trend::{DampingPoint, TrendOptions, damping_trend};

/// Everything the decision needs besides the measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CampaignOptions {
    /// Air density (kg/m³), for the dynamic pressure.
    pub air_density_kg_per_m3: f64,
    /// Band holding the flutter pair (Hz).
    pub band_low_hz: f64,
    /// Upper edge of the band (Hz).
    pub band_high_hz: f64,
    /// One sweep period in samples (the periodic averaging segment).
    pub period_samples: usize,
    /// Step schedule: nominal and minimum step, and `safety.clearance_margin`.
    pub rule: StepRule,
    /// The schedule's ceiling (m/s).
    pub max_airspeed_mps: f64,
    /// `safety.min_damping_ratio`: a step with a mode below it trips.
    pub min_damping_ratio: f64,
    /// `safety.clearance_disagreement_factor`.
    pub disagreement_factor: f64,
    /// The model's flutter speed at the clearance's support and root pitch (third estimate).
    pub model_flutter_speed_mps: Option<f64>,
}

/// One identified mode of a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StepMode {
    /// Natural frequency (Hz).
    pub frequency_hz: f64,
    /// Its standard deviation (Hz).
    pub frequency_sigma_hz: f64,
    /// Damping ratio (1).
    pub damping_ratio: f64,
    /// Its standard deviation (1).
    pub damping_ratio_sigma: f64,
}

impl From<&crate::identify::ModeEstimate> for StepMode {
    fn from(m: &crate::identify::ModeEstimate) -> Self {
        Self {
            frequency_hz: m.frequency_hz,
            frequency_sigma_hz: m.frequency_sigma_hz,
            damping_ratio: m.damping_ratio,
            damping_ratio_sigma: m.damping_ratio_sigma,
        }
    }
}

/// What the decision does with the next step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Take the next step.
    Step,
    /// Estimates disagree: the operator decides.
    Ask,
    /// End the clearance (the plan goes on).
    Stop,
    /// Trip the run (damping below the minimum).
    Trip,
}

/// Why a clearance stops without a trip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StopKind {
    /// The next step would pass the bound / clearance margin.
    MarginRule,
    /// The schedule's ceiling is cleared.
    MaxAirspeed,
    /// The step could not be identified.
    NoIdentification,
}

/// The decision after one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Decision {
    /// What to do.
    pub action: Action,
    /// For `Step` and `Ask`.
    pub next_airspeed_mps: Option<f64>,
    /// For `Stop`.
    pub stop: Option<StopKind>,
    /// Lower bound / clearance margin, when there is a bound (m/s).
    pub speed_limit_mps: Option<f64>,
    /// Why, in a sentence.
    pub reason: String,
}

/// One step's line of the clearance table (the `/clearance/step` message).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StepReport {
    /// Step number from 0.
    pub step: u32,
    /// Mean measured airspeed over the record (m/s).
    pub airspeed_mps: f64,
    /// Dynamic pressure at that airspeed (Pa).
    pub dynamic_pressure_pa: f64,
    /// Sweep periods averaged.
    pub sweeps_used: usize,
    /// The pair, by frequency.
    pub modes: Vec<StepMode>,
    /// Further modes the band's identification resolved besides the pair (a support mode),
    /// by frequency: the model update fits them, the margin does not.
    #[serde(default)]
    pub extra_modes: Vec<StepMode>,
    /// Why a fit with one more mode was not kept (None when it was, or not identified).
    #[serde(default)]
    pub extra_mode_rejected: Option<String>,
    /// Zimmerman–Weissenburger F of the pair (1/s⁴) and its σ; None when not identified.
    pub flutter_margin: Option<f64>,
    /// σ of F (1/s⁴).
    pub flutter_margin_sigma: Option<f64>,
    /// Why the step was not identified.
    pub identification_error: Option<String>,
    /// The margin fit over every identified step so far: flutter speed (m/s).
    pub predicted_flutter_speed_mps: Option<f64>,
    /// Its lower confidence bound (m/s).
    pub predicted_flutter_speed_lower_mps: Option<f64>,
    /// Why there is no prediction.
    pub no_prediction_reason: Option<String>,
    /// The damping trend of the pair's less damped mode (second estimate).
    pub damping_trend_flutter_speed_mps: Option<f64>,
    /// The trend's hump-mode warning.
    pub damping_trend_warning: Option<String>,
    /// The model's flutter speed (third estimate).
    pub model_flutter_speed_mps: Option<f64>,
    /// The model updated to every identified step so far, and its flutter speed (fourth
    /// estimate); None without a model to update or before two identified steps.
    #[serde(default)]
    pub model_update: Option<ModelUpdate>,
    /// Why there is no update.
    #[serde(default)]
    pub model_update_error: Option<String>,
    /// The decision on the next step.
    pub decision: Decision,
}

impl StepReport {
    /// The step as a point of the margin fit (None when it was not identified). The σ is
    /// floored at 1e-6 of F so that one exact step cannot take all the weight.
    pub fn margin_point(&self) -> Option<MarginPoint> {
        let (f, sf) = (self.flutter_margin?, self.flutter_margin_sigma?);
        Some(MarginPoint {
            dynamic_pressure_pa: self.dynamic_pressure_pa,
            margin: f,
            margin_sigma: sf.max(f.abs() * 1e-6),
        })
    }
}

/// One step's record identified: the pair with its margin, and any extra mode.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifiedStep {
    /// The pair, by frequency.
    pub modes: Vec<StepMode>,
    /// Further resolved modes, by frequency.
    pub extra_modes: Vec<StepMode>,
    /// Why a fit with one more mode was not kept.
    pub extra_mode_rejected: Option<String>,
    /// Zimmerman–Weissenburger F of the pair (1/s⁴).
    pub flutter_margin: f64,
    /// σ of F (1/s⁴).
    pub flutter_margin_sigma: f64,
}

/// Identifies the band of one step's record (`input` the gust angle in rad, `outputs` the
/// flap accelerometers, at 256 Hz) and the pair's flutter margin: the live campaign and the
/// offline `gustrig clearance` share it so that both read a session the same way.
/// `pair_only` skips the search for a further mode.
pub fn identify_record(
    input: &[f64],
    outputs: &[&[f64]],
    options: &IdOptions,
    pair_only: bool,
) -> Result<IdentifiedStep, String> {
    let band = if pair_only {
        identify(input, outputs, 256.0, options)
            .map(|id| BandModes::pair_only(id, "only the pair was asked for".into()))
    } else {
        identify_band(input, outputs, 256.0, options)
    }
    .map_err(|e| e.to_string())?;
    let m = flutter_margin(&band.identification, band.pair[0], band.pair[1])
        .map_err(|e| e.to_string())?;
    Ok(IdentifiedStep {
        modes: band.pair_modes().into_iter().map(StepMode::from).collect(),
        extra_modes: band.extra_modes().map(StepMode::from).collect(),
        extra_mode_rejected: band.extra_rejected.clone(),
        flutter_margin: m.margin,
        flutter_margin_sigma: m.margin_sigma,
    })
}

/// Gust input, flap accelerations and airspeed of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSample {
    /// Gust angle of attack, the known input (rad).
    pub gust_angle_rad: f64,
    /// Mid-span, tip and slender-body flap accelerations (m/s²).
    pub accel_mps2: [f64; 3],
    /// Measured airspeed (m/s).
    pub airspeed_mps: f64,
}

/// The clearance's memory: the current step's samples and every step's report.
#[derive(Debug, Clone)]
pub struct Campaign {
    opts: CampaignOptions,
    samples: Vec<StepSample>,
    reports: Vec<StepReport>,
}

impl Campaign {
    /// A clearance with no step yet.
    pub fn new(opts: CampaignOptions) -> Self {
        Self {
            opts,
            samples: Vec::new(),
            reports: Vec::new(),
        }
    }

    /// What it was built with.
    pub fn options(&self) -> &CampaignOptions {
        &self.opts
    }

    /// Every finished step's line, in order.
    pub fn reports(&self) -> &[StepReport] {
        &self.reports
    }

    /// A step's record starts (again, after a re-arm): earlier samples are not of it.
    pub fn start_record(&mut self) {
        self.samples.clear();
    }

    /// One recorded tick of the current step.
    pub fn push(&mut self, s: StepSample) {
        self.samples.push(s);
    }

    /// The current step's record is complete: identify it, refit, decide.
    pub fn finish_step(&mut self, step: u32) -> &StepReport {
        self.finish_step_with(step, &[])
    }

    /// As [`Campaign::finish_step`], with candidate aeroelastic models to update to the
    /// measured modes (the fourth estimate).
    pub fn finish_step_with(&mut self, step: u32, models: &[&dyn ModalModel]) -> &StepReport {
        let report = self.analyse(step, models);
        self.samples.clear();
        // A step recorded again (after a re-arm) replaces its earlier line.
        self.reports.retain(|r| r.step != step);
        self.reports.push(report);
        self.reports.last().expect("just pushed")
    }

    fn analyse(&self, step: u32, models: &[&dyn ModalModel]) -> StepReport {
        let o = &self.opts;
        let n = self.samples.len();
        let u = if n == 0 {
            0.0
        } else {
            self.samples.iter().map(|s| s.airspeed_mps).sum::<f64>() / n as f64
        };
        let q = 0.5 * o.air_density_kg_per_m3 * u * u;
        let period = o.period_samples.max(1);
        let sweeps = n / period;
        let mut report = StepReport {
            step,
            airspeed_mps: u,
            dynamic_pressure_pa: q,
            sweeps_used: sweeps,
            modes: Vec::new(),
            extra_modes: Vec::new(),
            extra_mode_rejected: None,
            flutter_margin: None,
            flutter_margin_sigma: None,
            identification_error: None,
            predicted_flutter_speed_mps: None,
            predicted_flutter_speed_lower_mps: None,
            no_prediction_reason: None,
            damping_trend_flutter_speed_mps: None,
            damping_trend_warning: None,
            model_flutter_speed_mps: o.model_flutter_speed_mps,
            model_update: None,
            model_update_error: None,
            decision: Decision {
                action: Action::Stop,
                next_airspeed_mps: None,
                stop: Some(StopKind::NoIdentification),
                speed_limit_mps: None,
                reason: String::new(),
            },
        };
        match self.identify_step(sweeps * period) {
            Ok(id) => {
                report.modes = id.modes;
                report.extra_modes = id.extra_modes;
                report.extra_mode_rejected = id.extra_mode_rejected;
                report.flutter_margin = Some(id.flutter_margin);
                report.flutter_margin_sigma = Some(id.flutter_margin_sigma);
            }
            Err(e) => {
                report.decision.reason = format!(
                    "step {step} at {u:.2} m/s could not be identified ({e}); without a measured \
                     margin no further step is cleared"
                );
                report.identification_error = Some(e);
                return report;
            }
        }
        self.estimates(&mut report);
        if !models.is_empty() {
            self.update(&mut report, models);
        }
        report.decision = self.decide(&report);
        report
    }

    fn identify_step(&self, n: usize) -> Result<IdentifiedStep, String> {
        let o = &self.opts;
        if n < 2 * o.period_samples.max(1) {
            return Err(format!(
                "{} samples, fewer than two sweep periods of {}",
                self.samples.len(),
                o.period_samples
            ));
        }
        let rec = &self.samples[..n];
        let input: Vec<f64> = rec.iter().map(|s| s.gust_angle_rad).collect();
        let outputs: Vec<Vec<f64>> = (0..3)
            .map(|c| rec.iter().map(|s| s.accel_mps2[c]).collect())
            .collect();
        let refs: Vec<&[f64]> = outputs.iter().map(Vec::as_slice).collect();
        let id_opts = IdOptions {
            band_low_hz: o.band_low_hz,
            band_high_hz: o.band_high_hz,
            ..IdOptions::periodic(o.period_samples)
        };
        identify_record(&input, &refs, &id_opts, false)
    }

    /// The margin fit and the damping trend over the identified steps so far, this one last.
    fn estimates(&self, report: &mut StepReport) {
        let o = &self.opts;
        let this = report.clone();
        let steps: Vec<&StepReport> = self
            .so_far(&this)
            .filter(|r| r.flutter_margin.is_some())
            .collect();
        let points: Vec<MarginPoint> = steps.iter().filter_map(|r| r.margin_point()).collect();
        if points.len() < 2 {
            report.no_prediction_reason =
                Some("one step: a margin trend needs at least two".into());
        } else {
            match fit_margin(&points, o.air_density_kg_per_m3) {
                Ok(fit) => {
                    report.predicted_flutter_speed_mps = fit.predicted_flutter_speed_mps;
                    report.predicted_flutter_speed_lower_mps =
                        fit.predicted_flutter_speed_lower_mps;
                    report.no_prediction_reason = fit.no_prediction_reason;
                }
                Err(e) => report.no_prediction_reason = Some(format!("margin fit failed: {e}")),
            }
        }
        // The less damped mode of the pair at this step, followed back over the steps by index
        // (the identification orders the pair by frequency).
        let weak = (0..report.modes.len())
            .min_by(|&i, &j| {
                report.modes[i]
                    .damping_ratio
                    .total_cmp(&report.modes[j].damping_ratio)
            })
            .unwrap_or(0);
        let trend_points: Vec<DampingPoint> = steps
            .iter()
            .filter_map(|r| {
                r.modes.get(weak).map(|m| DampingPoint {
                    airspeed_mps: r.airspeed_mps,
                    damping_ratio: m.damping_ratio,
                    damping_ratio_sigma: m.damping_ratio_sigma.max(1e-6),
                })
            })
            .collect();
        if trend_points.len() >= 2
            && let Ok(t) = damping_trend(&trend_points, &TrendOptions::default())
        {
            report.damping_trend_flutter_speed_mps = t
                .quadratic
                .as_ref()
                .and_then(|q| q.zero_damping_speed_mps)
                .or(t.linear.zero_damping_speed_mps);
            report.damping_trend_warning = t.hump_warning;
        }
    }

    /// Every earlier step's line (a re-recorded step's old line left out), then `this`.
    fn so_far<'a>(&'a self, this: &'a StepReport) -> impl Iterator<Item = &'a StepReport> {
        self.reports
            .iter()
            .filter(move |r| r.step != this.step)
            .chain(std::iter::once(this))
    }

    fn update_options(&self) -> UpdateOptions {
        UpdateOptions::tripping_at(self.opts.min_damping_ratio)
    }

    /// The model updated to the identified steps so far, this one last.
    fn update(&self, report: &mut StepReport, models: &[&dyn ModalModel]) {
        let steps: Vec<UpdateStep<'_>> = self
            .so_far(report)
            .filter(|r| !r.modes.is_empty())
            .map(|r| UpdateStep {
                airspeed_mps: r.airspeed_mps,
                modes: &r.modes,
                extra_modes: &r.extra_modes,
            })
            .collect();
        // The last update's fits start this one.
        let previous = self
            .reports
            .iter()
            .rev()
            .find(|r| r.step != report.step && r.model_update.is_some())
            .and_then(|r| r.model_update.as_ref())
            .map(|u| u.candidates.as_slice())
            .unwrap_or(&[]);
        let (update, why_not) = update_or_reason(models, &steps, &self.update_options(), previous);
        report.model_update = update;
        report.model_update_error = why_not;
    }

    fn decide(&self, r: &StepReport) -> Decision {
        let o = &self.opts;
        let decision = |action, next, stop, limit, reason| Decision {
            action,
            next_airspeed_mps: next,
            stop,
            speed_limit_mps: limit,
            reason,
        };
        if let Some((i, m)) = r
            .modes
            .iter()
            .chain(&r.extra_modes)
            .enumerate()
            .find(|(_, m)| m.damping_ratio < o.min_damping_ratio)
        {
            return decision(
                Action::Trip,
                None,
                None,
                None,
                format!(
                    "mode {} at {:.2} Hz: measured damping ratio {:.4} (σ {:.4}) is below \
                     safety.min_damping_ratio = {}",
                    i + 1,
                    m.frequency_hz,
                    m.damping_ratio,
                    m.damping_ratio_sigma,
                    o.min_damping_ratio
                ),
            );
        }
        // The bound is the updated model's lower bound where the update explains the measured
        // modes (χ² per degree of freedom, with the residuals' model-error floors, at most
        // `max_chi2_per_dof`; 0.03-1.0 on the virtual rig): it follows the hump of the
        // torsion-like mode that the data-based fits extrapolate too early (EXPERIMENTS.md:
        // within 4 % against 5-16 % low). Otherwise the lower of the two data-based estimates:
        // the margin fit's lower confidence bound and the damping trend's zero crossing.
        let data_bound = match (
            r.predicted_flutter_speed_lower_mps,
            r.damping_trend_flutter_speed_mps,
        ) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        // The same model also says where the damping reaches safety.min_damping_ratio: a step
        // there would trip, so it bounds the clearance too. That level is itself the margin
        // to flutter, so the step may reach its lower bound: the clearance factor is for the
        // flutter estimate only (on both, the two margins compounded and stopped the softest
        // wing at 79 % of its flutter speed, EXPERIMENTS.md). `shrink_step` divides its bound
        // by the factor, so the trip bound enters multiplied by it.
        let margin = o.rule.clearance_margin;
        let bound = r
            .model_update
            .as_ref()
            .filter(|u| u.chi2_per_dof <= self.update_options().max_chi2_per_dof)
            .and_then(|u| {
                let trip = u
                    .trip_damping_speed_lower_mps
                    .or(u.trip_damping_speed_mps)
                    .map(|t| t * margin);
                match (u.flutter_speed_lower_mps, trip) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                }
            })
            .or(data_bound);
        // A fit that stops crossing zero after an earlier one did (a quadratic flipping its
        // curvature on one more point) is not evidence of safety: only the minimum step.
        let crossed_before = self
            .reports
            .iter()
            .any(|p| p.step != r.step && p.decision.speed_limit_mps.is_some());
        let rule = if bound.is_none() && crossed_before {
            StepRule {
                nominal_step_mps: o.rule.min_step_mps,
                ..o.rule
            }
        } else {
            o.rule
        };
        let current = r.airspeed_mps;
        let limit = bound.map(|b| b / margin);
        if current >= o.max_airspeed_mps - 0.5 * o.rule.min_step_mps {
            return decision(
                Action::Stop,
                None,
                Some(StopKind::MaxAirspeed),
                limit,
                format!(
                    "the schedule's ceiling {:.2} m/s is cleared at {current:.2} m/s",
                    o.max_airspeed_mps
                ),
            );
        }
        let p = shrink_step(current, bound, &rule);
        if p.hold {
            return decision(
                Action::Stop,
                None,
                Some(StopKind::MarginRule),
                limit,
                p.reason,
            );
        }
        let next = p.next_airspeed_mps.min(o.max_airspeed_mps);
        if let (Some(measured), Some(model)) =
            (r.predicted_flutter_speed_mps, o.model_flutter_speed_mps)
        {
            let ratio = measured.max(model) / measured.min(model).max(1e-9);
            if ratio > o.disagreement_factor {
                return decision(
                    Action::Ask,
                    Some(next),
                    None,
                    limit,
                    format!(
                        "measured flutter speed {measured:.2} m/s and the model's {model:.2} m/s \
                         differ by {ratio:.2}x (> safety.clearance_disagreement_factor = {}); \
                         the next step would be {next:.2} m/s",
                        o.disagreement_factor
                    ),
                );
            }
        }
        decision(Action::Step, Some(next), None, limit, p.reason)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> CampaignOptions {
        CampaignOptions {
            air_density_kg_per_m3: 1.2,
            band_low_hz: 18.0,
            band_high_hz: 36.0,
            period_samples: 1024,
            rule: StepRule::default(),
            max_airspeed_mps: 40.0,
            min_damping_ratio: 0.005,
            disagreement_factor: 1.3,
            model_flutter_speed_mps: Some(39.0),
        }
    }

    fn report(u: f64, lower: Option<f64>, zeta: f64) -> StepReport {
        StepReport {
            step: 0,
            airspeed_mps: u,
            dynamic_pressure_pa: 0.6 * u * u,
            sweeps_used: 4,
            modes: vec![StepMode {
                frequency_hz: 25.0,
                frequency_sigma_hz: 0.01,
                damping_ratio: zeta,
                damping_ratio_sigma: 1e-4,
            }],
            extra_modes: Vec::new(),
            extra_mode_rejected: None,
            flutter_margin: Some(1.0),
            flutter_margin_sigma: Some(0.1),
            identification_error: None,
            predicted_flutter_speed_mps: lower.map(|l| l + 1.0),
            predicted_flutter_speed_lower_mps: lower,
            no_prediction_reason: None,
            damping_trend_flutter_speed_mps: None,
            damping_trend_warning: None,
            model_flutter_speed_mps: Some(39.0),
            model_update: None,
            model_update_error: None,
            decision: Decision {
                action: Action::Stop,
                next_airspeed_mps: None,
                stop: None,
                speed_limit_mps: None,
                reason: String::new(),
            },
        }
    }

    #[test]
    fn decisions_follow_the_rules() {
        let c = Campaign::new(opts());
        // Far from the bound: nominal step.
        let d = c.decide(&report(20.0, Some(40.0), 0.02));
        assert_eq!(d.action, Action::Step);
        assert_eq!(d.next_airspeed_mps, Some(23.0));
        // Limit 40/1.15 = 34.8: from 34.5 less than the minimum step is left.
        let d = c.decide(&report(34.5, Some(40.0), 0.02));
        assert_eq!(
            (d.action, d.stop),
            (Action::Stop, Some(StopKind::MarginRule))
        );
        // Low damping trips whatever the bound.
        assert_eq!(c.decide(&report(20.0, None, 0.001)).action, Action::Trip);
        // So does a further mode's.
        let mut r = report(20.0, Some(40.0), 0.02);
        r.extra_modes = vec![StepMode {
            damping_ratio: 0.004,
            ..r.modes[0].clone()
        }];
        assert_eq!(c.decide(&r).action, Action::Trip);
        // The ceiling ends the clearance.
        let d = c.decide(&report(39.9, None, 0.02));
        assert_eq!(d.stop, Some(StopKind::MaxAirspeed));
        // The next step never passes the ceiling.
        let d = c.decide(&report(38.0, None, 0.02));
        assert_eq!(d.next_airspeed_mps, Some(40.0));
        // Measured 26 m/s against the model's 39: ask the operator.
        let d = c.decide(&report(20.0, Some(25.0), 0.02));
        assert_eq!(d.action, Action::Ask);
    }

    #[test]
    fn the_clearance_factor_is_on_the_flutter_bound_and_not_on_the_trip_bound() {
        let c = Campaign::new(opts());
        let update = |flutter_lower: f64, trip_lower: f64| ModelUpdate {
            model: "m".into(),
            candidates: Vec::new(),
            scales: Vec::new(),
            chi2_per_dof: 1.0,
            chi2_per_dof_initial: 3.0,
            flutter_speed_mps: Some(flutter_lower + 1.0),
            flutter_speed_sigma_mps: Some(0.5),
            flutter_speed_lower_mps: Some(flutter_lower),
            trip_damping_speed_mps: Some(trip_lower + 0.5),
            trip_damping_speed_lower_mps: Some(trip_lower),
            evaluations: 1,
        };
        // Flutter bound 40 / 1.15 = 34.8 binds before the trip bound at 36.
        let mut r = report(30.0, None, 0.02);
        r.model_update = Some(update(40.0, 36.0));
        let limit = c.decide(&r).speed_limit_mps.expect("limit");
        assert!((limit - 40.0 / 1.15).abs() < 1e-9, "{limit}");
        // Trip bound 33 binds as it is: the trip level is its own margin to flutter.
        r.model_update = Some(update(40.0, 33.0));
        let d = c.decide(&r);
        assert!(
            (d.speed_limit_mps.expect("limit") - 33.0).abs() < 1e-9,
            "{d:?}"
        );
        assert_eq!(d.next_airspeed_mps, Some(31.5));
        // An update that does not explain the data gives way to the data's bound.
        let mut bad = update(40.0, 33.0);
        bad.chi2_per_dof = 100.0;
        r.model_update = Some(bad);
        r.predicted_flutter_speed_lower_mps = Some(46.0);
        let limit = c.decide(&r).speed_limit_mps.expect("limit");
        assert!((limit - 40.0).abs() < 1e-9, "{limit}");
    }

    #[test]
    fn a_short_record_is_not_identified_and_stops() {
        let mut c = Campaign::new(opts());
        c.start_record();
        for _ in 0..1500 {
            c.push(StepSample {
                gust_angle_rad: 0.0,
                accel_mps2: [0.0; 3],
                airspeed_mps: 20.0,
            });
        }
        let r = c.finish_step(0).clone();
        assert_eq!(r.decision.stop, Some(StopKind::NoIdentification));
        assert!(r.identification_error.is_some());
        assert!((r.airspeed_mps - 20.0).abs() < 1e-12);
    }
}
