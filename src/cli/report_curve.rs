//! The model's continuous frequency response under a session's harmonic points: the study
//! engine's harmonic dwells (10 s settle, 4 s record, as the paper) at the condition most of
//! the session's dwells share (support, airspeed, θ0), on a fine grid over their frequencies,
//! with the rig file the session ran with.

use std::path::Path;

use gustrig_config::SupportSelect;
use gustrig_report::{Kind, ModelCurve, Session};
use gustrig_study::cases::{CaseResult, Context};
use gustrig_study::spec::{FORMAT_VERSION, Harmonic, RigIdentity, Spec, Study};

/// A dwell's condition: support, airspeed in half m/s, θ0 in hundredths of a degree.
type Condition = (String, i64, i64);

/// Points of the curve between the lowest and highest tested frequency.
const CURVE_POINTS: usize = 80;

/// None when the session has fewer than two harmonic dwells at one condition or its rig file
/// cannot be read: the figure then shows the points alone.
pub fn model_curve(path: &Path, s: &Session) -> Option<ModelCurve> {
    let summary = gustrig_report::campaign::summarize(path, "", s);
    // The condition most dwells share; airspeed to 0.5 m/s (the tunnel holds it to that).
    let mut groups: Vec<(Condition, Vec<(f64, f64)>)> = Vec::new();
    for p in summary.points.iter().filter(|p| p.kind == Kind::Harmonic) {
        if !(p.gust_frequency_hz > 0.0 && p.theta0_deg.is_finite()) {
            continue;
        }
        let key = (
            p.support.clone(),
            (p.airspeed_mps * 2.0).round() as i64,
            (p.theta0_deg * 100.0).round() as i64,
        );
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push((p.gust_frequency_hz, p.airspeed_mps)),
            None => groups.push((key, vec![(p.gust_frequency_hz, p.airspeed_mps)])),
        }
    }
    let ((support, _, theta_centi), pts) = groups.into_iter().max_by_key(|(_, v)| v.len())?;
    if pts.len() < 2 {
        return None;
    }
    let cfg = s.rig.as_ref()?;
    let base = cfg
        .model_params(&SupportSelect::Named(support.clone()))
        .ok()?;
    let (lo, hi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (f, _)| {
            (a.min(*f), b.max(*f))
        });
    if hi <= lo || !hi.is_finite() {
        return None;
    }
    let airspeed_mps = pts.iter().map(|(_, u)| u).sum::<f64>() / pts.len() as f64;
    let theta0_deg = theta_centi as f64 / 100.0;
    let frequencies_hz: Vec<f64> = (0..CURVE_POINTS)
        .map(|i| lo + (hi - lo) * i as f64 / (CURVE_POINTS - 1) as f64)
        .collect();
    let spec = Spec {
        format_version: FORMAT_VERSION,
        rig: RigIdentity {
            name: cfg.rig.name.clone(),
            model_params_fnv1a: String::new(),
            gust_calibration_fnv1a: String::new(),
        },
        study: Study::HarmonicFrf(Harmonic {
            support: support.clone(),
            kr_n_per_m: base.root.kr_n_per_m,
            airspeed_mps,
            theta0_deg,
            frequencies_hz: frequencies_hz.clone(),
            settle_s: 10.0,
            record_s: 4.0,
        }),
    };
    let ctx = Context {
        base,
        calibration: cfg.gust_calibration(),
    };
    let cases: Vec<_> = spec.cases().into_iter().enumerate().collect();
    let records = gustrig_study::execute(&spec, &ctx, &cases, None, &|| {}).ok()?;
    let mut f = Vec::with_capacity(records.len());
    let mut y: Vec<Vec<f64>> = vec![Vec::new(); gustrig_study::CHANNELS.len()];
    for (r, fr) in records.iter().zip(&frequencies_hz) {
        if let Some(CaseResult::Harmonic(h)) = &r.result {
            f.push(*fr);
            for (c, v) in h.rms.iter().enumerate() {
                y[c].push(*v);
            }
        }
    }
    if f.len() < 2 {
        return None;
    }
    Some(ModelCurve {
        label: format!(
            "model's continuous response at {support}, {airspeed_mps:.1} m/s, θ0 {theta0_deg} deg"
        ),
        frequency_hz: f,
        channels: gustrig_study::CHANNELS
            .iter()
            .map(|n| n.to_string())
            .zip(y)
            .collect(),
    })
}

/// The curve as `frequency_hz` and one RMS column per channel.
pub fn curve_csv(c: &ModelCurve) -> String {
    let mut out = String::from("frequency_hz");
    for (n, _) in &c.channels {
        out.push_str(&format!(",{n}_rms"));
    }
    out.push('\n');
    for (i, f) in c.frequency_hz.iter().enumerate() {
        out.push_str(&format!("{f}"));
        for (_, y) in &c.channels {
            out.push_str(&format!(",{:e}", y[i]));
        }
        out.push('\n');
    }
    out
}
