//! The report's figures, built from the loaded session.

use gustrig_model::signal::{amplitude_spectrum, averaged_psd, detrend_mean};

use super::data::{Kind, N, Point, Session};
use super::figure::{Figure, Panel, Series, Style, wide_csv};

/// Sweep PSDs use the paper's 1024-point segments (4 s at 256 Hz: one sweep period).
pub const PSD_SEGMENT: usize = 1024;

#[derive(Debug)]
pub struct Built {
    pub figure: Figure,
    pub csv: String,
    pub caption: String,
}

fn channel_name(s: &Session, i: usize) -> String {
    s.points
        .iter()
        .find_map(|p| p.result.channels.get(i).map(|c| c.channel.clone()))
        .unwrap_or_else(|| format!("channel {i}"))
}

/// SI unit from the channel-name suffix (`_m`, `_mps2`, `_rad`).
pub(crate) fn unit(name: &str) -> &'static str {
    if name.ends_with("_mps2") {
        "m/s²"
    } else if name.ends_with("_rad") {
        "rad"
    } else if name.ends_with("_m") {
        "m"
    } else {
        ""
    }
}

/// The model's continuous frequency response at a session's harmonic condition, drawn under
/// the measured points: resonances between test frequencies show. Per channel name (SI), the
/// RMS at each frequency.
#[derive(Debug, Clone)]
pub struct ModelCurve {
    pub label: String,
    pub frequency_hz: Vec<f64>,
    pub channels: Vec<(String, Vec<f64>)>,
}

pub fn build(s: &Session) -> Vec<Built> {
    build_with_curve(s, None)
}

/// The figures, the frequency response with `curve` under its points when given.
pub fn build_with_curve(s: &Session, curve: Option<&ModelCurve>) -> Vec<Built> {
    let mut out = Vec::new();
    if !s.points.is_empty() {
        out.push(point_rms(s));
        out.push(point_ratio(s));
    }
    if s.points.iter().any(|p| p.kind == Kind::Harmonic) {
        out.push(frequency_response(s, curve));
    }
    for p in &s.points {
        match p.kind {
            Kind::Harmonic if !p.window.measured[0].is_empty() => {
                out.push(time_history(s, p));
                out.push(spectrum(s, p));
            }
            Kind::Sweep if p.window.measured[0].len() >= PSD_SEGMENT => out.push(psd(s, p)),
            _ => {}
        }
    }
    out.extend(super::flutter::figures(
        &s.clearance,
        s.air_density_kg_per_m3,
    ));
    out.extend(super::gust_cal::figures(s));
    out
}

/// One row per point and channel, straight from /controller/point_results.
fn results_csv(points: &[&Point]) -> String {
    let mut csv = String::from(
        "segment,label,kind,gust_frequency_hz,airspeed_mps,samples,channel,measured_rms,predicted_rms,ratio\n",
    );
    for p in points {
        let r = &p.result;
        for c in &r.channels {
            csv.push_str(&format!(
                "{},\"{}\",{},{},{},{},{},{:e},{:e},{}\n",
                r.segment,
                r.label.replace('"', "'"),
                p.kind.name(),
                r.gust_frequency_hz,
                r.airspeed_mps,
                r.samples,
                c.channel,
                c.measured_rms,
                c.predicted_rms,
                c.ratio.map(|v| format!("{v:e}")).unwrap_or_default()
            ));
        }
    }
    csv
}

fn rms_of(p: &Point, i: usize) -> (f64, f64) {
    p.result
        .channels
        .get(i)
        .map(|c| (c.measured_rms, c.predicted_rms))
        .unwrap_or((f64::NAN, f64::NAN))
}

/// A point's name on a categorical axis: short enough for five across a panel.
fn point_category(i: usize, p: &Point) -> String {
    let r = &p.result;
    match p.kind {
        Kind::Static => format!("{} static {:.1} m/s", i + 1, r.airspeed_mps),
        Kind::Harmonic => format!(
            "{} {} Hz {:.1} m/s",
            i + 1,
            tick_label_plain(r.gust_frequency_hz),
            r.airspeed_mps
        ),
        Kind::Sweep => format!("{} sweep {:.1} m/s", i + 1, r.airspeed_mps),
    }
}

