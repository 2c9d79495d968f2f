//! Test plans (`rig-config/plans/*.toml`): a sequence of points, validated like the rig config,
//! expanded once at start-up into flat segments the control step walks without allocating.

use serde::Deserialize;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PlanError {
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}: point[{index}].{key} = {value}: expected {expected}")]
    Invalid {
        file: String,
        index: usize,
        key: &'static str,
        value: String,
        expected: String,
    },
    #[error("{file}: the plan has no points")]
    Empty { file: String },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    pub plan: PlanHeader,
    /// Each point's table with where it is in the file, read into a [`Point`] one by one so
    /// that an error names the point and its line (toml would blame the first `[[point]]`).
    #[serde(default, rename = "point")]
    pub points: Vec<toml::Spanned<toml::Table>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanHeader {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Airspeed tolerance before a point may start.
    #[serde(default = "default_tol")]
    pub airspeed_tolerance_mps: f64,
    /// How long to wait for the tunnel to reach a point's airspeed.
    #[serde(default = "default_wait")]
    pub airspeed_timeout_s: f64,
}

fn default_tol() -> f64 {
    0.5
}
fn default_wait() -> f64 {
    60.0
}

/// One `[[point]]` of a plan: the header every kind but a hold shares, and the kind's own keys.
/// Split by hand rather than with `#[serde(flatten)]`, which cannot deny unknown fields: a
/// misspelt key in a test plan must be an error, not a silently ignored line.
#[derive(Debug, Clone)]
pub struct Point {
    pub header: PointHeader,
    pub kind: PointKind,
}

/// What a measuring point may set besides its kind's keys: the bi-beam support it runs on
/// (none: the one before) and the root pitch.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointHeader {
    #[serde(default)]
    pub support: Option<String>,
    #[serde(default)]
    pub theta0_deg: f64,
}

/// The keys of [`PointHeader`]: taken out of a point's table before its kind is read.
const HEADER_KEYS: [&str; 2] = ["support", "theta0_deg"];

impl Point {
    /// A point from its `[[point]]` table: the header keys first, then the kind's.
    pub fn from_table(mut table: toml::Table) -> Result<Self, String> {
        let mut head = toml::Table::new();
        for key in HEADER_KEYS {
            if let Some(v) = table.remove(key) {
                head.insert(key.to_string(), v);
            }
        }
        if table.get("kind").and_then(toml::Value::as_str) == Some("hold") && !head.is_empty() {
            let keys: Vec<&str> = head.keys().map(String::as_str).collect();
            return Err(format!(
                "a hold point takes no {}: it keeps the support and pitch it is in",
                keys.join(" or ")
            ));
        }
        // Without the document there is no line to show; the error then names its key.
        let plain = |e: toml::de::Error| e.to_string().trim_end().replace('\n', " ");
        let header = toml::Value::Table(head).try_into().map_err(plain)?;
        let kind = toml::Value::Table(table).try_into().map_err(|e| {
            let text = plain(e);
            if text.starts_with("unknown field") {
                format!("{text}, or the header's `support`, `theta0_deg`")
            } else {
                text
            }
        })?;
        Ok(Point { header, kind })
    }
}

/// A point's kind and its own keys.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
pub enum PointKind {
    Static {
        airspeed_mps: f64,
        #[serde(default = "default_settle")]
        settle_s: f64,
        record_s: f64,
    },
    Harmonic {
        airspeed_mps: f64,
        /// Gust frequencies, dwelled in order.
        frequencies_hz: Vec<f64>,
        settle_s: f64,
        record_s: f64,
    },
    Sweep {
        airspeed_mps: f64,
        f1_hz: f64,
        f2_hz: f64,
        period_s: f64,
        repeats: u32,
    },
    /// Gust-generator calibration: a dwell at every frequency of the grid at each airspeed of
    /// the list, recording the gust probe (`gustrig calibrate gust`).
    #[serde(rename = "gust_calibration")]
    GustCalibration {
        airspeeds_mps: Vec<f64>,
        frequencies_hz: Vec<f64>,
        settle_s: f64,
        record_s: f64,
    },
    /// Flutter clearance: airspeed steps from `start_airspeed_mps` upward, each excited by
    /// the sweep and recorded; the next step comes from the live identification's verdict.
    Clearance {
        start_airspeed_mps: f64,
        /// The schedule's ceiling: the clearance never asks for more.
        max_airspeed_mps: f64,
        /// Step while the margin is comfortable; it shrinks as the estimate's lower bound nears.
        #[serde(default = "default_clearance_step")]
        step_mps: f64,
        #[serde(default = "default_clearance_min_step")]
        min_step_mps: f64,
        f1_hz: f64,
        f2_hz: f64,
        period_s: f64,
        /// Sweep periods to settle after each speed change, and to record.
        #[serde(default = "default_settle_periods")]
        settle_periods: u32,
        #[serde(default = "default_record_periods")]
        record_periods: u32,
        /// Band the flutter pair is identified in (default: the sweep's band).
        #[serde(default)]
        band_low_hz: Option<f64>,
        #[serde(default)]
        band_high_hz: Option<f64>,
    },
    Hold {
        duration_s: f64,
        /// Operator prompt (e.g. "set the bi-beam to 9.7 cm"): the plan pauses until resumed.
        #[serde(default)]
        prompt: Option<String>,
    },
}

