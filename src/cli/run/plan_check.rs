//! A plan checked against the rig before anything moves: every gust frequency maps to a
//! drive speed with headroom under the overspeed limit, every airspeed is under the tunnel's
//! maximum and within the flutter rule at its point's support and root pitch. `gustrig run`
//! refuses a plan that fails (exit 2, naming file, point and key); `gustrig plan check` is
//! the same check as a dry run, with the expanded points.

use std::collections::BTreeMap;

use anyhow::anyhow;
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::TestPlan;
use gustrig_control::plan::{Excitation, Segment};
use serde::Serialize;

use crate::exit::{Failure, bad_input};

/// The drive must reach every commanded speed with this headroom under
/// `safety.max_rsc_speed_rev_per_s`: the speed estimate dithers and a ramp may overshoot,
/// and a point that lives on the trip limit trips.
pub const DRIVE_HEADROOM: f64 = 0.95;

#[derive(Debug, Clone, Serialize)]
pub struct PointCheck {
    pub point: usize,
    pub label: String,
    pub airspeed_mps: Option<f64>,
    pub support: String,
    pub theta0_deg: f64,
    pub duration_s: f64,
    pub max_gust_frequency_hz: f64,
    pub max_drive_speed_rev_per_s: f64,
    /// The model's flutter (or divergence) speed at this support and root pitch.
    pub predicted_flutter_speed_mps: Option<f64>,
    /// Predicted flutter speed / planned airspeed (must be >= `safety.flutter_margin`).
    pub flutter_margin: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PlanCheck {
    pub plan: String,
    pub file: String,
    pub points: Vec<PointCheck>,
    pub total_duration_s: f64,
    pub drive_speed_limit_rev_per_s: f64,
    pub required_flutter_margin: f64,
    /// Highest airspeed the flutter rule allows over the whole plan.
    pub airspeed_ceiling_mps: f64,
}

fn max_frequency_hz(s: &Segment) -> f64 {
    match s.excitation {
        Excitation::Off => 0.0,
        Excitation::Harmonic { frequency_hz } => frequency_hz,
        Excitation::Sweep { f1_hz, f2_hz, .. } => f1_hz.max(f2_hz),
    }
}

fn key_of(s: &Segment) -> &'static str {
    match s.excitation {
        Excitation::Harmonic { .. } => "frequencies_hz",
        Excitation::Sweep { f1_hz, f2_hz, .. } if f1_hz > f2_hz => "f1_hz",
        _ => "f2_hz",
    }
}

/// Checks the plan against the rig; `flutter` = false skips the model's flutter sweeps
/// (virtual rehearsals with `--no-flutter-check`).
pub fn check(cfg: &RigConfig, plan: &TestPlan, flutter: bool) -> Result<PlanCheck, Failure> {
    let ratio = cfg.gust_generator.frequency_ratio;
    let speed_limit = DRIVE_HEADROOM
        * cfg
            .safety
            .max_rsc_speed_rev_per_s
            .min(cfg.gust_generator.max_speed_rev_per_s);
    let margin = cfg.safety.flutter_margin;
    let u_max = cfg.tunnel.max_airspeed_mps;
    // One flutter sweep per (support, root pitch) the plan uses.
    let mut flutter_at: BTreeMap<(String, u64), Option<f64>> = BTreeMap::new();
    let mut points = Vec::with_capacity(plan.segments.len());
    let mut ceiling = u_max;
    let point_err = |s: &Segment, key: &str, value: String, expected: String| {
        bad_input(anyhow!(
            "{}: point[{}] ({}).{key} = {value}: expected {expected}",
            plan.file,
            s.point_index,
            s.label
        ))
    };
    for s in &plan.segments {
        let support = s.support.clone().unwrap_or_else(|| "default".into());
        let f = max_frequency_hz(s);
        let drive = f / ratio;
        if drive > speed_limit {
            return Err(point_err(
                s,
                key_of(s),
                format!("{f} Hz"),
                format!(
                    "a gust frequency of at most {:.1} Hz: {f} Hz needs {drive:.2} rev/s of the \
                     drive (frequency_ratio {ratio}), above {DRIVE_HEADROOM} x the drive's limit \
                     ({speed_limit:.2} rev/s)",
                    speed_limit * ratio
                ),
            ));
        }
        let mut uf = None;
        let mut point_margin = None;
        if let Some(c) = &s.clearance
            && c.max_airspeed_mps > u_max
        {
            return Err(point_err(
                s,
                "max_airspeed_mps",
                format!("{} m/s", c.max_airspeed_mps),
                format!("a ceiling at most the tunnel's maximum, {u_max} m/s"),
            ));
        }
        // A clearance's first step is held to the static flutter rule; its later steps only
        // to the live one (the controller lifts the ceiling to what each verdict cleared).
        if let Some(u) = s.airspeed_mps {
            if u > u_max {
                return Err(point_err(
                    s,
                    "airspeed_mps",
                    format!("{u} m/s"),
                    format!("an airspeed at most the tunnel's maximum, {u_max} m/s"),
                ));
            }
            if flutter {
                let key = (support.clone(), s.theta0_deg.to_bits());
                let speed = match flutter_at.get(&key) {
                    Some(v) => *v,
                    None => {
                        let v = flutter_speed(cfg, s)?;
                        flutter_at.insert(key, v);
                        v
                    }
                };
                if let Some(speed) = speed {
                    ceiling = ceiling.min(speed / margin);
                    point_margin = (u > 0.0).then(|| speed / u);
                    if u * margin > speed {
                        return Err(Failure::Interlock(anyhow!(
                            "pre-arm: {}: point[{}] ({}) at {u} m/s: the predicted flutter speed \
                             at support {support}, theta0 {} deg is {speed:.1} m/s, and the \
                             flutter rule (safety.flutter_margin = {margin}) allows at most \
                             {:.1} m/s",
                            plan.file,
                            s.point_index,
                            s.label,
                            s.theta0_deg,
                            speed / margin
                        )));
                    }
                }
                uf = speed;
            }
        }
        points.push(PointCheck {
            point: s.point_index,
            label: s.label.clone(),
            airspeed_mps: s.airspeed_mps,
            support,
            theta0_deg: s.theta0_deg,
            duration_s: (s.settle_ticks + s.record_ticks) as f64 / 256.0,
            max_gust_frequency_hz: f,
            max_drive_speed_rev_per_s: drive,
            predicted_flutter_speed_mps: uf,
            flutter_margin: point_margin,
        });
    }
    Ok(PlanCheck {
        plan: plan.header.name.clone(),
        file: plan.file.clone(),
        total_duration_s: plan.nominal_duration_s(),
        points,
        drive_speed_limit_rev_per_s: speed_limit,
        required_flutter_margin: margin,
        airspeed_ceiling_mps: ceiling,
    })
}