fn tick_label_plain(f: f64) -> String {
    let s = format!("{f:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The points in plan order, their x positions and their labels: the categorical axis of the
/// per-point figures.
fn point_axis(s: &Session) -> (Vec<&Point>, Vec<f64>, Vec<String>) {
    let pts: Vec<&Point> = s.points.iter().collect();
    let x = (0..pts.len()).map(|i| i as f64).collect();
    let categories = pts
        .iter()
        .enumerate()
        .map(|(i, p)| point_category(i, p))
        .collect();
    (pts, x, categories)
}

fn point_rms(s: &Session) -> Built {
    let (pts, x, categories) = point_axis(s);
    let panels = (0..N)
        .map(|i| {
            let name = channel_name(s, i);
            let (m, p): (Vec<f64>, Vec<f64>) = pts.iter().map(|q| rms_of(q, i)).unzip();
            Panel {
                title: format!("{name} RMS"),
                x_label: "point (order in the plan)".into(),
                y_label: format!("RMS [{}]", unit(&name)),
                log_y: true,
                x_categories: categories.clone(),
                series: vec![
                    Series {
                        name: "test".into(),
                        x: x.clone(),
                        y: m,
                        style: Style::Markers,
                        colour: 0,
                    },
                    Series {
                        name: "theory".into(),
                        x: x.clone(),
                        y: p,
                        style: Style::Markers,
                        colour: 1,
                    },
                ],
            }
        })
        .collect();
    Built {
        figure: Figure {
            stem: "point_rms".into(),
            title: "Measured vs predicted RMS per point".into(),
            panels,
        },
        csv: results_csv(&pts),
        caption:
            "RMS about the record mean per point and channel (test: measured, theory: predicted)"
                .into(),
    }
}

/// How far test may sit from theory before a point is flagged: ±25 % on an RMS, the scatter
/// the paper's own theory-test comparisons of gust response show away from resonance.
pub const RATIO_TOLERANCE: f64 = 0.25;

/// Whether a measured/predicted ratio lies outside the tolerance band (1 / (1 + tol), 1 + tol).
pub fn ratio_outside(r: f64) -> bool {
    r.is_finite() && !(1.0 / (1.0 + RATIO_TOLERANCE)..=1.0 + RATIO_TOLERANCE).contains(&r)
}

/// Measured over predicted RMS per point and channel, on a log axis with the tolerance band;
/// the points outside it in their own series, so a reader sees at once where the model and
/// the wing part. A point whose prediction is zero (a static point's RMS) has no ratio.
fn point_ratio(s: &Session) -> Built {
    let (pts, x, categories) = point_axis(s);
    let edge = |v: f64| Series {
        name: if v > 1.0 {
            format!("+{:.0} %", RATIO_TOLERANCE * 100.0)
        } else {
            format!("-{:.0} %", (1.0 - v) * 100.0)
        },
        x: vec![-0.5, pts.len() as f64 - 0.5],
        y: vec![v, v],
        style: Style::Line,
        colour: 3,
    };
    let panels = (0..N)
        .map(|i| {
            let name = channel_name(s, i);
            let ratio: Vec<f64> = pts
                .iter()
                .map(|q| {
                    let (m, p) = rms_of(q, i);
                    if p > 0.0 { m / p } else { f64::NAN }
                })
                .collect();
            let flagged: Vec<f64> = ratio
                .iter()
                .map(|r| if ratio_outside(*r) { *r } else { f64::NAN })
                .collect();
            Panel {
                title: format!("{name}: test / theory RMS"),
                x_label: "point (order in the plan)".into(),
                y_label: "measured / predicted".into(),
                log_y: true,
                x_categories: categories.clone(),
                series: vec![
                    edge(1.0 + RATIO_TOLERANCE),
                    edge(1.0 / (1.0 + RATIO_TOLERANCE)),
                    Series {
                        name: "test / theory".into(),
                        x: x.clone(),
                        y: ratio,
                        style: Style::Markers,
                        colour: 0,
                    },
                    Series {
                        name: "outside the band".into(),
                        x: x.clone(),
                        y: flagged,
                        style: Style::Markers,
                        colour: 4,
                    },
                ],
            }
        })
        .collect();
    Built {
        figure: Figure {
            stem: "point_ratio".into(),
            title: "Measured / predicted RMS per point, with the tolerance band".into(),
            panels,
        },
        csv: results_csv(&pts),
        caption: format!(
            "Test over theory RMS per point and channel; the band is ±{:.0} % (1/{:.2} to \
             {:.2}); points outside it are flagged here and in the table",
            RATIO_TOLERANCE * 100.0,
            1.0 + RATIO_TOLERANCE,
            1.0 + RATIO_TOLERANCE
        ),
    }
}

fn frequency_response(s: &Session, curve: Option<&ModelCurve>) -> Built {
    let mut pts: Vec<&Point> = s
        .points
        .iter()
        .filter(|p| p.kind == Kind::Harmonic)
        .collect();
    pts.sort_by(|a, b| {
        a.result
            .gust_frequency_hz
            .total_cmp(&b.result.gust_frequency_hz)
    });
    let f: Vec<f64> = pts.iter().map(|p| p.result.gust_frequency_hz).collect();
    let panels = (0..N)
        .map(|i| {
            let name = channel_name(s, i);
            let (m, p): (Vec<f64>, Vec<f64>) = pts.iter().map(|q| rms_of(q, i)).unzip();
            let mut series = Vec::with_capacity(3);
            if let Some((c, y)) = curve.and_then(|c| {
                c.channels
                    .iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, y)| (c, y))
            }) {
                series.push(Series {
                    name: "model curve".into(),
                    x: c.frequency_hz.clone(),
                    y: y.clone(),
                    style: Style::Line,
                    colour: 3,
                });
            }
            // Under a model curve the dwells' predictions are points: a line through them would
            // read as a response between test frequencies that the curve shows truly.
            series.push(Series {
                name: "theory".into(),
                x: f.clone(),
                y: p,
                style: if curve.is_some() {
                    Style::Markers
                } else {
                    Style::LineMarkers
                },
                colour: 1,
            });
            series.push(Series {
                name: "test".into(),
                x: f.clone(),
                y: m,
                style: Style::Markers,
                colour: 0,
            });
            Panel {
                title: format!("{name} frequency response"),
                x_label: "gust frequency [Hz]".into(),
                y_label: format!("RMS [{}]", unit(&name)),
                log_y: false,
                x_categories: Vec::new(),
                series,
            }
        })
        .collect();
    Built {
        figure: Figure {
            stem: "frequency_response".into(),
            title: "Frequency response: RMS vs gust frequency (harmonic points)".into(),
            panels,
        },
        csv: results_csv(&pts),
        caption: match curve {
            Some(c) => format!(
                "RMS vs gust frequency of the harmonic dwells, theory and test overlaid (paper \
                 Figs. 8, 10, 13), over the {} (grey; frequency_response_model.csv)",
                c.label
            ),
            None => "RMS vs gust frequency of the harmonic dwells, theory and test overlaid \
                     (paper Figs. 8, 10, 13)"
                .into(),
        },
    }
}

