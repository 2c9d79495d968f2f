//! `gustrig calibrate gust SESSION.mcap... --rig RIG --out RIG-CALIBRATED.toml [--json]`:
//! the gust generator's calibration from gust-probe dwells. Per airspeed and frequency, the
//! probe's first and second harmonic against the cylinder's gust phase (ψ = frequency_ratio x
//! cylinder angle, as the predictor reconstructs the gust), corrected for the probe's
//! anti-alias filter, each with its σ; per airspeed and over all, the convection delay from
//! the cylinder phase to the probe (in the wing's plane: to the wing). Writes a complete rig
//! file with the calibration tables replaced and their provenance in comments.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, anyhow};
use clap::Args;
use gustrig_config::{RigConfig, SensorKind};
use gustrig_control::plan::Excitation;
use gustrig_control::probe::ProbeSample;
use gustrig_control::{TestPlan, TickRecord};
use gustrig_session::SessionItem;
use gustrig_telemetry::Topic;
use serde::{Deserialize, Serialize};

use super::rig_text::{Table, rewrite_gust_calibration};
use super::round_to;
use crate::exit::{CmdResult, bad_input, runtime};
use gustrig_model::harmonics::{HarmonicAccumulator, Harmonics, delay_fit};

#[derive(Debug, Args)]
pub struct GustArgs {
    /// Sessions with harmonic dwells that recorded the gust probe (e.g. of
    /// rig-config/plans/gust-calibration.toml); dwells at the same airspeed and frequency pool.
    #[arg(required = true)]
    pub sessions: Vec<PathBuf>,
    /// The rig file to calibrate (its other sections are kept as written).
    #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
    pub rig: PathBuf,
    /// The calibrated rig file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out.
    #[arg(long)]
    pub force: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct AirspeedOut {
    /// The dwells' mean measured airspeed, to 0.01 m/s: what the table is written at (the
    /// amplitudes are those of that speed, not of the plan's nominal one).
    airspeed_mps: f64,
    planned_airspeed_mps: f64,
    frequency_hz: Vec<f64>,
    a1_deg: Vec<f64>,
    a1_sigma_deg: Vec<f64>,
    a2_deg: Vec<f64>,
    a2_sigma_deg: Vec<f64>,
    phase1_deg: Vec<f64>,
    samples: Vec<usize>,
    residual_rms_rad: Vec<f64>,
    convection_delay_s: Option<f64>,
    convection_delay_sigma_s: Option<f64>,
}

#[derive(Debug, Serialize)]
struct CalibrationOut {
    airspeeds: Vec<AirspeedOut>,
    convection_delay_s: Option<f64>,
    convection_delay_sigma_s: Option<f64>,
    /// The first harmonic's phase at zero frequency: the model takes the cylinder's zero as
    /// the gust's, so this should be zero within its σ.
    phase_offset_deg: Option<f64>,
    phase_offset_sigma_deg: Option<f64>,
    probe_anti_alias_hz: f64,
    dwells: usize,
    sessions: Vec<String>,
    out: String,
}

/// Dwells by (airspeed in cm/s, frequency in mHz): exact keys for the plan's values.
type Key = (i64, i64);

fn key(u_mps: f64, f_hz: f64) -> Key {
    (
        (u_mps * 100.0).round() as i64,
        (f_hz * 1000.0).round() as i64,
    )
}

pub fn run(a: GustArgs) -> CmdResult {
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("--rig", a.rig.as_path())];
    for s in &a.sessions {
        inputs.push(("the session", s.as_path()));
    }
    crate::outputs::guard("--out", &a.out, &inputs, a.force)?;
    let rig_text = std::fs::read_to_string(&a.rig)
        .with_context(|| format!("reading {}", a.rig.display()))
        .map_err(bad_input)?;
    let rig_name = a.rig.display().to_string();
    let rig = RigConfig::from_toml_str(&rig_text, &rig_name).map_err(bad_input)?;
    let probe = rig
        .sensors
        .channel
        .iter()
        .find(|c| c.kind == SensorKind::GustProbe)
        .ok_or_else(|| {
            bad_input(anyhow!(
                "{rig_name}: sensors: no channel of kind \"gust_probe\"; the calibration fits \
                 the probe's signal"
            ))
        })?;
    let cutoff = probe.anti_alias_hz;
    let ratio = rig.gust_generator.frequency_ratio;
    let mut dwells: BTreeMap<Key, (f64, f64, HarmonicAccumulator)> = BTreeMap::new();
    for path in &a.sessions {
        collect(path, ratio, &mut dwells)?;
    }
    let names: Vec<String> = a.sessions.iter().map(|p| p.display().to_string()).collect();
    let mut fits: BTreeMap<i64, Vec<(f64, Harmonics)>> = BTreeMap::new();
    let mut u_of: BTreeMap<i64, f64> = BTreeMap::new();
    for ((ku, _), (u, f, acc)) in &dwells {
        if let Some(h) = acc.fit() {
            fits.entry(*ku)
                .or_default()
                .push((*f, h.unfiltered(*f, cutoff)));
            u_of.insert(*ku, *u);
        }
    }
    if fits.is_empty() {
        return Err(bad_input(anyhow!(
            "{}: no harmonic dwell with a turning cylinder was recorded: a gust calibration \
             needs dwells over a frequency grid (e.g. rig-config/plans/gust-calibration.toml)",
            names.join(", ")
        )));
    }
    let strongest = fits
        .values()
        .flatten()
        .map(|(_, h)| h.a1_rad / h.a1_sigma_rad.max(1e-300))
        .fold(0.0, f64::max);
    if strongest < 10.0 {
        return Err(bad_input(anyhow!(
            "{}: channel gust_angle_rad carries no gust at the cylinder's frequency (best first \
             harmonic {strongest:.1} sigma): is the gust probe fitted and connected?",
            names.join(", ")
        )));
    }
    let deg = f64::to_degrees;
    let mut airspeeds = Vec::new();
    let mut all_phases = Vec::new();
    for (ku, rows) in &fits {
        let phases: Vec<(f64, f64, f64)> = rows
            .iter()
            .map(|(f, h)| (*f, h.phase1_rad, h.phase1_sigma_rad))
            .collect();
        all_phases.extend(phases.iter().copied());
        let d = delay_fit(&phases);
        let measured =
            rows.iter().map(|(_, h)| h.mean_airspeed_mps).sum::<f64>() / rows.len() as f64;
        airspeeds.push(AirspeedOut {
            airspeed_mps: round_to(measured, 2),
            planned_airspeed_mps: u_of[ku],
            frequency_hz: rows.iter().map(|(f, _)| *f).collect(),
            a1_deg: rows.iter().map(|(_, h)| deg(h.a1_rad)).collect(),
            a1_sigma_deg: rows.iter().map(|(_, h)| deg(h.a1_sigma_rad)).collect(),
            a2_deg: rows.iter().map(|(_, h)| deg(h.a2_rad)).collect(),
            a2_sigma_deg: rows.iter().map(|(_, h)| deg(h.a2_sigma_rad)).collect(),
            phase1_deg: rows.iter().map(|(_, h)| deg(h.phase1_rad)).collect(),
            samples: rows.iter().map(|(_, h)| h.samples).collect(),
            residual_rms_rad: rows.iter().map(|(_, h)| h.residual_rms_rad).collect(),
            convection_delay_s: d.map(|d| d.0),
            convection_delay_sigma_s: d.map(|d| d.1),
        });
    }
    let overall = delay_fit(&all_phases);
    let out = CalibrationOut {
        dwells: fits.values().map(Vec::len).sum(),
        convection_delay_s: overall.map(|d| d.0),
        convection_delay_sigma_s: overall.map(|d| d.1),
        phase_offset_deg: overall.map(|d| deg(d.2)),
        phase_offset_sigma_deg: overall.map(|d| deg(d.3)),
        probe_anti_alias_hz: cutoff,
        airspeeds,
        sessions: names,
        out: a.out.display().to_string(),
    };
    let text = calibrated_rig(&rig_text, &out)?;
    // What is written must load as a rig file: checked before anything is written.
    RigConfig::from_toml_str(&text, &out.out)
        .context("the calibrated rig file does not validate (a gustrig bug)")
        .map_err(runtime)?;
    std::fs::write(&a.out, &text)
        .with_context(|| format!("writing {}", a.out.display()))
        .map_err(runtime)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out).map_err(runtime)?);
    } else {
        print!("{}", table(&out));
    }
    Ok(())
}

