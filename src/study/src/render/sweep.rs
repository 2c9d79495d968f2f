//! Frequency-sweep studies: time histories and PSDs per support (Figs. 19-25) and the RMS over
//! one sweep period against kr (Fig. 26).

use gustrig_model::GustSignal;
use gustrig_model::signal::averaged_psd;
use serde_json::{Map, json};

use super::{Rendered, View, axis_unit, num, split_unit};
use crate::cases::{CaseResult, SweepResult, period_samples};
use crate::findings::{Comparison, spread, strictly_decreasing};
use crate::paper;
use crate::spec::{Case, Sweep};
use crate::{CHANNELS, OUTPUT_RATE_HZ};
use gustrig_report::figure::{Figure, Panel, Series, Style};

const ROOT: usize = 0;
const MIDSPAN: usize = 1;
const TIP: usize = 2;

fn rows<'a>(v: &View<'a>) -> Vec<(f64, &'a SweepResult)> {
    let mut r: Vec<_> = v
        .items
        .iter()
        .filter_map(|(c, r)| match (c, r) {
            (Case::Sweep { kr_n_per_m }, Some(CaseResult::Sweep(s))) => Some((*kr_n_per_m, s)),
            _ => None,
        })
        .collect();
    r.sort_by(|a, b| a.0.total_cmp(&b.0));
    r
}

/// One sweep period of the gust angle, sampled like the responses.
fn gust_period(s: &Sweep) -> Vec<f64> {
    let g = GustSignal::Sweep {
        f1_hz: s.f1_hz,
        f2_hz: s.f2_hz,
        period_s: s.period_s,
        envelope_rad: s.envelope_rad,
    };
    (0..period_samples(s))
        .map(|k| g.eval(k as f64 / OUTPUT_RATE_HZ).0)
        .collect()
}

fn psd_unit(u: &str) -> String {
    format!("{u}_sq_per_hz")
}

/// Frequency of the largest PSD bin above DC (the mean is removed, so the DC bin is noise).
fn psd_peak_hz(psd: &[f64], df: f64) -> Option<f64> {
    psd.iter()
        .enumerate()
        .skip(1)
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k as f64 * df)
}

fn series(name: String, x: Vec<f64>, y: Vec<f64>, colour: usize) -> Series {
    Series {
        name,
        x,
        y,
        style: Style::Line,
        colour,
    }
}

