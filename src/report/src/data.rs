//! Loading a session for the report: point results, and the record windows (measured and
//! predicted per channel) of each test point.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use gustrig_control::probe::ProbeSample;
use gustrig_session::{SessionItem, visit_session_items};
use gustrig_telemetry::Topic;

use crate::ReportError;
use serde::Deserialize;

/// Channels the predictor models (the gust angle, the sixth, is its input).
pub const N: usize = 5;

#[derive(Debug, Clone, Deserialize)]
pub struct ChannelResult {
    pub channel: String,
    pub measured_rms: f64,
    pub predicted_rms: f64,
    #[serde(default)]
    pub ratio: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct PointResult {
    pub segment: u32,
    pub label: String,
    #[serde(default)]
    pub samples: u64,
    #[serde(default)]
    pub gust_frequency_hz: f64,
    #[serde(default)]
    pub airspeed_mps: f64,
    pub channels: Vec<ChannelResult>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Static,
    Harmonic,
    Sweep,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Static => "static",
            Kind::Harmonic => "harmonic",
            Kind::Sweep => "sweep",
        }
    }
}

/// The record window of one segment, one sample per control tick.
#[derive(Debug, Clone, Default)]
pub struct Window {
    pub measured: [Vec<f64>; N],
    pub predicted: [Vec<f64>; N],
    pub gust_frequency_hz: Vec<f64>,
}

#[derive(Debug, Clone)]
pub struct Point {
    pub result: PointResult,
    pub kind: Kind,
    pub window: Window,
}

#[derive(Debug)]
pub struct Session {
    pub points: Vec<Point>,
    pub sample_rate_hz: f64,
    pub metadata: BTreeMap<String, String>,
    /// Messages whose JSON did not parse (skipped, reported in the index).
    pub bad_messages: u64,
    /// The live flutter clearance's steps (`/clearance/step`), in order.
    pub clearance: Vec<gustrig_clearance::StepReport>,
    /// From the attached rig file (1.225 when it cannot be read): the margin fit needs it.
    pub air_density_kg_per_m3: f64,
    /// The run's trips (tick, sentence, the tick of the re-arm that followed), in order: a
    /// trip not re-armed ended the run, and the report says at the top that it is partial.
    pub trips: Vec<(u64, String, Option<u64>)>,
    /// Per segment, the recording ticks' fresh gust-probe samples with a turning cylinder,
    /// for the calibration check (typed blocks only: sessions from v3 on).
    pub probe: BTreeMap<u32, Vec<ProbeSample>>,
    /// The session's own rig file and plan (None when an attachment is missing or unreadable).
    pub rig: Option<gustrig_config::RigConfig>,
    pub plan: Option<gustrig_control::TestPlan>,
}

#[derive(Deserialize)]
struct Tick {
    tick: u64,
    segment: u32,
    recording: bool,
    values: Vec<f64>,
    #[serde(default)]
    gust_frequency_hz: f64,
}

#[derive(Deserialize)]
struct Prediction {
    tick: u64,
    predicted: Vec<f64>,
}

/// The paper's DAQ rate, used when the session metadata does not say.
const DEFAULT_RATE_HZ: f64 = 256.0;