/// The fields of a JSON tick record (sessions before v3 log one message per tick) that the
/// probe rule reads.
#[derive(Debug, Deserialize)]
struct JsonTick {
    segment: u32,
    recording: bool,
    /// Older sessions logged fewer channels: what is missing is no sample.
    values: Vec<f64>,
    sample_age_ticks: Vec<u32>,
    airspeed_mps: f64,
    cylinder_angle_rad: f64,
    gust_frequency_hz: f64,
}

impl JsonTick {
    fn record(self) -> TickRecord {
        TickRecord {
            segment: self.segment,
            recording: self.recording,
            values: std::array::from_fn(|c| self.values.get(c).copied().unwrap_or(f64::NAN)),
            sample_age_ticks: std::array::from_fn(|c| {
                self.sample_age_ticks.get(c).copied().unwrap_or(u32::MAX)
            }),
            airspeed_mps: self.airspeed_mps,
            cylinder_angle_rad: self.cylinder_angle_rad,
            gust_frequency_hz: self.gust_frequency_hz,
            ..TickRecord::default()
        }
    }
}

/// Pools every usable probe sample of the session's harmonic dwells into `dwells` (the rule
/// is `ProbeSample`'s, shared with the report's calibration check).
fn collect(
    path: &std::path::Path,
    ratio: f64,
    dwells: &mut BTreeMap<Key, (f64, f64, HarmonicAccumulator)>,
) -> CmdResult {
    let name = path.display().to_string();
    let attachment = |file: &str| -> Result<String, crate::exit::Failure> {
        gustrig_telemetry::read_attachment(path, file)
            .map_err(bad_input)?
            .map(|d| String::from_utf8_lossy(&d).into_owned())
            .ok_or_else(|| bad_input(anyhow!("{name}: no {file} attachment")))
    };
    let session_rig =
        RigConfig::from_toml_str(&attachment("rig.toml")?, &format!("{name}:rig.toml"))
            .map_err(bad_input)?;
    let plan = crate::run::plan_for_rig(
        TestPlan::from_toml_str(&attachment("plan.toml")?, &format!("{name}:plan.toml"))
            .map_err(bad_input)?,
        &session_rig,
    );
    let mut bad: Option<String> = None;
    let mut take = |r: &TickRecord| {
        let Some(seg) = plan.segments.get(r.segment as usize) else {
            return;
        };
        let (Excitation::Harmonic { frequency_hz }, Some(u)) = (seg.excitation, seg.airspeed_mps)
        else {
            return;
        };
        if let Some(p) = ProbeSample::of(r).filter(|p| p.at_dwell(frequency_hz)) {
            let e = dwells
                .entry(key(u, frequency_hz))
                .or_insert_with(|| (u, frequency_hz, HarmonicAccumulator::default()));
            e.2.push(ratio * p.cylinder_angle_rad, p.probe_rad, p.airspeed_mps);
        }
    };
    gustrig_session::visit_session_items(
        path,
        &[Topic::Tick],
        &mut |item| match item {
            SessionItem::Tick(r) => take(r),
            SessionItem::Message(m) if m.topic == Topic::Tick.name() => {
                match serde_json::from_slice::<JsonTick>(m.data) {
                    Ok(t) => take(&t.record()),
                    Err(e) => {
                        bad.get_or_insert_with(|| {
                            format!("{name}: {} at {} ns: {e}", m.topic, m.log_time_ns)
                        });
                    }
                }
            }
            _ => {}
        },
        &mut |_, _| {},
    )
    .map_err(bad_input)?;
    match bad {
        Some(e) => Err(bad_input(anyhow!(e))),
        None => Ok(()),
    }
}

