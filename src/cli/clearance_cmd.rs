//! `gustrig clearance SESSION.mcap [--json]`: flutter clearance from a session's sweep
//! points, one airspeed step each. Per step, the flutter pair's frequency and damping are
//! identified from the known gust input (the gust angle reconstructed from the cylinder
//! angle, logged with each prediction) and the flap accelerometers; the Zimmerman–
//! Weissenburger margin of the pair is fitted over dynamic pressure and extrapolated to zero
//! (the primary estimate, with its lower bound), the damping trend is extrapolated (second),
//! and the model's flutter speed at the session's support and θ0 is the third.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::anyhow;
use clap::Args;
use gustrig_clearance::{
    DampingPoint, IdOptions, MarginPoint, ModalModel, ModelUpdate, StepMode, StepReport,
    TrendOptions, UpdateOptions, UpdateStep, damping_trend, fit_margin, identify_record,
    update_or_reason,
};
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::TestPlan;
use gustrig_control::plan::Excitation;
use gustrig_session::clearance_live::candidates;
use gustrig_telemetry::Topic;
use serde::Serialize;
use serde_json::Value;

use crate::exit::{CmdResult, Failure, bad_input, runtime};

#[derive(Debug, Args)]
pub struct ClearanceArgs {
    /// Session log with sweep points at increasing airspeeds.
    pub session: PathBuf,
    /// Band that holds the flutter pair, Hz.
    #[arg(long, default_value_t = 18.0)]
    pub band_low_hz: f64,
    #[arg(long, default_value_t = 36.0)]
    pub band_high_hz: f64,
    /// Fit the flutter margin over the last N steps only (0: all): F(q) is a quadratic only
    /// for binary flutter, and near flutter the last steps say most about where it crosses.
    #[arg(long, default_value_t = 0)]
    pub last_steps: usize,
    /// Use only the steps at or below this airspeed, m/s (offline analysis of sweep points):
    /// what the estimate would have been with data up to there.
    #[arg(long)]
    pub up_to_mps: Option<f64>,
    /// Use the truth plant's parameters for the model estimate (virtual-rig sessions).
    #[arg(long)]
    pub truth: bool,
    /// Identify the flutter pair only: no search for a further mode in the band (a support
    /// mode), as the analysis was before it could tell one.
    #[arg(long)]
    pub pair_only: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct StepOut {
    label: String,
    airspeed_mps: f64,
    dynamic_pressure_pa: f64,
    sweeps_used: usize,
    modes: Vec<StepMode>,
    /// Further modes resolved in the band besides the pair.
    extra_modes: Vec<StepMode>,
    extra_mode_rejected: Option<String>,
    flutter_margin: Option<f64>,
    flutter_margin_sigma: Option<f64>,
    /// The live clearance's decision after this step (sessions of a clearance point).
    decision: Option<gustrig_clearance::Decision>,
}

#[derive(Debug, Serialize)]
struct ClearanceOut {
    steps: Vec<StepOut>,
    predicted_flutter_speed_mps: Option<f64>,
    predicted_flutter_speed_lower_mps: Option<f64>,
    no_prediction_reason: Option<String>,
    damping_trend_flutter_speed_mps: Option<f64>,
    damping_trend_warning: Option<String>,
    model_flutter_speed_mps: Option<f64>,
    model: &'static str,
    /// The predictor's model updated to the measured modes (fourth estimate).
    model_update: Option<ModelUpdate>,
    model_update_error: Option<String>,
    max_airspeed_mps: f64,
    stop_reason: String,
    /// "live": the steps the run decided on (`/clearance/step`); "offline": sweep points
    /// analysed afterwards.
    source: &'static str,
}

/// What a sweep step needs of each recorded tick.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    airspeed_mps: f64,
    accel_mps2: [f64; 3],
    gust_rad: Option<f64>,
}