fn default_settle() -> f64 {
    2.0
}
fn default_clearance_step() -> f64 {
    3.0
}
fn default_clearance_min_step() -> f64 {
    0.5
}
fn default_settle_periods() -> u32 {
    1
}
fn default_record_periods() -> u32 {
    4
}

/// What makes a segment a flutter clearance: its steps' schedule and identification band.
/// The segment's `airspeed_mps` is the first step; settle and record ticks are per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceSpec {
    pub max_airspeed_mps: f64,
    pub step_mps: f64,
    pub min_step_mps: f64,
    pub band_low_hz: f64,
    pub band_high_hz: f64,
    /// One sweep period in ticks (the identification's averaging segment).
    pub period_ticks: u64,
}

impl ClearanceSpec {
    /// The most steps the schedule can take (every step the minimum).
    pub fn max_steps(&self, start_airspeed_mps: f64) -> u64 {
        let span = (self.max_airspeed_mps - start_airspeed_mps).max(0.0);
        (span / self.min_step_mps).ceil() as u64 + 1
    }
}

/// What the excitation does during a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Excitation {
    Off,
    Harmonic {
        frequency_hz: f64,
    },
    Sweep {
        f1_hz: f64,
        f2_hz: f64,
        period_s: f64,
    },
}

/// One contiguous piece of a plan, in ticks.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub point_index: usize,
    pub label: String,
    /// None for holds: the tunnel speed is left where it is.
    pub airspeed_mps: Option<f64>,
    pub support: Option<String>,
    pub theta0_deg: f64,
    pub excitation: Excitation,
    pub settle_ticks: u64,
    pub record_ticks: u64,
    pub prompt: Option<String>,
    pub clearance: Option<ClearanceSpec>,
}

#[derive(Debug, Clone)]
pub struct TestPlan {
    pub file: String,
    pub header: PlanHeader,
    pub segments: Vec<Segment>,
}

pub const TICK_HZ: f64 = 256.0;

fn ticks(s: f64) -> u64 {
    (s * TICK_HZ).round() as u64
}

