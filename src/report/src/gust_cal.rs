//! The gust calibration check of a session with gust-probe dwells: per harmonic point, the
//! probe's first and second harmonic against the cylinder's gust phase (±2σ, corrected for
//! the probe's anti-alias filter, as `gustrig calibrate gust` fits them), beside the rig
//! file's calibration the session ran with, and how many σ apart they are. Every predicted
//! RMS scales with that calibration, so a report says when the generator no longer matches it.

use std::collections::BTreeMap;

use gustrig_config::{RigConfig, SensorKind};

use super::data::{Kind, Session};
use super::figure::{Figure, Panel, Series, Style};
use super::figures::Built;
use gustrig_model::harmonics::{HarmonicAccumulator, Harmonics};

/// A probe that sees the gust fits its first harmonic at many σ; below this the probe is not
/// fitted or not connected, and there is nothing to check.
const MIN_A1_SIGMAS: f64 = 10.0;

/// One harmonic point's fit against the rig's calibration (all in rad).
#[derive(Debug, Clone, Copy)]
struct Row {
    airspeed_mps: f64,
    frequency_hz: f64,
    h: Harmonics,
    rig_a1_rad: f64,
    rig_a2_rad: f64,
}

fn rows(s: &Session, rig: &RigConfig) -> Vec<Row> {
    let Some(cutoff) = rig
        .sensors
        .channel
        .iter()
        .find(|c| c.kind == SensorKind::GustProbe)
        .map(|c| c.anti_alias_hz)
    else {
        return Vec::new();
    };
    let ratio = rig.gust_generator.frequency_ratio;
    let cal = rig.gust_calibration();
    let mut out = Vec::new();
    for p in s.points.iter().filter(|p| p.kind == Kind::Harmonic) {
        let f = p.result.gust_frequency_hz;
        let Some(samples) = s.probe.get(&p.result.segment) else {
            continue;
        };
        let mut acc = HarmonicAccumulator::default();
        for p in samples.iter().filter(|p| p.at_dwell(f)) {
            acc.push(ratio * p.cylinder_angle_rad, p.probe_rad, p.airspeed_mps);
        }
        let Some(h) = acc.fit() else { continue };
        let h = h.unfiltered(f, cutoff);
        let (rig_a1_rad, rig_a2_rad) = cal.amplitudes_rad(h.mean_airspeed_mps, f);
        out.push(Row {
            airspeed_mps: h.mean_airspeed_mps,
            frequency_hz: f,
            h,
            rig_a1_rad,
            rig_a2_rad,
        });
    }
    out
}

fn series(name: &str, x: &[f64], y: Vec<f64>, style: Style, colour: usize) -> Series {
    Series {
        name: name.into(),
        x: x.to_vec(),
        y,
        style,
        colour,
    }
}