pub fn run(a: ClearanceArgs) -> CmdResult {
    let name = a.session.display().to_string();
    for (flag, v) in [
        ("--band-low-hz", a.band_low_hz),
        ("--band-high-hz", a.band_high_hz),
    ] {
        if !(v.is_finite() && v > 0.0 && v < 128.0) {
            return Err(bad_input(anyhow!(
                "{flag} {v}: expected a frequency in (0, 128) Hz"
            )));
        }
    }
    if let Some(u) = a.up_to_mps
        && !(u.is_finite() && u > 0.0)
    {
        return Err(bad_input(anyhow!(
            "--up-to-mps {u}: expected a positive airspeed in m/s"
        )));
    }
    if a.band_low_hz >= a.band_high_hz {
        return Err(bad_input(anyhow!(
            "--band-low-hz {} must be below --band-high-hz {}",
            a.band_low_hz,
            a.band_high_hz
        )));
    }
    let s = gustrig_session::read_session(&a.session).map_err(bad_input)?;
    let rig = crate::replay::attached(&s, &name, "rig.toml", RigConfig::from_toml_str)?;
    let plan = crate::run::plan_for_rig(
        crate::replay::attached(&s, &name, "plan.toml", TestPlan::from_toml_str)?,
        &rig,
    );
    if !s.topic(Topic::ClearanceStep.name()).is_empty() {
        let out = live_clearance(&a, &s, &name, &rig, &plan)?;
        if a.json {
            println!("{}", serde_json::to_string_pretty(&out).map_err(runtime)?);
        } else {
            print!("{}", table(&out));
        }
        return Ok(());
    }
    let mut by_segment: BTreeMap<u32, BTreeMap<u64, Sample>> = BTreeMap::new();
    let mut last_trip: Option<String> = None;
    for (t, d) in s.topic("/controller/tick") {
        let v: Value = serde_json::from_slice(d)
            .map_err(|e| bad_input(anyhow!("{name}: /controller/tick at {t} ns: {e}")))?;
        if let Some(trip) = v.get("trip").filter(|x| !x.is_null()) {
            last_trip = Some(trip.to_string());
        }
        if v["recording"] != Value::Bool(true) {
            continue;
        }
        let (Some(tick), Some(seg)) = (v["tick"].as_u64(), v["segment"].as_u64()) else {
            return Err(bad_input(anyhow!(
                "{name}: /controller/tick at {t} ns: expected numeric tick and segment"
            )));
        };
        let val = |i: usize| v["values"][i].as_f64().unwrap_or(f64::NAN);
        by_segment.entry(seg as u32).or_default().insert(
            tick,
            Sample {
                airspeed_mps: v["airspeed_mps"].as_f64().unwrap_or(f64::NAN),
                // Mid-span, tip and slender-body flap accelerometers: the flutter pair is a
                // flap-torsion coupling, which the lag accelerometer barely sees.
                accel_mps2: [val(1), val(2), val(4)],
                gust_rad: None,
            },
        );
    }
    for (t, d) in s.topic("/predictor/prediction") {
        let v: Value = serde_json::from_slice(d)
            .map_err(|e| bad_input(anyhow!("{name}: /predictor/prediction at {t} ns: {e}")))?;
        if let (Some(tick), Some(g)) = (v["tick"].as_u64(), v["gust_angle_rad"].as_f64()) {
            for ticks in by_segment.values_mut() {
                if let Some(sm) = ticks.get_mut(&tick) {
                    sm.gust_rad = Some(g);
                    break;
                }
            }
        }
    }
    let rho = rig.aero.air_density_kg_per_m3;
    let mut steps = Vec::new();
    let mut first_sweep = None;
    for (i, seg) in plan.segments.iter().enumerate() {
        let Excitation::Sweep { period_s, .. } = seg.excitation else {
            continue;
        };
        first_sweep.get_or_insert(seg);
        let Some(samples) = by_segment.get(&(i as u32)) else {
            continue;
        };
        let period = (period_s * 256.0).round() as usize;
        // The first period carries the transient of the speed change and the sweep's start.
        let usable: Vec<&Sample> = samples.values().skip(period).collect();
        let sweeps = usable.len() / period.max(1);
        if sweeps < 2 {
            continue;
        }
        let n = sweeps * period;
        let input: Vec<f64> = usable[..n]
            .iter()
            .map(|x| x.gust_rad.unwrap_or(0.0))
            .collect();
        if usable[..n].iter().any(|x| x.gust_rad.is_none()) {
            return Err(bad_input(anyhow!(
                "{name}: {}: some recorded ticks have no logged prediction (gust angle); \
                 the step cannot be identified",
                seg.label
            )));
        }
        let outputs: Vec<Vec<f64>> = (0..3)
            .map(|c| usable[..n].iter().map(|x| x.accel_mps2[c]).collect())
            .collect();
        let out_refs: Vec<&[f64]> = outputs.iter().map(Vec::as_slice).collect();
        let opts = IdOptions {
            band_low_hz: a.band_low_hz,
            band_high_hz: a.band_high_hz,
            ..IdOptions::periodic(period)
        };
        let id = identify_record(&input, &out_refs, &opts, a.pair_only)
            .map_err(|e| runtime(anyhow!("{name}: {}: identification: {e}", seg.label)))?;
        let u = usable[..n].iter().map(|x| x.airspeed_mps).sum::<f64>() / n as f64;
        steps.push(StepOut {
            label: seg.label.clone(),
            airspeed_mps: u,
            dynamic_pressure_pa: 0.5 * rho * u * u,
            sweeps_used: sweeps,
            modes: id.modes,
            extra_modes: id.extra_modes,
            extra_mode_rejected: id.extra_mode_rejected,
            flutter_margin: Some(id.flutter_margin),
            flutter_margin_sigma: Some(id.flutter_margin_sigma),
            decision: None,
        });
    }
    if let Some(limit) = a.up_to_mps {
        steps.retain(|s| s.airspeed_mps <= limit);
    }
    if steps.is_empty() {
        return Err(bad_input(anyhow!(
            "{name}: no sweep point with at least 3 recorded sweep periods: a clearance step \
             needs one (e.g. rig-config/plans/flutter-clearance.toml)"
        )));
    }
    let out = estimates(&a, &rig, first_sweep, steps, last_trip)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out).map_err(runtime)?);
    } else {
        print!("{}", table(&out));
    }
    Ok(())
}