/// Reads the session at `path` for its report; `progress` gets (bytes read, total).
pub fn load(path: &Path, progress: &mut dyn FnMut(u64, u64)) -> Result<Session, ReportError> {
    let mut results = Vec::new();
    // (tick, segment, values, gust frequency) of recording ticks, in order.
    let mut ticks: Vec<(u64, u32, [f64; N], f64)> = Vec::new();
    let mut predictions: HashMap<u64, [f64; N]> = HashMap::new();
    let mut bad = 0u64;
    let mut clearance = Vec::new();
    let mut trips: Vec<(u64, String)> = Vec::new();
    let mut rearms: Vec<u64> = Vec::new();
    let mut probe: BTreeMap<u32, Vec<ProbeSample>> = BTreeMap::new();
    let (tick_t, pred_t, res_t, clear_t, event_t) = (
        Topic::Tick.name(),
        Topic::Prediction.name(),
        Topic::PointResult.name(),
        Topic::ClearanceStep.name(),
        Topic::Event.name(),
    );
    let metadata = visit_session_items(
        path,
        &[
            Topic::Tick,
            Topic::Prediction,
            Topic::PointResult,
            Topic::ClearanceStep,
            Topic::Event,
        ],
        &mut |item| {
            let m = match item {
                // From a block: typed, no JSON round trip.
                SessionItem::Tick(r) => {
                    if r.recording {
                        ticks.push((r.tick, r.segment, first_n(&r.values), r.gust_frequency_hz));
                        if let Some(p) = ProbeSample::of(r) {
                            probe.entry(r.segment).or_default().push(p);
                        }
                    }
                    return;
                }
                SessionItem::Prediction(p) => {
                    predictions.insert(p.tick, p.predicted.map(f64::from));
                    return;
                }
                SessionItem::Message(m) => m,
            };
            if m.topic == tick_t {
                match serde_json::from_slice::<Tick>(m.data) {
                    Ok(t) if t.values.len() >= N => {
                        if t.recording {
                            ticks.push((
                                t.tick,
                                t.segment,
                                first_n(&t.values),
                                t.gust_frequency_hz,
                            ));
                        }
                    }
                    _ => bad += 1,
                }
            } else if m.topic == pred_t {
                match serde_json::from_slice::<Prediction>(m.data) {
                    Ok(p) if p.predicted.len() >= N => {
                        predictions.insert(p.tick, first_n(&p.predicted));
                    }
                    _ => bad += 1,
                }
            } else if m.topic == res_t {
                match serde_json::from_slice::<PointResult>(m.data) {
                    Ok(r) => results.push(r),
                    Err(_) => bad += 1,
                }
            } else if m.topic == event_t {
                if let Ok(v) = serde_json::from_slice::<serde_json::Value>(m.data) {
                    let tick = v["tick"].as_u64().unwrap_or(0);
                    if v["event"] == "tripped" {
                        trips.push((tick, v["text"].as_str().unwrap_or("trip").to_string()));
                    } else if v["operator"] == "Rearm" {
                        rearms.push(tick);
                    }
                }
            } else if m.topic == clear_t {
                match serde_json::from_slice::<gustrig_clearance::StepReport>(m.data) {
                    Ok(r) => clearance.push(r),
                    Err(_) => bad += 1,
                }
            }
        },
        progress,
    )
    .map_err(|source| ReportError::Read {
        path: path.to_path_buf(),
        source: Box::new(source),
    })?;

    // A trip the operator re-armed from did not end the run: noted, not partial.
    let trips: Vec<(u64, String, Option<u64>)> = trips
        .into_iter()
        .map(|(t, text)| {
            let rearmed = rearms.iter().copied().find(|r| *r > t);
            (t, text, rearmed)
        })
        .collect();
    // A run that tripped before its first point ended still gets a (partial) report.
    if results.is_empty() && trips.is_empty() {
        return Err(ReportError::NothingToReport {
            path: path.to_path_buf(),
            topic: res_t,
        });
    }
    let sample_rate_hz = metadata
        .get("tick_period_ns")
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|ns| *ns > 0.0)
        .map(|ns| 1e9 / ns)
        .unwrap_or(DEFAULT_RATE_HZ);

    let mut windows: BTreeMap<u32, Window> = BTreeMap::new();
    for (tick, seg, values, f) in ticks {
        let w = windows.entry(seg).or_default();
        // The results use zeros when no prediction was available for a tick; so do we.
        let p = predictions.get(&tick).copied().unwrap_or([0.0; N]);
        for i in 0..N {
            w.measured[i].push(values[i]);
            w.predicted[i].push(p[i]);
        }
        w.gust_frequency_hz.push(f);
    }
    let points = results
        .into_iter()
        .map(|r| {
            let window = windows.remove(&r.segment).unwrap_or_default();
            let kind = classify(&r, &window);
            Point {
                result: r,
                kind,
                window,
            }
        })
        .collect();
    // The session's own rig and plan, in one read of the file: the margin fit's density, the
    // probe's calibration check, each point's support and θ0, the model curve.
    let (rig, plan) = attached_rig_and_plan(path);
    let air_density_kg_per_m3 = rig.as_ref().map_or(1.225, |c| c.aero.air_density_kg_per_m3);
    Ok(Session {
        points,
        sample_rate_hz,
        metadata,
        bad_messages: bad,
        clearance,
        air_density_kg_per_m3,
        trips,
        probe,
        rig,
        plan,
    })
}

/// The session's attached rig file (through the summary's index: no chunk is read again).
fn attached_rig_and_plan(
    path: &Path,
) -> (
    Option<gustrig_config::RigConfig>,
    Option<gustrig_control::TestPlan>,
) {
    let Ok(files) = gustrig_telemetry::read_attachments(path, &["rig.toml", "plan.toml"]) else {
        return (None, None);
    };
    let text = |i: usize| {
        files
            .get(i)
            .cloned()
            .flatten()
            .map(|d| String::from_utf8_lossy(&d).into_owned())
    };
    (
        text(0).and_then(|t| gustrig_config::RigConfig::from_toml_str(&t, "rig.toml").ok()),
        text(1).and_then(|t| gustrig_control::TestPlan::from_toml_str(&t, "plan.toml").ok()),
    )
}

fn first_n(v: &[f64]) -> [f64; N] {
    let mut a = [0.0; N];
    a.copy_from_slice(&v[..N]);
    a
}

/// By label first (the runner names points by kind); otherwise by the gust frequency during
/// the record window, which a sweep varies and a static point holds at zero.
fn classify(r: &PointResult, w: &Window) -> Kind {
    let l = r.label.to_ascii_lowercase();
    if l.starts_with("sweep") {
        return Kind::Sweep;
    }
    if l.starts_with("harmonic") {
        return Kind::Harmonic;
    }
    if l.starts_with("static") {
        return Kind::Static;
    }
    let (lo, hi) = w
        .gust_frequency_hz
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), f| {
            (a.min(*f), b.max(*f))
        });
    if hi - lo > 1.0 {
        Kind::Sweep
    } else if r.gust_frequency_hz.abs() > 0.05 {
        Kind::Harmonic
    } else {
        Kind::Static
    }
}