/// The rig file with the calibration tables and the convection delay replaced.
fn calibrated_rig(rig_text: &str, o: &CalibrationOut) -> Result<String, crate::exit::Failure> {
    let date = crate::calibrate::today();
    let worst = o
        .airspeeds
        .iter()
        .flat_map(|a| a.a1_deg.iter().zip(&a.a1_sigma_deg))
        .map(|(a, s)| s / a.abs().max(1e-12))
        .fold(0.0, f64::max);
    let mut provenance = vec![
        format!(
            "Calibrated by `gustrig calibrate gust` on {date} from {} ({} dwells).",
            o.sessions.join(", "),
            o.dwells
        ),
        "Per dwell: the gust probe's first and second harmonic against the cylinder's gust \
         phase (least squares), corrected for the probe's anti-alias filter"
            .to_string(),
        format!(
            "({} Hz, second-order Butterworth). Largest relative sigma of a1: {:.2} %.",
            o.probe_anti_alias_hz,
            100.0 * worst
        ),
        "0 Hz is 0 (a still cylinder makes no periodic gust); no value outside the measured \
         band is extrapolated."
            .to_string(),
    ];
    let mut tables = Vec::new();
    for a in &o.airspeeds {
        provenance.push(format!(
            "{} m/s (measured; planned {} m/s): a1_sigma_deg = {:?}; a2_sigma_deg = {:?}",
            a.airspeed_mps,
            a.planned_airspeed_mps,
            a.a1_sigma_deg
                .iter()
                .map(|v| round_to(*v, 5))
                .collect::<Vec<_>>(),
            a.a2_sigma_deg
                .iter()
                .map(|v| round_to(*v, 5))
                .collect::<Vec<_>>()
        ));
        let mut f = vec![0.0];
        let mut a1 = vec![0.0];
        let mut a2 = vec![0.0];
        f.extend(a.frequency_hz.iter().copied());
        a1.extend(a.a1_deg.iter().map(|v| round_to(*v, 5)));
        a2.extend(a.a2_deg.iter().map(|v| round_to(*v, 5)));
        tables.push(Table {
            airspeed_mps: a.airspeed_mps,
            frequency_hz: f,
            a1_deg: a1,
            a2_deg: a2,
        });
    }
    let delay = o.convection_delay_s.map(|d| {
        (
            round_to(d.max(0.0), 6),
            format!(
                "fitted by `gustrig calibrate gust` on {date}: {:.6} s (sigma {:.6} s) from the \
                 probe's phase against frequency{}",
                d,
                o.convection_delay_sigma_s.unwrap_or(f64::NAN),
                if d < 0.0 {
                    "; negative, so written as 0"
                } else {
                    ""
                }
            ),
        )
    });
    rewrite_gust_calibration(rig_text, &provenance, &tables, delay.as_ref())
        .map_err(|e| bad_input(anyhow!("{e}")))
}