impl TestPlan {
    pub fn load(path: &std::path::Path) -> Result<Self, PlanError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| PlanError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &file)
    }

    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, PlanError> {
        let pf: PlanFile = toml::from_str(text).map_err(|e| PlanError::Syntax {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })?;
        if pf.points.is_empty() {
            return Err(PlanError::Empty {
                file: file.to_string(),
            });
        }
        let bad =
            |index: usize, key: &'static str, value: String, expected: &str| PlanError::Invalid {
                file: file.to_string(),
                index,
                key,
                value,
                expected: expected.to_string(),
            };
        let h = &pf.plan;
        if !(h.airspeed_tolerance_mps > 0.0 && h.airspeed_tolerance_mps < 10.0) {
            return Err(PlanError::Syntax {
                file: file.to_string(),
                message: format!(
                    "plan.airspeed_tolerance_mps = {}: expected a tolerance in (0, 10) m/s",
                    h.airspeed_tolerance_mps
                ),
            });
        }
        if !(h.airspeed_timeout_s.is_finite()
            && h.airspeed_timeout_s > 0.0
            && h.airspeed_timeout_s <= 3600.0)
        {
            return Err(PlanError::Syntax {
                file: file.to_string(),
                message: format!(
                    "plan.airspeed_timeout_s = {}: expected a timeout in (0, 3600] s",
                    h.airspeed_timeout_s
                ),
            });
        }
        let mut points = Vec::with_capacity(pf.points.len());
        for (i, spanned) in pf.points.into_iter().enumerate() {
            let line = 1 + text[..spanned.span().start.min(text.len())]
                .matches('\n')
                .count();
            let point = Point::from_table(spanned.into_inner()).map_err(|e| PlanError::Syntax {
                file: file.to_string(),
                message: format!("point[{i}] (line {line}): {e}"),
            })?;
            points.push(point);
        }
        let mut segments = Vec::new();
        for (i, p) in points.iter().enumerate() {
            let check_u = |u: f64| {
                if u.is_finite() && (0.0..=89.3).contains(&u) {
                    Ok(())
                } else {
                    Err(bad(
                        i,
                        "airspeed_mps",
                        u.to_string(),
                        "an airspeed in [0, 89.3] m/s (the tunnel's maximum)",
                    ))
                }
            };
            let check_dur = |key: &'static str, v: f64, min: f64| {
                if v.is_finite() && v >= min && v <= 36_000.0 {
                    Ok(())
                } else {
                    Err(bad(
                        i,
                        key,
                        v.to_string(),
                        &format!("a duration in [{min}, 36000] s"),
                    ))
                }
            };
            let check_theta = |t: f64| {
                if t.is_finite() && t.abs() <= 10.0 {
                    Ok(())
                } else {
                    Err(bad(
                        i,
                        "theta0_deg",
                        t.to_string(),
                        "a root pitch within +-10 deg",
                    ))
                }
            };
            let PointHeader {
                support,
                theta0_deg,
            } = &p.header;
            // A hold's header is empty (`Point::from_table` refuses one), so this is 0 there.
            check_theta(*theta0_deg)?;
            match &p.kind {
                PointKind::Static {
                    airspeed_mps,
                    settle_s,
                    record_s,
                } => {
                    check_u(*airspeed_mps)?;
                    check_dur("settle_s", *settle_s, 0.0)?;
                    check_dur("record_s", *record_s, 1.0 / TICK_HZ)?;
                    segments.push(Segment {
                        point_index: i,
                        label: format!("static {airspeed_mps} m/s"),
                        airspeed_mps: Some(*airspeed_mps),
                        support: support.clone(),
                        theta0_deg: *theta0_deg,
                        excitation: Excitation::Off,
                        settle_ticks: ticks(*settle_s),
                        record_ticks: ticks(*record_s).max(1),
                        prompt: None,
                        clearance: None,
                    });
                }
                PointKind::Harmonic {
                    airspeed_mps,
                    frequencies_hz,
                    settle_s,
                    record_s,
                } => {
                    check_u(*airspeed_mps)?;
                    check_dur("settle_s", *settle_s, 0.0)?;
                    check_dur("record_s", *record_s, 1.0 / TICK_HZ)?;
                    if frequencies_hz.is_empty() {
                        return Err(bad(
                            i,
                            "frequencies_hz",
                            "[]".into(),
                            "at least one gust frequency",
                        ));
                    }
                    for f in frequencies_hz {
                        if !(f.is_finite() && *f > 0.0 && *f <= 60.0) {
                            return Err(bad(
                                i,
                                "frequencies_hz",
                                f.to_string(),
                                "gust frequencies in (0, 60] Hz",
                            ));
                        }
                        segments.push(Segment {
                            label: format!("harmonic {f} Hz at {airspeed_mps} m/s"),
                            ..dwell(
                                i,
                                *airspeed_mps,
                                *f,
                                support,
                                *theta0_deg,
                                *settle_s,
                                *record_s,
                            )
                        });
                    }
                }
                PointKind::Sweep {
                    airspeed_mps,
                    f1_hz,
                    f2_hz,
                    period_s,
                    repeats,
                } => {
                    check_u(*airspeed_mps)?;
                    check_dur("period_s", *period_s, 0.5)?;
                    for (key, f) in [("f1_hz", *f1_hz), ("f2_hz", *f2_hz)] {
                        if !(f.is_finite() && (0.0..=60.0).contains(&f)) {
                            return Err(bad(i, key, f.to_string(), "a frequency in [0, 60] Hz"));
                        }
                    }
                    if !(1..=1000).contains(repeats) {
                        return Err(bad(
                            i,
                            "repeats",
                            repeats.to_string(),
                            "1 to 1000 sweep periods",
                        ));
                    }
                    segments.push(Segment {
                        point_index: i,
                        label: format!("sweep {f1_hz}-{f2_hz} Hz at {airspeed_mps} m/s"),
                        airspeed_mps: Some(*airspeed_mps),
                        support: support.clone(),
                        theta0_deg: *theta0_deg,
                        excitation: Excitation::Sweep {
                            f1_hz: *f1_hz,
                            f2_hz: *f2_hz,
                            period_s: *period_s,
                        },
                        settle_ticks: 0,
                        record_ticks: ticks(*period_s) * u64::from(*repeats),
                        prompt: None,
                        clearance: None,
                    });
                }
                PointKind::GustCalibration {
                    airspeeds_mps,
                    frequencies_hz,
                    settle_s,
                    record_s,
                } => {
                    check_dur("settle_s", *settle_s, 0.0)?;
                    check_dur("record_s", *record_s, 1.0)?;
                    if airspeeds_mps.is_empty() {
                        return Err(bad(
                            i,
                            "airspeeds_mps",
                            "[]".into(),
                            "at least one airspeed",
                        ));
                    }
                    if frequencies_hz.len() < 2 {
                        return Err(bad(
                            i,
                            "frequencies_hz",
                            format!("{frequencies_hz:?}"),
                            "at least two gust frequencies (the convection delay is a phase slope)",
                        ));
                    }
                    for u in airspeeds_mps {
                        check_u(*u)?;
                    }
                    for f in frequencies_hz {
                        if !(f.is_finite() && *f > 0.0 && *f <= 60.0) {
                            return Err(bad(
                                i,
                                "frequencies_hz",
                                f.to_string(),
                                "gust frequencies in (0, 60] Hz",
                            ));
                        }
                    }
                    // Named as harmonic dwells: every reader of a session treats them as such.
                    for u in airspeeds_mps {
                        for f in frequencies_hz {
                            segments.push(Segment {
                                label: format!("harmonic {f} Hz at {u} m/s (gust calibration)"),
                                ..dwell(i, *u, *f, support, *theta0_deg, *settle_s, *record_s)
                            });
                        }
                    }
                }
                PointKind::Clearance {
                    start_airspeed_mps,
                    max_airspeed_mps,
                    step_mps,
                    min_step_mps,
                    f1_hz,
                    f2_hz,
                    period_s,
                    settle_periods,
                    record_periods,
                    band_low_hz,
                    band_high_hz,
                } => {
                    segments.push(clearance_segment(
                        i,
                        &ClearancePoint {
                            start_airspeed_mps: *start_airspeed_mps,
                            max_airspeed_mps: *max_airspeed_mps,
                            step_mps: *step_mps,
                            min_step_mps: *min_step_mps,
                            support: support.clone(),
                            theta0_deg: *theta0_deg,
                            f1_hz: *f1_hz,
                            f2_hz: *f2_hz,
                            period_s: *period_s,
                            settle_periods: *settle_periods,
                            record_periods: *record_periods,
                            band_low_hz: band_low_hz.unwrap_or(*f1_hz),
                            band_high_hz: band_high_hz.unwrap_or(*f2_hz),
                        },
                        &bad,
                    )?);
                }
                PointKind::Hold { duration_s, prompt } => {
                    check_dur("duration_s", *duration_s, 0.0)?;
                    segments.push(Segment {
                        point_index: i,
                        label: prompt.clone().unwrap_or_else(|| "hold".into()),
                        airspeed_mps: None,
                        support: None,
                        theta0_deg: 0.0,
                        excitation: Excitation::Off,
                        settle_ticks: 0,
                        record_ticks: ticks(*duration_s),
                        prompt: prompt.clone(),
                        clearance: None,
                    });
                }
            }
        }
        Ok(Self {
            file: file.to_string(),
            header: pf.plan,
            segments: with_hardware_prompts(segments),
        })
    }

    /// For a tunnel whose speed the operator sets: a prompt before every point whose airspeed
    /// differs from the one before (and before the first), unless the plan pauses there.
    #[must_use]
    pub fn with_airspeed_prompts(mut self) -> Self {
        let mut out = Vec::with_capacity(self.segments.len() + 4);
        let mut last: Option<f64> = None;
        for s in self.segments {
            if let Some(u) = s.airspeed_mps {
                if last.is_none_or(|l| (l - u).abs() > 1e-9)
                    && out.last().is_none_or(|p: &Segment| p.prompt.is_none())
                {
                    out.push(prompt_segment(
                        s.point_index,
                        format!("set the tunnel to {u} m/s, then resume"),
                    ));
                }
                last = Some(u);
            }
            out.push(s);
        }
        self.segments = out;
        self
    }

    /// The (support, root pitch) each segment runs at: a point that names no support keeps
    /// the one before it; holds keep the configuration they are in.
    pub fn configurations(&self) -> Vec<(Option<String>, f64)> {
        let mut current: (Option<String>, f64) = (None, 0.0);
        let mut seen = false;
        self.segments
            .iter()
            .map(|s| {
                if s.airspeed_mps.is_some() {
                    if s.support.is_some() || !seen {
                        current.0 = s.support.clone().or(current.0.take());
                    }
                    current.1 = s.theta0_deg;
                    seen = true;
                }
                current.clone()
            })
            .collect()
    }

    /// Rig time the plan needs when every wait is immediate (a clearance at its most steps).
    pub fn nominal_duration_s(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| {
                let steps = match (&s.clearance, s.airspeed_mps) {
                    (Some(c), Some(u)) => c.max_steps(u),
                    _ => 1,
                };
                (steps * (s.settle_ticks + s.record_ticks)) as f64 / TICK_HZ
            })
            .sum()
    }
}

