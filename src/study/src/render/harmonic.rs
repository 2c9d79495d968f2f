//! Harmonic-gust studies: RMS vs gust frequency per channel (Figs. 8, 10, 13, 15, 17, 18),
//! linear vs nonlinear structure (Fig. 12) and the spanwise gust distribution (Figs. 27-30).

use gustrig_model::SpanDistribution;
use serde_json::{Map, Value, json};

use super::{Rendered, View, axis_unit, num, split_unit};
use crate::CHANNELS;
use crate::cases::{CaseResult, HarmonicResult};
use crate::findings::{Comparison, Peak, largest_in, peaks, short, strictly_increasing};
use crate::paper;
use crate::spec::{Case, Distribution, Harmonic};
use gustrig_report::figure::{Figure, Panel, Series, Style};

const ROOT: usize = 0;
const MIDSPAN: usize = 1;
const TIP: usize = 2;
const LAG: usize = 3;
const TWIST: usize = 4;
/// Half-width of the band around the paper's lag frequency in which Fig. 12b is read.
const LAG_BAND_HZ: f64 = 2.0;

/// Harmonic results by (frequency, linear structure, gust shape), frequency ascending.
fn rows<'a>(v: &View<'a>) -> Vec<(f64, bool, usize, &'a HarmonicResult)> {
    let mut r: Vec<_> = v
        .items
        .iter()
        .filter_map(|(c, r)| match (c, r) {
            (
                Case::Harmonic {
                    frequency_hz,
                    linear_structure,
                    shape,
                },
                Some(CaseResult::Harmonic(h)),
            ) => Some((*frequency_hz, *linear_structure, *shape, h)),
            _ => None,
        })
        .collect();
    r.sort_by(|a, b| a.0.total_cmp(&b.0));
    r
}

fn rms_panels(series: impl Fn(usize) -> Vec<Series>, what: &str) -> Vec<Panel> {
    (0..CHANNELS.len())
        .map(|c| {
            let (_, u) = split_unit(CHANNELS[c]);
            Panel {
                title: format!("{} {what}", CHANNELS[c]),
                x_label: "gust frequency [Hz]".into(),
                y_label: format!("RMS [{}]", axis_unit(u)),
                log_y: false,
                x_categories: Vec::new(),
                series: series(c),
            }
        })
        .collect()
}

fn line(name: &str, x: Vec<f64>, y: Vec<f64>, colour: usize) -> Series {
    Series {
        name: name.into(),
        x,
        y,
        style: Style::LineMarkers,
        colour,
    }
}

fn col(name: &str, stat: &str) -> String {
    let (base, u) = split_unit(name);
    format!("{base}_{stat}_{u}")
}

