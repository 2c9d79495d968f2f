//! The live flutter clearance on the predictor side of the loop: collects each recorded
//! clearance step (the predictor's reconstructed gust angle as the known input, the flap
//! accelerometers as outputs), runs the identification, margin fit and step rule
//! ([`gustrig_clearance::Campaign`]) when the step's record ends, and turns the decision into
//! the verdict the control step takes. Both runners and the offline `gustrig clearance` use
//! it, so what a session logged is what replay and the offline table recompute.

use gustrig_clearance::{Action, Campaign, CampaignOptions, StepReport, StepRule, StepSample};
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::plan::ClearanceSpec;
use gustrig_control::{ClearanceStop, ClearanceVerdict, Event, TestPlan, TickRecord};

use crate::error::SessionError;
use crate::flutter_model::PredictorFlutterModel;

/// The outputs of the identification: mid-span, tip and slender-body flap accelerometers
/// (record channels 1, 2, 4). The flutter pair is a flap-torsion coupling, which the lag
/// accelerometer barely sees.
pub const OUTPUT_CHANNELS: [usize; 3] = [1, 2, 4];

/// One analysed step: its logged line and the verdict for the control step.
#[derive(Debug, Clone)]
pub struct StepOutcome {
    pub segment: u32,
    pub report: StepReport,
    pub verdict: ClearanceVerdict,
}

/// One `/clearance/step` message: a flutter-clearance step's report (the flutter pair
/// identified from the known gust input, the Zimmerman-Weissenburger margin, the four
/// flutter-speed estimates and the decision on the next step) with the tick its record ended
/// at and its plan segment. SI units; the margin F in 1/s^4.
#[derive(Debug, Clone, serde::Serialize, schemars::JsonSchema)]
pub struct ClearanceStepRecord<'a> {
    pub tick: u64,
    pub segment: u32,
    #[serde(flatten)]
    pub report: &'a StepReport,
}

impl StepOutcome {
    /// The `/clearance/step` message: the report with its tick and segment.
    pub fn json(&self, tick: u64) -> Result<Vec<u8>, serde_json::Error> {
        serde_json::to_vec(&ClearanceStepRecord {
            tick,
            segment: self.segment,
            report: &self.report,
        })
    }
}

/// Every clearance segment of a plan, each with its own campaign.
#[derive(Debug, Clone)]
pub struct LiveClearance {
    campaigns: Vec<(u32, Campaign, Vec<PredictorFlutterModel>)>,
}

impl LiveClearance {
    /// Campaigns for the plan's clearance points, with the rig's safety keys and the model's
    /// flutter speed at each point's support and root pitch (the third estimate).
    pub fn new(cfg: &RigConfig, plan: &TestPlan) -> Result<Self, SessionError> {
        let configs = plan.configurations();
        let mut campaigns = Vec::new();
        for (i, (seg, conf)) in plan.segments.iter().zip(&configs).enumerate() {
            let Some(spec) = seg.clearance else { continue };
            let sel = conf
                .0
                .clone()
                .map(SupportSelect::Named)
                .unwrap_or(SupportSelect::Default);
            let params = cfg.model_params(&sel)?;
            let model = gustrig_model::flutter_sweep(
                &params,
                conf.1.to_radians(),
                5.0,
                cfg.tunnel.max_airspeed_mps,
                1.0,
            )?;
            let updatable = candidates(
                cfg,
                &sel,
                params,
                conf.1,
                (spec.band_low_hz, spec.band_high_hz),
            )?;
            campaigns.push((
                i as u32,
                Campaign::new(options(cfg, &spec, model.flutter_speed_mps)),
                updatable,
            ));
        }
        Ok(Self { campaigns })
    }

    /// The plan has a clearance point.
    pub fn any(&self) -> bool {
        !self.campaigns.is_empty()
    }

    /// Every analysed step so far, by segment.
    pub fn reports(&self) -> impl Iterator<Item = (u32, &StepReport)> {
        self.campaigns
            .iter()
            .flat_map(|(s, c, _)| c.reports().iter().map(move |r| (*s, r)))
    }

    fn campaign(&mut self, segment: u32) -> Option<&mut Campaign> {
        self.campaigns
            .iter_mut()
            .find(|(s, _, _)| *s == segment)
            .map(|(_, c, _)| c)
    }