pub fn psd(v: &View, s: &Sweep) -> Rendered {
    let rows = rows(v);
    let seg = period_samples(s);
    let df = OUTPUT_RATE_HZ / seg as f64;
    let gust = gust_period(s);
    let (_, gust_psd) = averaged_psd(&gust, OUTPUT_RATE_HZ, seg);
    let bins = gust_psd.len();
    let freq: Vec<f64> = (0..bins).map(|k| k as f64 * df).collect();
    let time: Vec<f64> = (0..seg).map(|k| k as f64 / OUTPUT_RATE_HZ).collect();

    let mut psd_csv = String::from("frequency_hz,gust_psd_rad_sq_per_hz");
    let mut time_csv = String::from("time_in_period_s,gust_rad");
    for (kr, _) in &rows {
        for c in CHANNELS {
            let (base, u) = split_unit(c);
            psd_csv.push_str(&format!(",{base}_psd_kr{kr}_{}", psd_unit(u)));
            time_csv.push_str(&format!(",{base}_kr{kr}_{u}"));
        }
    }
    psd_csv.push('\n');
    time_csv.push('\n');
    for k in 0..bins {
        psd_csv.push_str(&format!("{},{}", freq[k], num(gust_psd[k])));
        for (_, r) in &rows {
            for c in 0..CHANNELS.len() {
                let v = r.psd.get(c).and_then(|p| p.get(k)).copied();
                psd_csv.push_str(&format!(",{}", v.map(num).unwrap_or_default()));
            }
        }
        psd_csv.push('\n');
    }
    for k in 0..seg {
        time_csv.push_str(&format!("{},{}", time[k], num(gust[k])));
        for (_, r) in &rows {
            for c in 0..CHANNELS.len() {
                let v = r.last_period.get(c).and_then(|p| p.get(k)).copied();
                time_csv.push_str(&format!(",{}", v.map(num).unwrap_or_default()));
            }
        }
        time_csv.push('\n');
    }

    let mut per_kr = Vec::new();
    for (kr, r) in &rows {
        let mut ch = Map::new();
        for (c, name) in CHANNELS.iter().enumerate() {
            ch.insert(
                (*name).into(),
                json!({
                    "psd_peak_hz": r.psd.get(c).and_then(|p| psd_peak_hz(p, df)),
                    "rms_per_period": r.rms_per_period[c],
                }),
            );
        }
        per_kr.push(json!({ "kr_n_per_m": kr, "channels": ch }));
    }
    let peak = |kr_i: usize, c: usize| {
        rows.get(kr_i)
            .and_then(|(_, r)| r.psd.get(c))
            .and_then(|p| psd_peak_hz(p, df))
    };
    let mut comparison = Vec::new();
    if let Some(i) = rows
        .iter()
        .position(|r| paper::is_near(r.0, paper::SOFT_KR_N_PER_M))
    {
        comparison.push(Comparison::number(
            "root displacement PSD maximum, kr = 22.7 N/m",
            "Hz",
            paper::SWEEP_ROOT_PSD_SOFT_HZ,
            peak(i, ROOT),
        ));
    }
    for (i, (kr, _)) in rows.iter().enumerate() {
        for (c, what) in [(MIDSPAN, "mid-span"), (TIP, "tip")] {
            comparison.push(Comparison::number(
                &format!("{what} flap acceleration PSD maximum, kr = {kr} N/m"),
                "Hz",
                paper::SWEEP_FLAP_PSD_HZ,
                peak(i, c),
            ));
        }
    }

    // The plots stop at 1.5 f2, as the paper's stop near the sweep's top frequency; the CSV
    // keeps every bin up to Nyquist.
    let shown = freq
        .iter()
        .take_while(|f| **f <= 1.5 * s.f1_hz.max(s.f2_hz))
        .count()
        .max(2);
    let skip_dc = |v: &[f64]| v.iter().take(shown).skip(1).copied().collect::<Vec<f64>>();
    let kr_series = |c: usize, psd: bool| -> Vec<Series> {
        rows.iter()
            .enumerate()
            .map(|(i, (kr, r))| {
                let name = format!("kr = {kr} N/m");
                if psd {
                    let p = r.psd.get(c).map(|p| skip_dc(p)).unwrap_or_default();
                    series(name, skip_dc(&freq), p, i + 1)
                } else {
                    let y = r.last_period.get(c).cloned().unwrap_or_default();
                    series(name, time.clone(), y, i + 1)
                }
            })
            .collect()
    };
    let panels = |psd: bool| -> Vec<Panel> {
        (0..CHANNELS.len())
            .map(|c| {
                let (_, u) = split_unit(CHANNELS[c]);
                let unit = axis_unit(u);
                Panel {
                    title: format!(
                        "{} {}",
                        CHANNELS[c],
                        if psd { "PSD" } else { "one sweep period" }
                    ),
                    x_label: if psd {
                        "frequency [Hz]"
                    } else {
                        "time in sweep period [s]"
                    }
                    .into(),
                    y_label: if psd {
                        format!("PSD [{unit}^2/Hz]")
                    } else {
                        format!("[{unit}]")
                    },
                    log_y: psd,
                    x_categories: Vec::new(),
                    series: kr_series(c, psd),
                }
            })
            .collect()
    };
    let gust_fig = Figure {
        stem: "sweep_gust".into(),
        title: format!(
            "Frequency-sweep gust at U = {} m/s, {}-{} Hz every {} s (paper Fig. 19)",
            s.airspeed_mps, s.f1_hz, s.f2_hz, s.period_s
        ),
        panels: vec![
            Panel {
                title: "gust angle, one sweep period".into(),
                x_label: "time in sweep period [s]".into(),
                y_label: "gust angle [rad]".into(),
                log_y: false,
                x_categories: Vec::new(),
                series: vec![series("gust".into(), time.clone(), gust.clone(), 0)],
            },
            Panel {
                title: "gust angle PSD".into(),
                x_label: "frequency [Hz]".into(),
                y_label: "PSD [rad^2/Hz]".into(),
                log_y: true,
                x_categories: Vec::new(),
                series: vec![series("gust".into(), skip_dc(&freq), skip_dc(&gust_psd), 0)],
            },
        ],
    };
    Rendered {
        csv: vec![
            ("sweep_psd.csv".into(), psd_csv),
            ("sweep_time.csv".into(), time_csv),
        ],
        figures: vec![
            gust_fig,
            Figure {
                stem: "sweep_psd".into(),
                title: format!(
                    "Sweep response PSD averaged over {} sweep periods (paper Figs. 20b-25b)",
                    s.record_periods
                ),
                panels: panels(true),
            },
            Figure {
                stem: "sweep_time".into(),
                title: "Sweep response over the last sweep period (paper Figs. 20a-25a)".into(),
                panels: panels(false),
            },
        ],
        findings: json!({ "psd_bin_hz": df, "supports": per_kr }),
        comparison,
    }
}