fn flutter_speed(cfg: &RigConfig, s: &Segment) -> Result<Option<f64>, Failure> {
    let sel = s
        .support
        .clone()
        .map(SupportSelect::Named)
        .unwrap_or(SupportSelect::Default);
    let p = cfg
        .model_params(&sel)
        .map_err(|e| bad_input(anyhow!("point[{}].support: {e}", s.point_index)))?;
    let r = gustrig_model::flutter_sweep(
        &p,
        s.theta0_deg.to_radians(),
        5.0,
        cfg.tunnel.max_airspeed_mps,
        2.0,
    )
    .map_err(crate::exit::model_error)?;
    Ok(r.flutter_speed_mps.or(r.divergence_speed_mps))
}

impl PlanCheck {
    /// The dry run's table for the operator.
    pub fn table(&self) -> String {
        let mut s = format!(
            "plan {} ({}): {} segments, {:.1} s nominal\n",
            self.plan,
            self.file,
            self.points.len(),
            self.total_duration_s
        );
        s.push_str(&format!(
            "{:>5}  {:<38} {:>8} {:<10} {:>6} {:>8} {:>9} {:>10} {:>10} {:>7}\n",
            "point",
            "segment",
            "U m/s",
            "support",
            "θ0 deg",
            "time s",
            "f_max Hz",
            "drive rev/s",
            "U_F m/s",
            "U_F/U"
        ));
        let opt = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
        for p in &self.points {
            let label: String = if p.label.chars().count() > 38 {
                p.label
                    .chars()
                    .take(37)
                    .chain(std::iter::once('…'))
                    .collect()
            } else {
                p.label.clone()
            };
            let support = if p.airspeed_mps.is_some() {
                p.support.as_str()
            } else {
                "-"
            };
            s.push_str(&format!(
                "{:>5}  {:<38} {:>8} {:<10} {:>6.1} {:>8.1} {:>9.2} {:>10.2} {:>10} {:>7}\n",
                p.point,
                label,
                opt(p.airspeed_mps, 1),
                support,
                p.theta0_deg,
                p.duration_s,
                p.max_gust_frequency_hz,
                p.max_drive_speed_rev_per_s,
                opt(p.predicted_flutter_speed_mps, 1),
                opt(p.flutter_margin, 2),
            ));
        }
        s.push_str(&format!(
            "drive speed limit with headroom {:.2} rev/s; flutter rule U x {} <= U_F; airspeed ceiling {:.1} m/s",
            self.drive_speed_limit_rev_per_s, self.required_flutter_margin, self.airspeed_ceiling_mps
        ));
        s
    }
}