fn estimates(
    a: &ClearanceArgs,
    rig: &RigConfig,
    first_sweep: Option<&gustrig_control::plan::Segment>,
    steps: Vec<StepOut>,
    last_trip: Option<String>,
) -> Result<ClearanceOut, Failure> {
    let rho = rig.aero.air_density_kg_per_m3;
    let skip = if a.last_steps == 0 {
        0
    } else {
        steps.len().saturating_sub(a.last_steps)
    };
    let points: Vec<MarginPoint> = steps[skip..]
        .iter()
        .filter_map(|s| {
            let (f, sf) = (s.flutter_margin?, s.flutter_margin_sigma?);
            Some(MarginPoint {
                dynamic_pressure_pa: s.dynamic_pressure_pa,
                margin: f,
                margin_sigma: sf.max(f.abs() * 1e-6),
            })
        })
        .collect();
    let fit = if points.len() >= 2 {
        Some(fit_margin(&points, rho).map_err(runtime)?)
    } else {
        None
    };
    // The damping trend of the pair's less damped mode at the last step.
    let weak = steps
        .last()
        .and_then(|s| {
            (0..s.modes.len()).min_by(|&i, &j| {
                s.modes[i]
                    .damping_ratio
                    .total_cmp(&s.modes[j].damping_ratio)
            })
        })
        .unwrap_or(0);
    let trend_points: Vec<DampingPoint> = steps
        .iter()
        .filter_map(|s| s.modes.get(weak))
        .zip(&steps)
        .map(|(m, s)| DampingPoint {
            airspeed_mps: s.airspeed_mps,
            damping_ratio: m.damping_ratio,
            damping_ratio_sigma: m.damping_ratio_sigma.max(1e-6),
        })
        .collect();
    let trend = (trend_points.len() >= 2)
        .then(|| damping_trend(&trend_points, &TrendOptions::default()).ok())
        .flatten();
    let sel = first_sweep
        .and_then(|s| s.support.clone())
        .map(SupportSelect::Named)
        .unwrap_or(SupportSelect::Default);
    let theta0 = first_sweep.map_or(0.0, |s| s.theta0_deg);
    let model = model_flutter_speed(rig, &sel, theta0, a.truth)?;
    let max_u = steps.iter().map(|s| s.airspeed_mps).fold(0.0, f64::max);
    let (model_update, model_update_error) = updated_model(a, rig, &sel, theta0, &steps[skip..])?;
    Ok(ClearanceOut {
        predicted_flutter_speed_mps: fit.as_ref().and_then(|f| f.predicted_flutter_speed_mps),
        predicted_flutter_speed_lower_mps: fit
            .as_ref()
            .and_then(|f| f.predicted_flutter_speed_lower_mps),
        no_prediction_reason: match &fit {
            None => Some("one step: a margin trend needs at least two".into()),
            Some(f) => f.no_prediction_reason.clone(),
        },
        damping_trend_flutter_speed_mps: trend.as_ref().and_then(|t| {
            t.quadratic
                .as_ref()
                .and_then(|q| q.zero_damping_speed_mps)
                .or(t.linear.zero_damping_speed_mps)
        }),
        damping_trend_warning: trend.as_ref().and_then(|t| t.hump_warning.clone()),
        model_flutter_speed_mps: model,
        model: if a.truth { "truth" } else { "predictor" },
        model_update,
        model_update_error,
        max_airspeed_mps: max_u,
        stop_reason: last_trip
            .map(|t| format!("session ended on a trip: {t}"))
            .unwrap_or_else(|| "session ended with the plan's last step".into()),
        steps,
        source: "offline",
    })
}