/// Panels of test and theory per channel over a common x.
fn overlay(
    s: &Session,
    title: impl Fn(&str) -> String,
    x_label: &str,
    y_label: impl Fn(&str) -> String,
    log_y: bool,
    data: impl Fn(usize) -> (Vec<f64>, Vec<f64>, Vec<f64>),
) -> Vec<Panel> {
    (0..N)
        .map(|i| {
            let name = channel_name(s, i);
            let (x, m, p) = data(i);
            Panel {
                title: title(&name),
                x_label: x_label.into(),
                y_label: y_label(unit(&name)),
                log_y,
                x_categories: Vec::new(),
                series: vec![
                    Series {
                        name: "test".into(),
                        x: x.clone(),
                        y: m,
                        style: Style::Line,
                        colour: 0,
                    },
                    Series {
                        name: "theory".into(),
                        x,
                        y: p,
                        style: Style::Line,
                        colour: 1,
                    },
                ],
            }
        })
        .collect()
}

/// The figure drawn up to `f_max_hz` (the excited band with its harmonics): a spectrum to
/// Nyquist spends most of its width on noise. The CSV keeps every line.
fn band_limited(fig: &Figure, f_max_hz: f64) -> Figure {
    let mut f = fig.clone();
    for p in &mut f.panels {
        for s in &mut p.series {
            let keep: Vec<bool> = s.x.iter().map(|x| *x <= f_max_hz).collect();
            let pick = |v: &[f64]| -> Vec<f64> {
                v.iter()
                    .zip(&keep)
                    .filter(|(_, k)| **k)
                    .map(|(v, _)| *v)
                    .collect()
            };
            s.y = pick(&s.y);
            s.x = pick(&s.x);
        }
        p.x_label = format!("{} (to {f_max_hz:.0} Hz; the CSV has all lines)", p.x_label);
    }
    f
}