    /// One tick with its event and the predictor's gust angle (None: no prediction, which
    /// makes the step unidentifiable rather than silently shorter).
    pub fn on_tick(
        &mut self,
        rec: &TickRecord,
        event: Option<&Event>,
        gust_angle_rad: Option<f64>,
    ) -> Option<StepOutcome> {
        if let Some(Event::RecordStarted { segment }) = event
            && let Some(c) = self.campaign(*segment)
        {
            c.start_record();
        }
        if rec.recording
            && let Some(c) = self.campaign(rec.segment)
        {
            c.push(StepSample {
                gust_angle_rad: gust_angle_rad.unwrap_or(f64::NAN),
                accel_mps2: OUTPUT_CHANNELS.map(|ch| rec.values[ch]),
                airspeed_mps: rec.airspeed_mps,
            });
        }
        let Some(Event::ClearanceStepRecorded { segment, step, .. }) = event else {
            return None;
        };
        let (_, c, models) = self.campaigns.iter_mut().find(|(s, _, _)| s == segment)?;
        let models: Vec<&dyn gustrig_clearance::ModalModel> = models
            .iter()
            .map(|m| m as &dyn gustrig_clearance::ModalModel)
            .collect();
        let report = c.finish_step_with(*step, &models).clone();
        let verdict = verdict_of(&report);
        Some(StepOutcome {
            segment: *segment,
            report,
            verdict,
        })
    }
}

/// The models the clearance updates to its steps: the predictor's, and the same with the
/// support's bi-beam second mode; of those consistent with the measured modes, the one with
/// the lowest bound decides.
pub fn candidates(
    cfg: &RigConfig,
    sel: &SupportSelect,
    params: gustrig_model::ModelParams,
    theta0_deg: f64,
    spec_band_hz: (f64, f64),
) -> Result<Vec<PredictorFlutterModel>, SessionError> {
    let base = PredictorFlutterModel::new(
        params,
        theta0_deg.to_radians(),
        spec_band_hz,
        cfg.tunnel.max_airspeed_mps,
    );
    let with_second = base.with_support_second_mode(cfg.second_bibeam_mode(sel)?);
    Ok(vec![base, with_second])
}

fn options(
    cfg: &RigConfig,
    spec: &ClearanceSpec,
    model_flutter_speed_mps: Option<f64>,
) -> CampaignOptions {
    CampaignOptions {
        air_density_kg_per_m3: cfg.aero.air_density_kg_per_m3,
        band_low_hz: spec.band_low_hz,
        band_high_hz: spec.band_high_hz,
        period_samples: spec.period_ticks as usize,
        rule: StepRule {
            nominal_step_mps: spec.step_mps,
            min_step_mps: spec.min_step_mps,
            clearance_margin: cfg.safety.clearance_margin,
        },
        max_airspeed_mps: spec.max_airspeed_mps,
        min_damping_ratio: cfg.safety.min_damping_ratio,
        disagreement_factor: cfg.safety.clearance_disagreement_factor,
        model_flutter_speed_mps,
    }
}

/// The decision as the control step takes it.
pub fn verdict_of(r: &StepReport) -> ClearanceVerdict {
    let step = r.step;
    let next = r.decision.next_airspeed_mps.unwrap_or(f64::NAN);
    match r.decision.action {
        Action::Step => ClearanceVerdict::Step {
            step,
            next_airspeed_mps: next,
        },
        Action::Ask => ClearanceVerdict::Ask {
            step,
            next_airspeed_mps: next,
        },
        Action::Trip => ClearanceVerdict::Trip { step },
        Action::Stop => ClearanceVerdict::Stop {
            step,
            reason: match r.decision.stop {
                Some(gustrig_clearance::StopKind::MarginRule) => ClearanceStop::MarginRule,
                Some(gustrig_clearance::StopKind::MaxAirspeed) => ClearanceStop::MaxAirspeed,
                Some(gustrig_clearance::StopKind::NoIdentification) | None => {
                    ClearanceStop::NoIdentification
                }
            },
        },
    }
}

/// One line for the operator: the step, its pair, the four estimates and the decision.
pub fn summary(o: &StepOutcome) -> String {
    let r = &o.report;
    let mps = |v: Option<f64>| v.map_or("none".to_string(), |v| format!("{v:.2} m/s"));
    let modes: Vec<String> = r
        .modes
        .iter()
        .map(|m| {
            format!(
                "{:.2} Hz zeta {:.4} ({:.4})",
                m.frequency_hz, m.damping_ratio, m.damping_ratio_sigma
            )
        })
        .collect();
    format!(
        "CLEARANCE step {} at {:.2} m/s: {}; flutter speed {} (lower {}), damping trend {}, \
         model {}, updated model {} (lower {}); {:?}: {}",
        r.step,
        r.airspeed_mps,
        if modes.is_empty() {
            "not identified".to_string()
        } else {
            modes.join(", ")
        },
        mps(r.predicted_flutter_speed_mps),
        mps(r.predicted_flutter_speed_lower_mps),
        mps(r.damping_trend_flutter_speed_mps),
        mps(r.model_flutter_speed_mps),
        mps(r.model_update.as_ref().and_then(|u| u.flutter_speed_mps)),
        mps(r
            .model_update
            .as_ref()
            .and_then(|u| u.flutter_speed_lower_mps)),
        r.decision.action,
        r.decision.reason
    )
}