/// A harmonic dwell of point `i` (its label is the caller's).
fn dwell(
    i: usize,
    airspeed_mps: f64,
    frequency_hz: f64,
    support: &Option<String>,
    theta0_deg: f64,
    settle_s: f64,
    record_s: f64,
) -> Segment {
    Segment {
        point_index: i,
        label: String::new(),
        airspeed_mps: Some(airspeed_mps),
        support: support.clone(),
        theta0_deg,
        excitation: Excitation::Harmonic { frequency_hz },
        settle_ticks: ticks(settle_s),
        record_ticks: ticks(record_s).max(1),
        prompt: None,
        clearance: None,
    }
}

/// A clearance point's keys, with the band defaults applied.
struct ClearancePoint {
    start_airspeed_mps: f64,
    max_airspeed_mps: f64,
    step_mps: f64,
    min_step_mps: f64,
    support: Option<String>,
    theta0_deg: f64,
    f1_hz: f64,
    f2_hz: f64,
    period_s: f64,
    settle_periods: u32,
    record_periods: u32,
    band_low_hz: f64,
    band_high_hz: f64,
}

fn clearance_segment(
    i: usize,
    c: &ClearancePoint,
    bad: &dyn Fn(usize, &'static str, String, &str) -> PlanError,
) -> Result<Segment, PlanError> {
    for (key, u) in [
        ("start_airspeed_mps", c.start_airspeed_mps),
        ("max_airspeed_mps", c.max_airspeed_mps),
    ] {
        if !(u.is_finite() && u > 0.0 && u <= 89.3) {
            return Err(bad(
                i,
                key,
                u.to_string(),
                "an airspeed in (0, 89.3] m/s (the tunnel's maximum)",
            ));
        }
    }
    if c.max_airspeed_mps <= c.start_airspeed_mps {
        return Err(bad(
            i,
            "max_airspeed_mps",
            c.max_airspeed_mps.to_string(),
            &format!(
                "a ceiling above start_airspeed_mps = {}",
                c.start_airspeed_mps
            ),
        ));
    }
    if !(c.min_step_mps.is_finite() && c.min_step_mps >= 0.1 && c.min_step_mps <= 10.0) {
        return Err(bad(
            i,
            "min_step_mps",
            c.min_step_mps.to_string(),
            "a minimum step in [0.1, 10] m/s",
        ));
    }
    if !(c.step_mps.is_finite() && c.step_mps >= c.min_step_mps && c.step_mps <= 20.0) {
        return Err(bad(
            i,
            "step_mps",
            c.step_mps.to_string(),
            &format!("a step in [min_step_mps = {}, 20] m/s", c.min_step_mps),
        ));
    }
    if !(c.theta0_deg.is_finite() && c.theta0_deg.abs() <= 10.0) {
        return Err(bad(
            i,
            "theta0_deg",
            c.theta0_deg.to_string(),
            "a root pitch within +-10 deg",
        ));
    }
    if !(c.period_s.is_finite() && (0.5..=600.0).contains(&c.period_s)) {
        return Err(bad(
            i,
            "period_s",
            c.period_s.to_string(),
            "a sweep period in [0.5, 600] s",
        ));
    }
    for (key, f) in [("f1_hz", c.f1_hz), ("f2_hz", c.f2_hz)] {
        if !(f.is_finite() && (0.0..=60.0).contains(&f)) {
            return Err(bad(i, key, f.to_string(), "a frequency in [0, 60] Hz"));
        }
    }
    // The generator's gust has a second harmonic (a2 at twice the gust frequency), so a sweep
    // excites [lo, hi] with a1 and [2 lo, 2 hi] with a2; a band may lie in either, or across
    // both where they meet.
    let (lo, hi) = (c.f1_hz.min(c.f2_hz), c.f1_hz.max(c.f2_hz));
    let top = 2.0 * hi;
    if !(c.band_low_hz.is_finite() && c.band_low_hz >= lo && c.band_low_hz < c.band_high_hz) {
        return Err(bad(
            i,
            "band_low_hz",
            c.band_low_hz.to_string(),
            &format!("the identification band's lower edge, in [{lo}, band_high_hz) Hz"),
        ));
    }
    if !(c.band_high_hz.is_finite() && c.band_high_hz <= top) {
        return Err(bad(
            i,
            "band_high_hz",
            c.band_high_hz.to_string(),
            &format!(
                "the identification band's upper edge, at most {top} Hz (the second harmonic of the sweep's {hi} Hz)"
            ),
        ));
    }
    let gap = (hi, 2.0 * lo);
    if gap.0 < gap.1 && c.band_low_hz < gap.1 && c.band_high_hz > gap.0 {
        return Err(bad(
            i,
            "band_low_hz",
            c.band_low_hz.to_string(),
            &format!(
                "a band inside the sweep's [{lo}, {hi}] Hz or its second harmonic's [{}, {top}] Hz; \
                 the gust has no content between {} and {} Hz",
                gap.1, gap.0, gap.1
            ),
        ));
    }
    if !(1..=100).contains(&c.settle_periods) {
        return Err(bad(
            i,
            "settle_periods",
            c.settle_periods.to_string(),
            "1 to 100 sweep periods (the response must settle after each speed change)",
        ));
    }
    if !(2..=100).contains(&c.record_periods) {
        return Err(bad(
            i,
            "record_periods",
            c.record_periods.to_string(),
            "2 to 100 sweep periods (the identification averages at least two)",
        ));
    }
    let period_ticks = ticks(c.period_s);
    Ok(Segment {
        point_index: i,
        label: format!(
            "clearance {}-{} m/s, sweep {}-{} Hz",
            c.start_airspeed_mps, c.max_airspeed_mps, c.f1_hz, c.f2_hz
        ),
        airspeed_mps: Some(c.start_airspeed_mps),
        support: c.support.clone(),
        theta0_deg: c.theta0_deg,
        excitation: Excitation::Sweep {
            f1_hz: c.f1_hz,
            f2_hz: c.f2_hz,
            period_s: c.period_s,
        },
        settle_ticks: period_ticks * u64::from(c.settle_periods),
        record_ticks: period_ticks * u64::from(c.record_periods),
        prompt: None,
        clearance: Some(ClearanceSpec {
            max_airspeed_mps: c.max_airspeed_mps,
            step_mps: c.step_mps,
            min_step_mps: c.min_step_mps,
            band_low_hz: c.band_low_hz,
            band_high_hz: c.band_high_hz,
            period_ticks,
        }),
    })
}

/// An operator prompt the plan inserts before point `point_index`: the plan holds until
/// resumed, then records one tick.
fn prompt_segment(point_index: usize, text: String) -> Segment {
    Segment {
        point_index,
        label: text.clone(),
        airspeed_mps: None,
        support: None,
        theta0_deg: 0.0,
        excitation: Excitation::Off,
        settle_ticks: 0,
        record_ticks: 1,
        prompt: Some(text),
        clearance: None,
    }
}

/// A change of support or root pitch between points is a hardware change: the plan pauses
/// for the operator before the point that needs it, unless it already pauses there.
fn with_hardware_prompts(segments: Vec<Segment>) -> Vec<Segment> {
    let mut out = Vec::with_capacity(segments.len() + 2);
    let mut current: Option<(Option<String>, f64)> = None;
    for s in segments {
        if s.airspeed_mps.is_some() {
            let support = s
                .support
                .clone()
                .or_else(|| current.as_ref().and_then(|c| c.0.clone()));
            let want = (support, s.theta0_deg);
            if let Some(prev) = &current
                && *prev != want
                && out.last().is_none_or(|p: &Segment| p.prompt.is_none())
            {
                let text = format!(
                    "hardware change: set the support to {} and the root pitch to {} deg, \
                     then resume",
                    want.0.as_deref().unwrap_or("the default"),
                    want.1
                );
                out.push(prompt_segment(s.point_index, text));
            }
            current = Some(want);
        }
        out.push(s);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clearance_band(f1: f64, f2: f64, lo: f64, hi: f64) -> Result<TestPlan, PlanError> {
        let t = format!(
            "[plan]\nname = \"c\"\n[[point]]\nkind = \"clearance\"\nstart_airspeed_mps = 20.0\n\
             max_airspeed_mps = 30.0\nf1_hz = {f1}\nf2_hz = {f2}\nperiod_s = 4.0\n\
             settle_periods = 1\nrecord_periods = 4\nband_low_hz = {lo}\nband_high_hz = {hi}\n"
        );
        TestPlan::from_toml_str(&t, "c.toml")
    }

    #[test]
    fn a_clearance_band_lies_where_the_gust_or_its_second_harmonic_excites() {
        // The fundamental's own band, the second harmonic's, and across both where they meet.
        assert!(clearance_band(15.0, 38.0, 18.0, 36.0).is_ok());
        assert!(clearance_band(8.0, 19.0, 18.0, 36.0).is_ok());
        assert!(clearance_band(8.0, 19.0, 10.0, 36.0).is_ok());
        // Past twice the sweep's top, or in the gap between 12 Hz and 2 x 10 Hz.
        let e = clearance_band(8.0, 19.0, 18.0, 39.0).expect_err("above 2 f2");
        assert!(e.to_string().contains("band_high_hz"), "{e}");
        assert!(e.to_string().contains("38"), "{e}");
        let e = clearance_band(10.0, 12.0, 11.0, 22.0).expect_err("gap");
        assert!(
            e.to_string().contains("no content between 12 and 20 Hz"),
            "{e}"
        );
        assert!(clearance_band(10.0, 12.0, 20.0, 24.0).is_ok());
    }

    #[test]
    fn an_operator_run_tunnel_pauses_at_each_airspeed_change() {
        let t = "[plan]\nname = \"t\"\n\
                 [[point]]\nkind = \"static\"\nairspeed_mps = 18.5\nrecord_s = 1.0\n\
                 [[point]]\nkind = \"static\"\nairspeed_mps = 18.5\nrecord_s = 1.0\n\
                 [[point]]\nkind = \"static\"\nairspeed_mps = 25.0\nrecord_s = 1.0\n";
        let p = TestPlan::from_toml_str(t, "t.toml")
            .expect("valid")
            .with_airspeed_prompts();
        let prompts: Vec<&str> = p
            .segments
            .iter()
            .filter_map(|s| s.prompt.as_deref())
            .collect();
        assert_eq!(
            prompts,
            [
                "set the tunnel to 18.5 m/s, then resume",
                "set the tunnel to 25 m/s, then resume"
            ]
        );
    }

    #[test]
    fn a_change_of_support_or_pitch_pauses_for_the_operator() {
        let t = r#"
[plan]
name = "t"
[[point]]
kind = "static"
airspeed_mps = 18.5
support = "a"
record_s = 1.0
[[point]]
kind = "static"
airspeed_mps = 18.5
record_s = 1.0
[[point]]
kind = "static"
airspeed_mps = 18.5
theta0_deg = 1.0
record_s = 1.0
[[point]]
kind = "hold"
duration_s = 0.5
prompt = "fit the stiff support"
[[point]]
kind = "static"
airspeed_mps = 18.5
support = "b"
theta0_deg = 1.0
record_s = 1.0
"#;
        let p = TestPlan::from_toml_str(t, "t.toml").expect("valid");
        let prompts: Vec<(usize, &str)> = p
            .segments
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.prompt.as_deref().map(|t| (i, t)))
            .collect();
        // Point 1 keeps support a (no change); point 2 changes the pitch (inserted prompt);
        // point 4 changes the support after the plan's own prompt (none inserted).
        assert_eq!(prompts.len(), 2, "{prompts:?}");
        assert_eq!(prompts[0].0, 2);
        assert!(prompts[0].1.contains("root pitch to 1 deg"), "{prompts:?}");
        assert_eq!(prompts[1].1, "fit the stiff support");
        let c = p.configurations();
        assert_eq!(c[0], (Some("a".into()), 0.0));
        assert_eq!(c[1], (Some("a".into()), 0.0));
        assert_eq!(c[3], (Some("a".into()), 1.0));
        assert_eq!(c[5], (Some("b".into()), 1.0));
    }

    #[test]
    fn a_gust_calibration_is_a_dwell_per_airspeed_and_frequency() {
        let t = "[plan]\nname = \"g\"\n[[point]]\nkind = \"gust_calibration\"\n\
                 airspeeds_mps = [18.5, 25.0]\nfrequencies_hz = [5.0, 10.0, 20.0]\n\
                 settle_s = 1.0\nrecord_s = 4.0\n";
        let p = TestPlan::from_toml_str(t, "g.toml").expect("valid");
        assert_eq!(p.segments.len(), 6);
        assert_eq!(p.segments[4].airspeed_mps, Some(25.0));
        assert_eq!(
            p.segments[4].excitation,
            Excitation::Harmonic { frequency_hz: 10.0 }
        );
        assert!(p.segments[4].label.starts_with("harmonic 10 Hz at 25 m/s"));
        let e = TestPlan::from_toml_str(&t.replace("[5.0, 10.0, 20.0]", "[5.0]"), "g.toml")
            .expect_err("one frequency");
        assert!(e.to_string().contains("point[0].frequencies_hz"), "{e}");
        let e = TestPlan::from_toml_str(&t.replace("[18.5, 25.0]", "[18.5, 120.0]"), "g.toml")
            .expect_err("speed");
        assert!(e.to_string().contains("point[0].airspeed_mps = 120"), "{e}");
    }

    #[test]
    fn expands_harmonic_lists_and_names_bad_keys() {
        let t = r#"
[plan]
name = "t"
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [2.0, 12.5]
settle_s = 1.0
record_s = 4.0
[[point]]
kind = "sweep"
airspeed_mps = 25.0
f1_hz = 0.0
f2_hz = 40.0
period_s = 4.0
repeats = 2
"#;
        let p = TestPlan::from_toml_str(t, "t.toml").expect("valid");
        assert_eq!(p.segments.len(), 3);
        assert_eq!(p.segments[0].record_ticks, 1024);
        assert_eq!(p.segments[2].record_ticks, 2048);
        let e = TestPlan::from_toml_str(&t.replace("12.5", "-3.0"), "t.toml").expect_err("bad f");
        assert!(
            e.to_string().contains("point[0].frequencies_hz = -3"),
            "{e}"
        );
        let e = TestPlan::from_toml_str(
            &t.replace("repeats = 2", "repeats = 2\nbogus = 1"),
            "t.toml",
        )
        .expect_err("unknown key");
        assert!(e.to_string().contains("bogus"), "{e}");
        let e = TestPlan::from_toml_str(
            &t.replace("airspeed_mps = 25.0", "airspeed_mps = 250.0"),
            "t.toml",
        )
        .expect_err("speed");
        assert!(e.to_string().contains("point[1].airspeed_mps = 250"), "{e}");
    }

    /// Every measuring kind reads the one header (support, root pitch); a bad key names its
    /// point and line, and the header's keys are refused on a hold.
    #[test]
    fn one_header_for_every_kind_and_errors_name_point_and_line() {
        let kinds = [
            "kind = \"static\"\nairspeed_mps = 10.0\nrecord_s = 1.0",
            "kind = \"harmonic\"\nairspeed_mps = 18.5\nfrequencies_hz = [8.0]\nsettle_s = 1.0\nrecord_s = 1.0",
            "kind = \"sweep\"\nairspeed_mps = 25.0\nf1_hz = 1.0\nf2_hz = 30.0\nperiod_s = 4.0\nrepeats = 1",
            "kind = \"gust_calibration\"\nairspeeds_mps = [18.5]\nfrequencies_hz = [4.0, 8.0]\nsettle_s = 1.0\nrecord_s = 1.0",
            "kind = \"clearance\"\nstart_airspeed_mps = 20.0\nmax_airspeed_mps = 30.0\nf1_hz = 20.0\nf2_hz = 35.0\nperiod_s = 4.0",
        ];
        for k in kinds {
            let t = format!(
                "[plan]\nname = \"t\"\n[[point]]\n{k}\nsupport = \"l-9.7cm\"\ntheta0_deg = 1.5\n"
            );
            let p = TestPlan::from_toml_str(&t, "t.toml").unwrap_or_else(|e| panic!("{k}: {e}"));
            for s in &p.segments {
                if s.airspeed_mps.is_some() {
                    assert_eq!(s.support.as_deref(), Some("l-9.7cm"), "{k}");
                    assert_eq!(s.theta0_deg, 1.5, "{k}");
                }
            }
            let e = TestPlan::from_toml_str(&t.replace("1.5", "11.0"), "t.toml")
                .expect_err("pitch out of range");
            assert!(
                e.to_string().contains("point[0].theta0_deg = 11"),
                "{k}: {e}"
            );
        }
        let two = "[plan]\nname = \"t\"\n\n[[point]]\nkind = \"static\"\nairspeed_mps = 10.0\nrecord_s = 1.0\n\n[[point]]\nkind = \"static\"\nairspeed_mps = 12.0\nrecord_s = 1.0\nsuport = \"l-9.7cm\"\n";
        let e = TestPlan::from_toml_str(two, "t.toml").expect_err("misspelt");
        let msg = e.to_string();
        assert!(msg.contains("point[1] (line 9)"), "{msg}");
        assert!(msg.contains("unknown field `suport`"), "{msg}");
        assert!(msg.contains("`support`, `theta0_deg`"), "{msg}");
        let e = TestPlan::from_toml_str(
            &two.replace("suport = \"l-9.7cm\"", "theta0_deg = \"one\""),
            "t.toml",
        )
        .expect_err("not a number");
        assert!(e.to_string().contains("in `theta0_deg`"), "{e}");
        let hold = "[plan]\nname = \"t\"\n[[point]]\nkind = \"hold\"\nduration_s = 1.0\ntheta0_deg = 2.0\n";
        let e = TestPlan::from_toml_str(hold, "t.toml").expect_err("hold with a pitch");
        assert!(
            e.to_string().contains("a hold point takes no theta0_deg"),
            "{e}"
        );
    }
}