/// The predictor's model (never the truth's: updating it is the point) fitted to the steps'
/// modes, as the live clearance does after each step.
fn updated_model(
    a: &ClearanceArgs,
    rig: &RigConfig,
    sel: &SupportSelect,
    theta0_deg: f64,
    steps: &[StepOut],
) -> Result<(Option<ModelUpdate>, Option<String>), Failure> {
    let update_steps: Vec<UpdateStep<'_>> = steps
        .iter()
        .filter(|s| !s.modes.is_empty())
        .map(|s| UpdateStep {
            airspeed_mps: s.airspeed_mps,
            modes: &s.modes,
            extra_modes: &s.extra_modes,
        })
        .collect();
    let models = candidates(
        rig,
        sel,
        rig.model_params(sel).map_err(bad_input)?,
        theta0_deg,
        (a.band_low_hz, a.band_high_hz),
    )
    .map_err(bad_input)?;
    let models: Vec<&dyn ModalModel> = models.iter().map(|m| m as &dyn ModalModel).collect();
    let opts = UpdateOptions::tripping_at(rig.safety.min_damping_ratio);
    Ok(update_or_reason(&models, &update_steps, &opts, &[]))
}

/// The flutter speed of the predictor's model (or, `truth`, of the virtual rig's truth plant)
/// at a support and root pitch.
fn model_flutter_speed(
    rig: &RigConfig,
    sel: &SupportSelect,
    theta0_deg: f64,
    truth: bool,
) -> Result<Option<f64>, Failure> {
    let params = if truth {
        rig.truth_params(sel)
    } else {
        rig.model_params(sel)
    }
    .map_err(bad_input)?;
    let model = gustrig_model::flutter_sweep(
        &params,
        theta0_deg.to_radians(),
        5.0,
        rig.tunnel.max_airspeed_mps,
        1.0,
    )
    .map_err(crate::exit::model_error)?;
    Ok(model.flutter_speed_mps)
}

/// A session of a clearance point: the steps as the run identified and decided them.
fn live_clearance(
    a: &ClearanceArgs,
    s: &gustrig_telemetry::SessionMessages,
    name: &str,
    rig: &RigConfig,
    plan: &TestPlan,
) -> Result<ClearanceOut, Failure> {
    let mut steps = Vec::new();
    let mut last: Option<StepReport> = None;
    let mut segment = 0u32;
    for (t, d) in s.topic(Topic::ClearanceStep.name()) {
        let r: StepReport = serde_json::from_slice(d)
            .map_err(|e| bad_input(anyhow!("{name}: /clearance/step at {t} ns: {e}")))?;
        let v: Value = serde_json::from_slice(d)
            .map_err(|e| bad_input(anyhow!("{name}: /clearance/step at {t} ns: {e}")))?;
        segment = v["segment"].as_u64().unwrap_or(0) as u32;
        steps.push(StepOut {
            label: format!("clearance step {}", r.step),
            airspeed_mps: r.airspeed_mps,
            dynamic_pressure_pa: r.dynamic_pressure_pa,
            sweeps_used: r.sweeps_used,
            modes: r.modes.clone(),
            extra_modes: r.extra_modes.clone(),
            extra_mode_rejected: r.extra_mode_rejected.clone(),
            flutter_margin: r.flutter_margin,
            flutter_margin_sigma: r.flutter_margin_sigma,
            decision: Some(r.decision.clone()),
        });
        last = Some(r);
    }
    let last = last.ok_or_else(|| bad_input(anyhow!("{name}: no /clearance/step message")))?;
    // How it ended: a trip after the steps, else the last decision.
    let mut trip = None;
    for (_, d) in s.topic(Topic::Event.name()) {
        if let Ok(v) = serde_json::from_slice::<Value>(d)
            && v["event"] == "tripped"
        {
            trip = Some(v["text"].as_str().unwrap_or("").to_string());
        }
    }
    let seg = plan.segments.get(segment as usize);
    let sel = seg
        .and_then(|s| s.support.clone())
        .map(SupportSelect::Named)
        .unwrap_or(SupportSelect::Default);
    let model = if a.truth {
        model_flutter_speed(rig, &sel, seg.map_or(0.0, |s| s.theta0_deg), true)?
    } else {
        last.model_flutter_speed_mps
    };
    Ok(ClearanceOut {
        max_airspeed_mps: steps.iter().map(|s| s.airspeed_mps).fold(0.0, f64::max),
        predicted_flutter_speed_mps: last.predicted_flutter_speed_mps,
        predicted_flutter_speed_lower_mps: last.predicted_flutter_speed_lower_mps,
        no_prediction_reason: last.no_prediction_reason.clone(),
        damping_trend_flutter_speed_mps: last.damping_trend_flutter_speed_mps,
        damping_trend_warning: last.damping_trend_warning.clone(),
        model_flutter_speed_mps: model,
        model: if a.truth { "truth" } else { "predictor" },
        model_update: last.model_update.clone(),
        model_update_error: last.model_update_error.clone(),
        stop_reason: match trip {
            Some(t) => format!("session ended on a trip: {t}"),
            None => format!(
                "{} after step {}: {}",
                action_name(last.decision.action),
                last.step,
                last.decision.reason
            ),
        },
        steps,
        source: "live",
    })
}