pub fn frf(v: &View, h: &Harmonic) -> Rendered {
    let rows = rows(v);
    let f: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let mut csv = String::from("frequency_hz,gust_a1_rad,gust_a2_rad");
    for c in CHANNELS {
        let (base, _) = split_unit(c);
        let (_, u) = split_unit(c);
        csv.push_str(&format!(
            ",{},{},{},{base}_dominant_hz,{base}_line_1f_per_gust_{u}_per_rad",
            col(c, "rms"),
            col(c, "line_1f"),
            col(c, "line_2f")
        ));
    }
    csv.push('\n');
    for (fr, _, _, r) in &rows {
        csv.push_str(&format!("{fr},{},{}", num(r.a1_rad), num(r.a2_rad)));
        for c in 0..CHANNELS.len() {
            csv.push_str(&format!(
                ",{},{},{},{},{}",
                num(r.rms[c]),
                num(r.line_1f[c]),
                num(r.line_2f[c]),
                num(r.dominant_hz[c]),
                num(r.line_1f[c] / r.a1_rad)
            ));
        }
        csv.push('\n');
    }
    let rms = |c: usize| rows.iter().map(|r| r.3.rms[c]).collect::<Vec<f64>>();
    let pk: Vec<Vec<Peak>> = (0..CHANNELS.len()).map(|c| peaks(&f, &rms(c))).collect();
    // The response line per unit first-harmonic gust angle: the wing's own transfer function,
    // free of the generator's calibration shape (which rises with frequency).
    let gain = |c: usize| {
        rows.iter()
            .map(|r| r.3.line_1f[c] / r.3.a1_rad)
            .collect::<Vec<f64>>()
    };
    let gain_pk: Vec<Vec<Peak>> = (0..CHANNELS.len()).map(|c| peaks(&f, &gain(c))).collect();
    let mut comparison = Vec::new();
    let soft = paper::is_near(h.kr_n_per_m, paper::SOFT_KR_N_PER_M);
    let stiff = paper::is_near(h.kr_n_per_m, paper::STIFF_KR_N_PER_M);
    if soft {
        comparison.push(Comparison::peak(
            "root displacement resonance (rigid-body-like mode), kr = 22.76 N/m",
            paper::ROOT_PEAK_SOFT_HZ,
            largest_in(&pk[ROOT], 0.0, 5.0),
        ));
        comparison.push(Comparison::peak(
            "root displacement per unit gust angle (1f line / alpha_G1), peak, kr = 22.76 N/m",
            paper::ROOT_PEAK_SOFT_HZ,
            largest_in(&gain_pk[ROOT], 0.0, 5.0),
        ));
    }
    if stiff {
        let low: Vec<Peak> = pk[ROOT]
            .iter()
            .filter(|p| p.frequency_hz <= 15.0)
            .take(2)
            .copied()
            .collect();
        comparison.push(Comparison::peak(
            "largest root displacement peak below 15 Hz (rigid-body-like mode), kr = 487.9 N/m",
            paper::ROOT_PEAK_STIFF_HZ,
            low.first().copied(),
        ));
        comparison.push(Comparison::peak(
            "second root displacement peak below 15 Hz (wing first flap), kr = 487.9 N/m",
            paper::ROOT_SECOND_PEAK_STIFF_HZ,
            low.get(1).copied(),
        ));
    }
    let flap_peak = |c: usize| largest_in(&pk[c], 15.0, 40.0);
    comparison.push(Comparison::peak(
        "mid-span flap acceleration main resonance",
        paper::FLAP_ACCEL_RESONANCE_HZ,
        flap_peak(MIDSPAN),
    ));
    comparison.push(Comparison::peak(
        "tip flap acceleration main resonance",
        paper::FLAP_ACCEL_RESONANCE_HZ,
        flap_peak(TIP),
    ));
    let ratio = flap_peak(MIDSPAN).and_then(|p| {
        let i = f.iter().position(|x| *x == p.grid_frequency_hz)?;
        Some(rows[i].3.rms[MIDSPAN] / rows[i].3.rms[TIP])
    });
    comparison.push(Comparison::trend(
        "mid-span over tip flap acceleration RMS at the main resonance",
        "mid-span larger than tip",
        ratio.map_or("not found".into(), |r| format!("{r:.3}")),
        ratio,
    ));
    // Below 12 Hz the lag peak is the lag mode driven at twice the gust frequency; above,
    // the lag mode itself (with, in this model, a neighbour where the gust's second harmonic
    // meets the torsion mode at twice the frequency).
    comparison.push(Comparison::peak(
        "tip lag acceleration: largest resonance below 12 Hz (theory)",
        paper::LAG_PEAKS_HZ[0],
        largest_in(&pk[LAG], 4.0, 12.0),
    ));
    comparison.push(Comparison::peak(
        "tip lag acceleration: largest resonance in 12-20 Hz (theory)",
        paper::LAG_PEAKS_HZ[1],
        largest_in(&pk[LAG], 12.0, 20.0),
    ));
    comparison.push(Comparison::peak(
        "tip twist main resonance",
        paper::TWIST_RESONANCE_HZ,
        largest_in(&pk[TWIST], 15.0, 40.0),
    ));
    let mut peak_map = Map::new();
    let mut gain_map = Map::new();
    for c in 0..CHANNELS.len() {
        peak_map.insert(
            CHANNELS[c].into(),
            json!(pk[c].iter().take(5).collect::<Vec<_>>()),
        );
        gain_map.insert(
            CHANNELS[c].into(),
            json!(gain_pk[c].iter().take(5).collect::<Vec<_>>()),
        );
    }
    Rendered {
        csv: vec![("frf.csv".into(), csv)],
        figures: vec![Figure {
            stem: "frf".into(),
            title: format!(
                "Harmonic gust response, support {} (kr = {} N/m), U = {} m/s (paper Figs. 8, 10, 13, 15, 17, 18)",
                h.support, h.kr_n_per_m, h.airspeed_mps
            ),
            panels: rms_panels(
                |c| vec![line("theory (this model)", f.clone(), rms(c), 1)],
                "RMS vs gust frequency",
            ),
        }],
        findings: json!({
            "support": h.support,
            "kr_n_per_m": h.kr_n_per_m,
            "rms_peaks": peak_map,
            "line_1f_per_gust_peaks": gain_map,
            "midspan_over_tip_rms_at_flap_resonance": ratio,
        }),
        comparison,
    }
}