fn table(o: &CalibrationOut) -> String {
    let mut s = String::new();
    for a in &o.airspeeds {
        s.push_str(&format!(
            "airspeed {} m/s measured (planned {} m/s); convection delay {}\n  f Hz     a1 deg (sigma)       a2 deg (sigma)       phase1 deg\n",
            a.airspeed_mps,
            a.planned_airspeed_mps,
            a.convection_delay_s
                .map_or("-".into(), |d| format!("{:.5} s (sigma {:.5})", d, a.convection_delay_sigma_s.unwrap_or(f64::NAN)))
        ));
        for i in 0..a.frequency_hz.len() {
            s.push_str(&format!(
                "  {:<7} {:.4} ({:.4})      {:.4} ({:.4})      {:>7.2}\n",
                a.frequency_hz[i],
                a.a1_deg[i],
                a.a1_sigma_deg[i],
                a.a2_deg[i],
                a.a2_sigma_deg[i],
                a.phase1_deg[i]
            ));
        }
    }
    s.push_str(&format!(
        "convection delay {} ; phase offset {}\nwrote {}\n",
        o.convection_delay_s.map_or("-".into(), |d| format!(
            "{d:.6} s (sigma {:.6} s)",
            o.convection_delay_sigma_s.unwrap_or(f64::NAN)
        )),
        o.phase_offset_deg.map_or("-".into(), |p| format!(
            "{p:.3} deg (sigma {:.3} deg)",
            o.phase_offset_sigma_deg.unwrap_or(f64::NAN)
        )),
        o.out
    ));
    s
}