fn table(o: &ClearanceOut) -> String {
    let mut s = String::from(
        "step                                   U m/s    q Pa  mode 1 f Hz  zeta (sigma)        mode 2 f Hz  zeta (sigma)        F (sigma) 1/s^4\n",
    );
    for st in &o.steps {
        let mode = |i: usize| {
            st.modes.get(i).map_or("-".to_string(), |m| {
                format!(
                    "{:>10.2}  {:.4} ({:.4})",
                    m.frequency_hz, m.damping_ratio, m.damping_ratio_sigma
                )
            })
        };
        s.push_str(&format!(
            "{:<36} {:>6.2} {:>7.1}  {:<30}  {:<30}  {:.4e} ({:.2e})\n",
            st.label.chars().take(36).collect::<String>(),
            st.airspeed_mps,
            st.dynamic_pressure_pa,
            mode(0),
            mode(1),
            st.flutter_margin.unwrap_or(f64::NAN),
            st.flutter_margin_sigma.unwrap_or(f64::NAN)
        ));
        for m in &st.extra_modes {
            s.push_str(&format!(
                "    further mode in the band: {:.2} Hz, zeta {:.4} ({:.4})\n",
                m.frequency_hz, m.damping_ratio, m.damping_ratio_sigma
            ));
        }
        if let Some(d) = &st.decision {
            s.push_str(&format!("    -> {}: {}\n", action_name(d.action), d.reason));
        }
    }
    let opt = |v: Option<f64>| v.map_or("none".to_string(), |v| format!("{v:.2} m/s"));
    s.push_str(&format!(
        "flutter margin fit: U_F = {}, lower bound {}{}\n",
        opt(o.predicted_flutter_speed_mps),
        opt(o.predicted_flutter_speed_lower_mps),
        o.no_prediction_reason
            .as_ref()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default()
    ));
    s.push_str(&format!(
        "damping trend: {}{}\n",
        opt(o.damping_trend_flutter_speed_mps),
        o.damping_trend_warning
            .as_ref()
            .map(|w| format!(" (warning: {w})"))
            .unwrap_or_default()
    ));
    match (&o.model_update, &o.model_update_error) {
        (Some(u), _) => {
            let scales: Vec<String> = u
                .scales
                .iter()
                .map(|k| format!("{} x{:.3} ({:.3})", k.name, k.scale, k.scale_sigma))
                .collect();
            s.push_str(&format!(
                "updated model ({}): U_F = {}, lower bound {}; {}; chi2/dof {:.2} (before {:.2})\n",
                u.model,
                opt(u.flutter_speed_mps),
                opt(u.flutter_speed_lower_mps),
                scales.join(", "),
                u.chi2_per_dof,
                u.chi2_per_dof_initial
            ));
        }
        (None, Some(e)) => s.push_str(&format!("updated model: none ({e})\n")),
        (None, None) => {}
    }
    s.push_str(&format!(
        "{} model: U_F = {}\nhighest step {:.2} m/s; {}\n",
        o.model,
        opt(o.model_flutter_speed_mps),
        o.max_airspeed_mps,
        o.stop_reason
    ));
    s
}

fn action_name(a: gustrig_clearance::Action) -> &'static str {
    match a {
        gustrig_clearance::Action::Step => "step",
        gustrig_clearance::Action::Ask => "ask the operator",
        gustrig_clearance::Action::Stop => "stop",
        gustrig_clearance::Action::Trip => "trip",
    }
}