/// The band a record excites: its highest gust frequency's second harmonic (the gust has
/// one) with room for the response's, at least 10 Hz, at most Nyquist.
fn excited_band_hz(w: &super::data::Window, fs: f64, multiple: f64) -> f64 {
    let f = w.gust_frequency_hz.iter().copied().fold(0.0, f64::max);
    (multiple * f).max(10.0).min(fs / 2.0)
}

/// The mean is removed, so the DC line is rounding noise that would stretch a log axis over
/// twenty decades.
fn skip_dc(f: Vec<f64>, m: Vec<f64>, p: Vec<f64>) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let tail = |v: Vec<f64>| v.into_iter().skip(1).collect::<Vec<_>>();
    (tail(f), tail(m), tail(p))
}

fn time_history(s: &Session, pt: &Point) -> Built {
    let fs = s.sample_rate_hz;
    let w = &pt.window;
    let panels = overlay(
        s,
        |n| format!("{n} time history"),
        "time in record window [s]",
        |u| format!("[{u}]"),
        false,
        |i| {
            let t = (0..w.measured[i].len()).map(|k| k as f64 / fs).collect();
            (
                t,
                detrend_mean(&w.measured[i]),
                detrend_mean(&w.predicted[i]),
            )
        },
    );
    let figure = Figure {
        stem: format!("point{:02}_time", pt.result.segment),
        title: format!(
            "{}: time history (record window, mean removed)",
            pt.result.label
        ),
        panels,
    };
    let csv = wide_csv(&figure, "time_s");
    // A 4 s record of a 25 Hz dwell is 100 cycles: drawn whole, a solid band. The last few
    // cycles show amplitude, phase and the second harmonic as the paper's figures do.
    let f = pt.result.gust_frequency_hz;
    let record_s = w.measured.first().map_or(0.0, |m| m.len() as f64 / fs);
    let (figure, caption) =
        if pt.kind == Kind::Harmonic && f > 0.0 && record_s * f > 2.0 * SHOWN_CYCLES {
            let span = SHOWN_CYCLES / f;
            (
                last_seconds(&figure, span, record_s),
                format!(
                    "time history, theory and test, the last {SHOWN_CYCLES:.0} cycles of the \
                 {record_s:.2} s record window (the CSV has all of it; paper Figs. 9, 11, 14)"
                ),
            )
        } else {
            (
                figure,
                "time history of the record window, theory and test (paper Figs. 9, 11, 14)".into(),
            )
        };
    Built {
        figure,
        csv,
        caption,
    }
}

/// Cycles of a harmonic dwell a time history shows.
const SHOWN_CYCLES: f64 = 6.0;