pub fn nonlinearity(v: &View, _h: &Harmonic) -> Rendered {
    let rows = rows(v);
    let mut f: Vec<f64> = rows.iter().map(|r| r.0).collect();
    f.dedup();
    let pick = |fr: f64, linear: bool| {
        rows.iter()
            .find(|r| r.0 == fr && r.1 == linear)
            .map(|r| r.3)
    };
    let pairs: Vec<(f64, &HarmonicResult, &HarmonicResult)> = f
        .iter()
        .filter_map(|&fr| Some((fr, pick(fr, false)?, pick(fr, true)?)))
        .collect();
    let mut csv = String::from("frequency_hz");
    for c in CHANNELS {
        let (base, _) = split_unit(c);
        csv.push_str(&format!(
            ",{},{},{base}_rms_relative_difference,{},{}",
            col(c, "rms_nonlinear"),
            col(c, "rms_linear"),
            col(c, "line_2f_nonlinear"),
            col(c, "line_2f_linear")
        ));
    }
    csv.push('\n');
    let rel = |nl: f64, lin: f64| (nl - lin) / lin;
    for (fr, nl, lin) in &pairs {
        csv.push_str(&fr.to_string());
        for c in 0..CHANNELS.len() {
            csv.push_str(&format!(
                ",{},{},{},{},{}",
                num(nl.rms[c]),
                num(lin.rms[c]),
                num(rel(nl.rms[c], lin.rms[c])),
                num(nl.line_2f[c]),
                num(lin.line_2f[c])
            ));
        }
        csv.push('\n');
    }
    let x: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let mut per_channel = Map::new();
    let mut max_diff = [f64::NAN; crate::CHANNELS.len()];
    for (c, slot) in max_diff.iter_mut().enumerate() {
        let d: Vec<f64> = pairs
            .iter()
            .map(|p| rel(p.1.rms[c], p.2.rms[c]).abs())
            .collect();
        let (i, m) =
            d.iter().enumerate().fold(
                (0, f64::NEG_INFINITY),
                |a, (i, v)| if *v > a.1 { (i, *v) } else { a },
            );
        *slot = m;
        per_channel.insert(
            CHANNELS[c].into(),
            json!({
                "max_abs_relative_rms_difference": m,
                "at_frequency_hz": x.get(i),
            }),
        );
    }
    // Around the first lag frequency, where the paper sees the coupling matter: the largest
    // change there (the nonlinearity moves the lag peak, so it is of either sign).
    let lag_peak = pairs
        .iter()
        .filter(|p| (p.0 - paper::LAG1_HZ).abs() <= LAG_BAND_HZ)
        .map(|p| (p.0, rel(p.1.rms[LAG], p.2.rms[LAG])))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
    let pct = |v: f64| format!("{:.2} %", 100.0 * v);
    let comparison = vec![
        Comparison::trend(
            "effect of the structural nonlinearity on the mid-span flap response (largest over the band)",
            "very small",
            pct(max_diff[MIDSPAN]),
            Some(max_diff[MIDSPAN]),
        ),
        Comparison::trend(
            "effect of the structural nonlinearity on the tip twist response (largest over the band)",
            "very small",
            pct(max_diff[TWIST]),
            Some(max_diff[TWIST]),
        ),
        Comparison::trend(
            "effect of the structural nonlinearity on the tip lag response near the lag frequency (largest within 2 Hz of 15.7 Hz)",
            "significant for the lag resonant response at 15.7 Hz",
            lag_peak.map_or(
                "no gust frequency within 2 Hz of 15.7 Hz".into(),
                |(fr, d)| format!("{} at {fr} Hz", pct(d)),
            ),
            lag_peak.map(|p| p.1),
        ),
        Comparison::trend(
            "effect of the structural nonlinearity on the tip lag response (largest over the band)",
            "larger than on flap and twist",
            pct(max_diff[LAG]),
            Some(max_diff[LAG]),
        ),
    ];
    let pair_series = |c: usize| {
        vec![
            line(
                "nonlinear structure",
                x.clone(),
                pairs.iter().map(|p| p.1.rms[c]).collect(),
                1,
            ),
            line(
                "linear structure",
                x.clone(),
                pairs.iter().map(|p| p.2.rms[c]).collect(),
                2,
            ),
        ]
    };
    Rendered {
        csv: vec![("nonlinearity.csv".into(), csv)],
        figures: vec![Figure {
            stem: "nonlinearity".into(),
            title: "Effect of the structural nonlinearity on the harmonic gust response (paper Fig. 12)"
                .into(),
            panels: rms_panels(pair_series, "RMS, linear vs nonlinear structure"),
        }],
        findings: json!({
            "channels": per_channel,
            "lag_resonance": lag_peak.map(|(fr, d)| json!({"frequency_hz": fr, "relative_rms_difference": d})),
        }),
        comparison,
    }
}