pub fn rms_vs_kr(v: &View, s: &Sweep) -> Rendered {
    let rows = rows(v);
    let mut csv = String::from("kr_n_per_m");
    for c in CHANNELS {
        let (base, u) = split_unit(c);
        csv.push_str(&format!(",{base}_rms_per_period_{u}"));
    }
    csv.push('\n');
    for (kr, r) in &rows {
        csv.push_str(&kr.to_string());
        for v in r.rms_per_period {
            csv.push_str(&format!(",{}", num(v)));
        }
        csv.push('\n');
    }
    let kr: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let rms = |c: usize| {
        rows.iter()
            .map(|r| r.1.rms_per_period[c])
            .collect::<Vec<f64>>()
    };
    let mut per_channel = Map::new();
    for (c, name) in CHANNELS.iter().enumerate() {
        let v = rms(c);
        per_channel.insert(
            (*name).into(),
            json!({
                "decreasing_with_kr": strictly_decreasing(&v),
                "relative_spread": spread(&v),
                "softest_over_stiffest": v.first().zip(v.last()).map(|(a, b)| a / b),
            }),
        );
    }
    let root = rms(ROOT);
    let pct = |c: usize| format!("{:.1} % spread over kr", 100.0 * spread(&rms(c)));
    let comparison = vec![
        Comparison::trend(
            "root RMS over one sweep period vs kr",
            "decreases as kr increases",
            format!(
                "{}; softest/stiffest = {}",
                if strictly_decreasing(&root) {
                    "decreasing"
                } else {
                    "not monotonic"
                },
                root.first()
                    .zip(root.last())
                    .map_or("-".into(), |(a, b)| format!("{:.2}", a / b))
            ),
            root.first().zip(root.last()).map(|(a, b)| a / b),
        ),
        Comparison::trend(
            "mid-span flap acceleration RMS vs kr",
            "almost constant",
            pct(MIDSPAN),
            Some(spread(&rms(MIDSPAN))),
        ),
        Comparison::trend(
            "tip flap acceleration RMS vs kr",
            "almost constant",
            pct(TIP),
            Some(spread(&rms(TIP))),
        ),
    ];
    let panels = (0..CHANNELS.len())
        .map(|c| {
            let (_, u) = split_unit(CHANNELS[c]);
            Panel {
                title: format!("{} RMS over one sweep period", CHANNELS[c]),
                x_label: "root support stiffness kr [N/m]".into(),
                y_label: format!("RMS [{}]", axis_unit(u)),
                log_y: false,
                x_categories: Vec::new(),
                series: vec![Series {
                    name: "theory (this model)".into(),
                    x: kr.clone(),
                    y: rms(c),
                    style: Style::LineMarkers,
                    colour: 1,
                }],
            }
        })
        .collect();
    Rendered {
        csv: vec![("rms_vs_kr.csv".into(), csv)],
        figures: vec![Figure {
            stem: "rms_vs_kr".into(),
            title: format!(
                "Sweep RMS vs root support stiffness, U = {} m/s (paper Fig. 26)",
                s.airspeed_mps
            ),
            panels,
        }],
        findings: json!({ "channels": per_channel }),
        comparison,
    }
}