/// The figure cut to its last `span_s` seconds; the CSV keeps the whole record.
fn last_seconds(fig: &Figure, span_s: f64, record_s: f64) -> Figure {
    let mut f = fig.clone();
    for p in &mut f.panels {
        for s in &mut p.series {
            let end = s.x.last().copied().unwrap_or(0.0);
            let from = s.x.iter().position(|x| *x >= end - span_s).unwrap_or(0);
            s.x.drain(..from);
            s.y.drain(..from.min(s.y.len()));
        }
        p.x_label = format!(
            "{} (last {span_s:.3} s of {record_s:.2} s; the CSV has all)",
            p.x_label
        );
    }
    f
}

fn spectrum(s: &Session, pt: &Point) -> Built {
    let fs = s.sample_rate_hz;
    let w = &pt.window;
    let panels = overlay(
        s,
        |n| format!("{n} amplitude spectrum"),
        "frequency [Hz]",
        |u| format!("amplitude [{u}]"),
        false,
        |i| {
            let (f, m) = amplitude_spectrum(&detrend_mean(&w.measured[i]), fs);
            let (_, p) = amplitude_spectrum(&detrend_mean(&w.predicted[i]), fs);
            skip_dc(f, m, p)
        },
    );
    let full = Figure {
        stem: format!("point{:02}_fft", pt.result.segment),
        title: format!("{}: FFT of the record window", pt.result.label),
        panels,
    };
    let csv = wide_csv(&full, "frequency_hz");
    Built {
        figure: band_limited(&full, excited_band_hz(w, fs, 4.0)),
        csv,
        caption: "single-sided amplitude spectrum of the record window (paper Figs. 9, 11, 14)"
            .into(),
    }
}

fn psd(s: &Session, pt: &Point) -> Built {
    let fs = s.sample_rate_hz;
    let w = &pt.window;
    let segments = w.measured[0].len() / PSD_SEGMENT;
    let panels = overlay(
        s,
        |n| format!("{n} PSD"),
        "frequency [Hz]",
        |u| {
            // A compound unit squares in parentheses: (m/s²)²/Hz, m²/Hz.
            if u.contains('/') {
                format!("PSD [({u})²/Hz]")
            } else {
                format!("PSD [{u}²/Hz]")
            }
        },
        true,
        |i| {
            let (f, m) = averaged_psd(&w.measured[i], fs, PSD_SEGMENT);
            let (_, p) = averaged_psd(&w.predicted[i], fs, PSD_SEGMENT);
            skip_dc(f, m, p)
        },
    );
    let full = Figure {
        stem: format!("point{:02}_psd", pt.result.segment),
        title: format!(
            "{}: PSD averaged over {segments} segments of {PSD_SEGMENT} points",
            pt.result.label
        ),
        panels,
    };
    let csv = wide_csv(&full, "frequency_hz");
    Built {
        figure: band_limited(&full, excited_band_hz(w, fs, 2.2)),
        csv,
        caption: format!(
            "sweep PSD averaged over {segments} sweep periods, theory and test (paper Figs. 19-25)"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_time_history_is_cut_to_its_last_cycles_and_says_so() {
        let t: Vec<f64> = (0..1024).map(|k| k as f64 / 256.0).collect();
        let fig = Figure {
            stem: "t".into(),
            title: "t".into(),
            panels: vec![Panel {
                title: "p".into(),
                x_label: "time in record window [s]".into(),
                y_label: "[m]".into(),
                log_y: false,
                x_categories: Vec::new(),
                series: vec![Series {
                    name: "test".into(),
                    x: t.clone(),
                    y: t.iter()
                        .map(|x| (2.0 * std::f64::consts::PI * 25.0 * x).sin())
                        .collect(),
                    style: Style::Line,
                    colour: 0,
                }],
            }],
        };
        // Six cycles of 25 Hz: 0.24 s of the 4 s, 62 samples at 256 Hz.
        let cut = last_seconds(&fig, 6.0 / 25.0, 4.0);
        let s = &cut.panels[0].series[0];
        assert_eq!(s.x.len(), s.y.len());
        assert_eq!(s.x.len(), 62);
        assert!((s.x[s.x.len() - 1] - t[1023]).abs() < 1e-12);
        assert!(cut.panels[0].x_label.contains("last 0.240 s of 4.00 s"));
    }
}
