//! Studies against the root support stiffness: natural frequencies (Fig. 4), static root
//! displacement (Fig. 5) and flutter (Fig. 6).

use serde_json::{Value, json};

use super::{Rendered, View, num, opt};
use crate::cases::CaseResult;
use crate::findings::{Comparison, short, short_opt, spread, strictly_decreasing};
use crate::paper;
use crate::spec::{Case, FlutterSweep, StaticSweep};
use gustrig_report::figure::{Figure, Panel, Series, Style};

fn series(name: String, x: Vec<f64>, y: Vec<f64>, colour: usize) -> Series {
    Series {
        name,
        x,
        y,
        style: Style::LineMarkers,
        colour,
    }
}

fn panel(title: &str, y_label: &str, series: Vec<Series>) -> Panel {
    Panel {
        title: title.into(),
        x_label: "root support stiffness kr [N/m]".into(),
        y_label: y_label.into(),
        log_y: false,
        x_categories: Vec::new(),
        series,
    }
}

pub fn frequencies(v: &View) -> Rendered {
    let mut rows: Vec<(f64, &[f64], &[String])> = v
        .items
        .iter()
        .filter_map(|(c, r)| match (c, r) {
            (Case::Modes { kr_n_per_m }, Some(CaseResult::Modes { frequency_hz, kind })) => {
                Some((*kr_n_per_m, frequency_hz.as_slice(), kind.as_slice()))
            }
            _ => None,
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n_modes = rows.iter().map(|r| r.1.len()).max().unwrap_or(0);
    let mut csv = String::from("kr_n_per_m");
    for i in 1..=n_modes {
        csv.push_str(&format!(",mode{i}_hz,mode{i}_kind"));
    }
    csv.push('\n');
    for (kr, f, k) in &rows {
        csv.push_str(&kr.to_string());
        for i in 0..n_modes {
            let kind = k.get(i).map(String::as_str).unwrap_or("");
            csv.push_str(&format!(",{},{kind}", opt(f.get(i).copied())));
        }
        csv.push('\n');
    }
    let kr: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let mut modes = Vec::new();
    let mut plotted = Vec::new();
    for i in 0..n_modes {
        let f: Vec<f64> = rows
            .iter()
            .map(|r| r.1.get(i).copied().unwrap_or(f64::NAN))
            .collect();
        let kind = rows
            .first()
            .and_then(|r| r.2.get(i))
            .cloned()
            .unwrap_or_default();
        modes.push(json!({
            "mode": i + 1,
            "kind_at_softest_kr": kind,
            "min_hz": f.iter().copied().fold(f64::INFINITY, f64::min),
            "max_hz": f.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            "relative_spread": spread(&f),
        }));
        plotted.push(series(format!("mode {} ({kind})", i + 1), kr.clone(), f, i));
    }
    let mut comparison = Vec::new();
    let reference = rows
        .iter()
        .find(|r| paper::is_near(r.0, paper::SOFT_KR_N_PER_M))
        .or(rows.first());
    if let Some((kr, f, k)) = reference {
        let nth = |kind: &str, n: usize| {
            k.iter()
                .zip(f.iter())
                .filter(|(kk, _)| kk.as_str() == kind)
                .nth(n)
                .map(|(_, f)| *f)
        };
        let at = format!("at kr = {kr} N/m");
        comparison.push(Comparison::number(
            &format!("second flap frequency {at} (paper: measured FFT peak, Fig. 9)"),
            "Hz",
            paper::FLAP2_SOFT_HZ,
            nth("flap", 1),
        ));
        comparison.push(Comparison::number(
            &format!("first lag frequency {at}"),
            "Hz",
            paper::LAG1_HZ,
            nth("lag", 0),
        ));
        comparison.push(Comparison::number(
            &format!("kr-independent flap frequency (third flap) {at}"),
            "Hz",
            paper::FLAP3_HZ,
            nth("flap", 2),
        ));
        comparison.push(Comparison::number(
            &format!("first torsion frequency {at}"),
            "Hz",
            paper::TORSION1_HZ,
            nth("torsion", 0),
        ));
    }
    let varying: Vec<String> = modes
        .iter()
        .filter(|m| m["relative_spread"].as_f64().is_some_and(|s| s > 0.05))
        .map(|m| format!("mode {}", m["mode"]))
        .collect();
    comparison.push(Comparison::trend(
        "modes that change with kr (over 5 % across the grid)",
        "only the first two flap modes",
        if varying.is_empty() {
            "none".into()
        } else {
            varying.join(", ")
        },
        None,
    ));
    Rendered {
        csv: vec![("frequencies_vs_kr.csv".into(), csv)],
        figures: vec![Figure {
            stem: "frequencies_vs_kr".into(),
            title: "Natural frequencies vs root support stiffness (paper Fig. 4)".into(),
            panels: vec![panel(
                "natural frequencies, aerodynamics off",
                "frequency [Hz]",
                plotted,
            )],
        }],
        findings: json!({ "modes": modes }),
        comparison,
    }
}

/// A (theta0, kr, result) row of a grid study.
type GridRow<T> = (f64, f64, T);

/// Rows of a (theta0, kr) grid grouped by theta0 in the spec's order, kr ascending.
fn by_theta0<'a, T>(theta0: &[f64], rows: &'a [GridRow<T>]) -> Vec<(f64, Vec<&'a GridRow<T>>)> {
    theta0
        .iter()
        .map(|&t| {
            let mut g: Vec<_> = rows.iter().filter(|r| r.0 == t).collect();
            g.sort_by(|a, b| a.1.total_cmp(&b.1));
            (t, g)
        })
        .collect()
}

pub fn statics(v: &View, s: &StaticSweep) -> Rendered {
    let rows: Vec<(f64, f64, [f64; 4])> = v
        .items
        .iter()
        .filter_map(|(c, r)| match (c, r) {
            (
                Case::Static {
                    kr_n_per_m,
                    theta0_deg,
                },
                Some(CaseResult::Static {
                    root_displacement_m,
                    tip_twist_rad,
                    tip_flap_m,
                    tip_lag_m,
                }),
            ) => Some((
                *theta0_deg,
                *kr_n_per_m,
                [
                    *root_displacement_m,
                    *tip_twist_rad,
                    *tip_flap_m,
                    *tip_lag_m,
                ],
            )),
            _ => None,
        })
        .collect();
    let groups = by_theta0(&s.theta0_deg, &rows);
    let mut csv = String::from(
        "theta0_deg,kr_n_per_m,root_displacement_m,tip_twist_rad,tip_flap_m,tip_lag_m\n",
    );
    for (_, g) in &groups {
        for (t, kr, o) in g {
            csv.push_str(&format!(
                "{t},{kr},{},{},{},{}\n",
                num(o[0]),
                num(o[1]),
                num(o[2]),
                num(o[3])
            ));
        }
    }
    let mut root = Vec::new();
    let mut twist = Vec::new();
    let mut per_theta = Vec::new();
    for (i, (t, g)) in groups.iter().enumerate() {
        let kr: Vec<f64> = g.iter().map(|r| r.1).collect();
        let d: Vec<f64> = g.iter().map(|r| r.2[0]).collect();
        let name = format!("theta0 = {t} deg");
        root.push(series(name.clone(), kr.clone(), d.clone(), i));
        twist.push(series(
            name,
            kr.clone(),
            g.iter().map(|r| r.2[1]).collect(),
            i,
        ));
        let mag: Vec<f64> = d.iter().map(|x| x.abs()).collect();
        per_theta.push(json!({
            "theta0_deg": t,
            "root_displacement_at_softest_kr_m": d.first(),
            "root_displacement_at_stiffest_kr_m": d.last(),
            "max_abs_root_displacement_m": mag.iter().copied().fold(0.0, f64::max),
            "decreasing_with_kr": strictly_decreasing(&mag),
        }));
    }
    let mut comparison = vec![Comparison::trend(
        "root displacement vs kr for theta0 > 0",
        "decreases with increasing kr",
        per_theta
            .iter()
            .filter(|p| p["theta0_deg"].as_f64().is_some_and(|t| t != 0.0))
            .map(|p| {
                format!(
                    "theta0 = {} deg: {}",
                    p["theta0_deg"],
                    if p["decreasing_with_kr"] == Value::Bool(true) {
                        "decreasing"
                    } else {
                        "not monotonic"
                    }
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        None,
    )];
    if let Some(p) = per_theta
        .iter()
        .find(|p| p["theta0_deg"].as_f64() == Some(0.0))
    {
        let m = p["max_abs_root_displacement_m"].as_f64();
        comparison.push(Comparison::trend(
            "root displacement at theta0 = 0",
            "very small (from structural nonlinearity)",
            format!("largest |s| = {} m", short_opt(m)),
            m,
        ));
    }
    if let Some(r) = rows
        .iter()
        .find(|r| r.0 == 2.0 && paper::is_near(r.1, paper::SOFT_KR_N_PER_M))
    {
        comparison.push(Comparison::trend(
            "root displacement at theta0 = 2 deg, kr = 22.7 N/m",
            "measured value beyond the structural constraint range",
            format!("{} m", short(r.2[0])),
            Some(r.2[0]),
        ));
    }
    Rendered {
        csv: vec![("static_vs_kr.csv".into(), csv)],
        figures: vec![Figure {
            stem: "static_vs_kr".into(),
            title: format!(
                "Static aeroelastic equilibrium vs kr at U = {} m/s (paper Fig. 5)",
                s.airspeed_mps
            ),
            panels: vec![
                panel("root_displacement_m static", "root displacement [m]", root),
                panel("tip_twist_rad static", "tip twist [rad]", twist),
            ],
        }],
        findings: json!({ "airspeed_mps": s.airspeed_mps, "theta0": per_theta }),
        comparison,
    }
}

type FlutterRow<'a> = (Option<f64>, Option<f64>, Option<&'a str>, Option<f64>);

pub fn flutter(v: &View, s: &FlutterSweep) -> Rendered {
    let rows: Vec<(f64, f64, FlutterRow)> = v
        .items
        .iter()
        .filter_map(|(c, r)| match (c, r) {
            (
                Case::Flutter {
                    kr_n_per_m,
                    theta0_deg,
                },
                Some(CaseResult::Flutter {
                    flutter_speed_mps,
                    flutter_frequency_hz,
                    flutter_mode_kind,
                    divergence_speed_mps,
                }),
            ) => Some((
                *theta0_deg,
                *kr_n_per_m,
                (
                    *flutter_speed_mps,
                    *flutter_frequency_hz,
                    flutter_mode_kind.as_deref(),
                    *divergence_speed_mps,
                ),
            )),
            _ => None,
        })
        .collect();
    let groups = by_theta0(&s.theta0_deg, &rows);
    let mut csv = String::from(
        "theta0_deg,kr_n_per_m,flutter_speed_mps,flutter_frequency_hz,flutter_mode_kind,divergence_speed_mps\n",
    );
    for (_, g) in &groups {
        for (t, kr, (u, f, k, d)) in g {
            csv.push_str(&format!(
                "{t},{kr},{},{},{},{}\n",
                opt(*u),
                opt(*f),
                k.unwrap_or(""),
                opt(*d)
            ));
        }
    }
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let (mut speed, mut freq, mut per_theta) = (Vec::new(), Vec::new(), Vec::new());
    for (i, (t, g)) in groups.iter().enumerate() {
        let kr: Vec<f64> = g.iter().map(|r| r.1).collect();
        let u: Vec<f64> = g.iter().map(|r| nan(r.2.0)).collect();
        let f: Vec<f64> = g.iter().map(|r| nan(r.2.1)).collect();
        let name = format!("theta0 = {t} deg");
        speed.push(series(name.clone(), kr.clone(), u.clone(), i));
        freq.push(series(name, kr, f.clone(), i));
        let found: Vec<f64> = u.iter().copied().filter(|x| x.is_finite()).collect();
        let found_f: Vec<f64> = f.iter().copied().filter(|x| x.is_finite()).collect();
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        per_theta.push(json!({
            "theta0_deg": t,
            "supports_with_flutter": found.len(),
            "supports": g.len(),
            "flutter_speed_min_mps": (!found.is_empty()).then(|| min(&found)),
            "flutter_speed_max_mps": (!found.is_empty()).then(|| max(&found)),
            "flutter_speed_relative_spread": (!found.is_empty()).then(|| spread(&found)),
            "flutter_frequency_min_hz": (!found_f.is_empty()).then(|| min(&found_f)),
            "flutter_frequency_max_hz": (!found_f.is_empty()).then(|| max(&found_f)),
            "flutter_speed_at_softest_kr_mps": g.first().and_then(|r| r.2.0),
            "flutter_speed_at_stiffest_kr_mps": g.last().and_then(|r| r.2.0),
            "divergence_speed_at_softest_kr_mps": g.first().and_then(|r| r.2.3),
        }));
    }
    let describe = |key: &str, scale: f64, unit: &str| {
        per_theta
            .iter()
            .map(|p| match p[key].as_f64() {
                Some(x) => format!(
                    "theta0 = {} deg: {}{unit}",
                    p["theta0_deg"],
                    short(x * scale)
                ),
                None => format!("theta0 = {} deg: no flutter", p["theta0_deg"]),
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    let comparison = vec![
        Comparison::trend(
            "spread of the flutter speed across kr",
            "small effect of the root support stiffness",
            describe("flutter_speed_relative_spread", 100.0, " %"),
            None,
        ),
        Comparison::trend(
            "flutter frequency (lowest over kr)",
            "coupling of the third flap (~24.7 Hz) and first torsion (~30.5 Hz) modes",
            describe("flutter_frequency_min_hz", 1.0, " Hz"),
            None,
        ),
        Comparison::trend(
            "flutter speed, softest vs stiffest support",
            "the suspension lowers the flutter speed, modestly, for some kr and theta0",
            per_theta
                .iter()
                .map(|p| {
                    format!(
                        "theta0 = {} deg: {} vs {} m/s",
                        p["theta0_deg"],
                        short_opt(p["flutter_speed_at_softest_kr_mps"].as_f64()),
                        short_opt(p["flutter_speed_at_stiffest_kr_mps"].as_f64())
                    )
                })
                .collect::<Vec<_>>()
                .join("; "),
            None,
        ),
    ];
    Rendered {
        csv: vec![("flutter_vs_kr.csv".into(), csv)],
        figures: vec![Figure {
            stem: "flutter_vs_kr".into(),
            title: "Perturbation flutter solution vs kr (paper Fig. 6)".into(),
            panels: vec![
                panel("flutter speed", "flutter speed [m/s]", speed),
                panel("flutter frequency", "flutter frequency [Hz]", freq),
            ],
        }],
        findings: json!({
            "airspeed_sweep_mps": [s.u_min_mps, s.u_max_mps, s.du_mps],
            "theta0": per_theta,
        }),
        comparison,
    }
}