/// The check's figure, or none when the session has no probe dwell that sees the gust.
pub fn figures(s: &Session) -> Vec<Built> {
    let Some(rig) = &s.rig else {
        return Vec::new();
    };
    let rows = rows(s, rig);
    let strongest = rows
        .iter()
        .map(|r| r.h.a1_rad / r.h.a1_sigma_rad.max(1e-300))
        .fold(0.0, f64::max);
    if rows.is_empty() || strongest < MIN_A1_SIGMAS {
        return Vec::new();
    }
    // Dwells by airspeed (to 0.5 m/s: the plan's speeds, measured).
    let mut by_u: BTreeMap<i64, Vec<Row>> = BTreeMap::new();
    for r in &rows {
        by_u.entry((r.airspeed_mps * 2.0).round() as i64)
            .or_default()
            .push(*r);
    }
    let deg = f64::to_degrees;
    let mut panels = Vec::new();
    let mut csv = String::from(
        "airspeed_mps,frequency_hz,a1_deg,a1_sigma_deg,rig_a1_deg,a1_off_sigmas,a2_deg,a2_sigma_deg,rig_a2_deg,a2_off_sigmas,samples\n",
    );
    let mut worst: Option<(f64, String)> = None;
    for group in by_u.values_mut() {
        group.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        let u = group.iter().map(|r| r.airspeed_mps).sum::<f64>() / group.len() as f64;
        let f: Vec<f64> = group.iter().map(|r| r.frequency_hz).collect();
        for (name, a, sigma, rig) in [
            (
                "first",
                group.iter().map(|r| r.h.a1_rad).collect::<Vec<_>>(),
                group.iter().map(|r| r.h.a1_sigma_rad).collect::<Vec<_>>(),
                group.iter().map(|r| r.rig_a1_rad).collect::<Vec<_>>(),
            ),
            (
                "second",
                group.iter().map(|r| r.h.a2_rad).collect(),
                group.iter().map(|r| r.h.a2_sigma_rad).collect(),
                group.iter().map(|r| r.rig_a2_rad).collect(),
            ),
        ] {
            let band = |k: f64| -> Vec<f64> {
                a.iter().zip(&sigma).map(|(a, s)| deg(a + k * s)).collect()
            };
            panels.push(Panel {
                title: format!("{name} harmonic at {u:.1} m/s"),
                x_label: "gust frequency (Hz)".into(),
                y_label: "gust angle amplitude (deg)".into(),
                log_y: false,
                x_categories: Vec::new(),
                series: vec![
                    series(
                        "probe",
                        &f,
                        a.iter().map(|v| deg(*v)).collect(),
                        Style::Markers,
                        0,
                    ),
                    series("probe +2σ", &f, band(2.0), Style::Line, 3),
                    series("probe -2σ", &f, band(-2.0), Style::Line, 3),
                    series(
                        "rig calibration",
                        &f,
                        rig.iter().map(|v| deg(*v)).collect(),
                        Style::LineMarkers,
                        1,
                    ),
                ],
            });
        }
        for r in group.iter() {
            let off = |a: f64, rig: f64, s: f64| (a - rig) / s.max(1e-300);
            let (o1, o2) = (
                off(r.h.a1_rad, r.rig_a1_rad, r.h.a1_sigma_rad),
                off(r.h.a2_rad, r.rig_a2_rad, r.h.a2_sigma_rad),
            );
            csv.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{}\n",
                r.airspeed_mps,
                r.frequency_hz,
                deg(r.h.a1_rad),
                deg(r.h.a1_sigma_rad),
                deg(r.rig_a1_rad),
                o1,
                deg(r.h.a2_rad),
                deg(r.h.a2_sigma_rad),
                deg(r.rig_a2_rad),
                o2,
                r.h.samples
            ));
            for (o, which) in [(o1, "first"), (o2, "second")] {
                if worst.as_ref().is_none_or(|w| o.abs() > w.0.abs()) {
                    worst = Some((
                        o,
                        format!(
                            "{which} harmonic at {:.2} Hz, {:.1} m/s",
                            r.frequency_hz, r.airspeed_mps
                        ),
                    ));
                }
            }
        }
    }
    let verdict = match &worst {
        Some((o, at)) if o.abs() > 3.0 => format!(
            "The probe and the rig file's calibration differ by up to {o:+.1} σ ({at}): the \
             predictions of this session scale with a calibration the generator no longer \
             matches; `gustrig calibrate gust SESSION.mcap --rig RIG.toml --out NEW.toml` \
             writes the measured one."
        ),
        Some((o, at)) => format!(
            "The probe agrees with the rig file's calibration within {:.1} σ everywhere \
             (largest: {at}).",
            o.abs()
        ),
        None => String::new(),
    };
    vec![Built {
        figure: Figure {
            stem: "gust-calibration".into(),
            title: "Gust calibration check: the probe's harmonics per dwell against the rig file's calibration".into(),
            panels,
        },
        csv,
        caption: format!(
            "Gust calibration check: per harmonic dwell, the gust probe's first and second \
             harmonic against the cylinder's gust phase (±2σ; corrected for the probe's \
             anti-alias filter), beside the calibration in the session's rig file. {verdict}"
        ),
    }]
}