fn shape_name(d: &Distribution, shape: usize) -> (String, String) {
    match shape.checked_sub(1).and_then(|i| d.shapes.get(i)) {
        None => ("uniform".into(), "uniform".into()),
        Some(s) => (
            format!("m = {}, sigma = {}", s.center, s.sigma),
            format!("center{}", s.center),
        ),
    }
}

pub fn distribution(v: &View, d: &Distribution) -> Rendered {
    let rows = rows(v);
    let n_shapes = d.shapes.len() + 1;
    let mut f: Vec<f64> = rows.iter().map(|r| r.0).collect();
    f.dedup();
    let get = |fr: f64, s: usize| rows.iter().find(|r| r.0 == fr && r.2 == s).map(|r| r.3);
    let mut csv = String::from("frequency_hz");
    for s in 0..n_shapes {
        let (_, tag) = shape_name(d, s);
        for c in CHANNELS {
            csv.push_str(&format!(",{}", col(c, &format!("rms_{tag}"))));
        }
    }
    csv.push('\n');
    for &fr in &f {
        csv.push_str(&fr.to_string());
        for s in 0..n_shapes {
            for c in 0..CHANNELS.len() {
                csv.push_str(&format!(
                    ",{}",
                    get(fr, s).map(|r| num(r.rms[c])).unwrap_or_default()
                ));
            }
        }
        csv.push('\n');
    }
    let rms = |c: usize, s: usize| -> Vec<f64> {
        f.iter()
            .map(|&fr| get(fr, s).map_or(f64::NAN, |r| r.rms[c]))
            .collect()
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    // Shapes in order of their centre, so "towards the tip" reads left to right.
    let mut order: Vec<usize> = (1..n_shapes).collect();
    order.sort_by(|a, b| d.shapes[a - 1].center.total_cmp(&d.shapes[b - 1].center));
    let mut per_channel = Map::new();
    let mut increasing = Vec::new();
    for (c, name) in CHANNELS.iter().enumerate() {
        let uniform = mean(&rms(c, 0));
        let ratios: Vec<f64> = order.iter().map(|&s| mean(&rms(c, s)) / uniform).collect();
        let peak = |v: Vec<f64>| v.into_iter().fold(f64::NEG_INFINITY, f64::max);
        let uniform_peak = peak(rms(c, 0));
        let peak_ratios: Vec<f64> = order
            .iter()
            .map(|&s| peak(rms(c, s)) / uniform_peak)
            .collect();
        let inc = strictly_increasing(&ratios);
        if inc {
            increasing.push(*name);
        }
        per_channel.insert(
            (*name).into(),
            json!({
                "mean_rms_uniform": uniform,
                "centers": order.iter().map(|&s| d.shapes[s - 1].center).collect::<Vec<_>>(),
                "mean_rms_over_uniform": ratios,
                "peak_rms_over_uniform": peak_ratios,
                "increasing_towards_tip": inc,
            }),
        );
    }
    let tip_ratios = per_channel
        .get(CHANNELS[TIP])
        .map(|v| v["mean_rms_over_uniform"].clone())
        .unwrap_or(Value::Null);
    let comparison = vec![
        Comparison::trend(
            "response as the gust centre moves towards the tip (channels whose band-mean RMS increases with m)",
            "the structural response increases",
            if increasing.is_empty() {
                "none".into()
            } else {
                increasing.join(", ")
            },
            None,
        ),
        Comparison::trend(
            "tip flap acceleration band-mean RMS over the uniform gust's, m ascending",
            "depends significantly on m",
            tip_ratios
                .as_array()
                .map(|v| {
                    v.iter()
                        .filter_map(Value::as_f64)
                        .map(short)
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_default(),
            None,
        ),
    ];
    let (shapes_csv, shapes_fig) = shapes(d);
    let shape_series = |c: usize| {
        (0..n_shapes)
            .map(|s| line(&shape_name(d, s).0, f.clone(), rms(c, s), s))
            .collect()
    };
    Rendered {
        csv: vec![
            ("gust_distribution.csv".into(), csv),
            ("gust_shapes.csv".into(), shapes_csv),
        ],
        figures: vec![
            shapes_fig,
            Figure {
                stem: "gust_distribution".into(),
                title: format!(
                    "Harmonic gust response vs spanwise gust distribution, kr = {} N/m (paper Figs. 28-30)",
                    d.harmonic.kr_n_per_m
                ),
                panels: rms_panels(shape_series, "RMS by gust distribution"),
            },
        ],
        findings: json!({ "channels": per_channel }),
        comparison,
    }
}

/// The spanwise gust shapes as the model applies them (normalised to a strip mean of 1).
fn shapes(d: &Distribution) -> (String, Figure) {
    const POINTS: usize = 101;
    let strips = d.strips.max(1);
    let centres: Vec<f64> = (0..strips)
        .map(|l| (l as f64 + 0.5) / strips as f64)
        .collect();
    let x: Vec<f64> = (0..POINTS)
        .map(|i| i as f64 / (POINTS - 1) as f64)
        .collect();
    let n_shapes = d.shapes.len() + 1;
    let curves: Vec<Vec<f64>> = (0..n_shapes)
        .map(|s| match s.checked_sub(1).and_then(|i| d.shapes.get(i)) {
            None => vec![1.0; POINTS],
            Some(sh) => {
                let dist = SpanDistribution::Normal {
                    center: sh.center,
                    sigma: sh.sigma,
                };
                // The model's normalisation: divide by the strip mean of the raw density.
                let raw = |x: f64| (-(x - sh.center).powi(2) / (2.0 * sh.sigma * sh.sigma)).exp();
                let (w, _) = dist.weights(&centres);
                let scale = w.first().copied().unwrap_or(1.0) / raw(centres[0]);
                x.iter().map(|&xi| raw(xi) * scale).collect()
            }
        })
        .collect();
    let mut csv = String::from("span_fraction");
    for s in 0..n_shapes {
        csv.push_str(&format!(",p_{}", shape_name(d, s).1));
    }
    csv.push('\n');
    for (i, xi) in x.iter().enumerate() {
        csv.push_str(&xi.to_string());
        for c in &curves {
            csv.push_str(&format!(",{}", num(c[i])));
        }
        csv.push('\n');
    }
    let fig = Figure {
        stem: "gust_shapes".into(),
        title: "Spanwise gust distributions, normalised to the uniform gust's mean (paper Fig. 27)"
            .into(),
        panels: vec![Panel {
            title: "p(x)".into(),
            x_label: "span fraction x/L".into(),
            y_label: "gust distribution p(x)".into(),
            log_y: false,
            x_categories: Vec::new(),
            series: curves
                .into_iter()
                .enumerate()
                .map(|(s, y)| Series {
                    name: shape_name(d, s).0,
                    x: x.clone(),
                    y,
                    style: Style::Line,
                    colour: s,
                })
                .collect(),
        }],
    };
    (csv, fig)
}
