//! The flutter-test figures of a clearance session (`/clearance/step`): damping and frequency
//! of the pair against airspeed with ±2σ bands, the Zimmerman–Weissenburger margin against
//! dynamic pressure with its quadratic fit extrapolated to zero, and the three flutter-speed
//! estimates after each step beside the airspeed and the clearance limit.

use gustrig_clearance::{MarginPoint, StepReport, fit_margin};

use super::figure::{Figure, Panel, Series, Style};
use super::figures::Built;

fn series(name: &str, x: Vec<f64>, y: Vec<f64>, style: Style, colour: usize) -> Series {
    Series {
        name: name.into(),
        x,
        y,
        style,
        colour,
    }
}

/// Every figure of the clearance (none without steps).
pub fn figures(steps: &[StepReport], air_density_kg_per_m3: f64) -> Vec<Built> {
    if steps.is_empty() {
        return Vec::new();
    }
    vec![
        damping(steps),
        margin(steps, air_density_kg_per_m3),
        estimates(steps),
    ]
}

fn damping(steps: &[StepReport]) -> Built {
    let n_modes = steps.iter().map(|s| s.modes.len()).max().unwrap_or(0);
    let mut zeta = Vec::new();
    let mut freq = Vec::new();
    let mut csv = String::from(
        "step,airspeed_mps,mode,frequency_hz,frequency_sigma_hz,damping_ratio,damping_ratio_sigma\n",
    );
    for s in steps {
        for (i, m) in s.modes.iter().enumerate() {
            csv.push_str(&format!(
                "{},{},{},{},{},{},{}\n",
                s.step,
                s.airspeed_mps,
                i + 1,
                m.frequency_hz,
                m.frequency_sigma_hz,
                m.damping_ratio,
                m.damping_ratio_sigma
            ));
        }
        for m in &s.extra_modes {
            csv.push_str(&format!(
                "{},{},further,{},{},{},{}\n",
                s.step,
                s.airspeed_mps,
                m.frequency_hz,
                m.frequency_sigma_hz,
                m.damping_ratio,
                m.damping_ratio_sigma
            ));
        }
    }
    for i in 0..n_modes {
        let with: Vec<&StepReport> = steps.iter().filter(|s| s.modes.len() > i).collect();
        let u: Vec<f64> = with.iter().map(|s| s.airspeed_mps).collect();
        let pick = |f: &dyn Fn(&gustrig_clearance::StepMode) -> f64| -> Vec<f64> {
            with.iter().map(|s| f(&s.modes[i])).collect()
        };
        let c = if i == 0 { 0 } else { 1 };
        zeta.push(series(
            &format!("mode {}", i + 1),
            u.clone(),
            pick(&|m| m.damping_ratio),
            Style::LineMarkers,
            c,
        ));
        zeta.push(series(
            &format!("mode {} +2σ", i + 1),
            u.clone(),
            pick(&|m| m.damping_ratio + 2.0 * m.damping_ratio_sigma),
            Style::Line,
            c + 3,
        ));
        zeta.push(series(
            &format!("mode {} -2σ", i + 1),
            u.clone(),
            pick(&|m| m.damping_ratio - 2.0 * m.damping_ratio_sigma),
            Style::Line,
            c + 3,
        ));
        freq.push(series(
            &format!("mode {}", i + 1),
            u,
            pick(&|m| m.frequency_hz),
            Style::LineMarkers,
            c,
        ));
    }
    // Further modes (a support mode) as bare markers: they are not tracked from step to step.
    let further: Vec<(f64, &gustrig_clearance::StepMode)> = steps
        .iter()
        .flat_map(|s| s.extra_modes.iter().map(move |m| (s.airspeed_mps, m)))
        .collect();
    if !further.is_empty() {
        let u: Vec<f64> = further.iter().map(|(u, _)| *u).collect();
        zeta.push(series(
            "further mode",
            u.clone(),
            further.iter().map(|(_, m)| m.damping_ratio).collect(),
            Style::Markers,
            2,
        ));
        freq.push(series(
            "further mode",
            u,
            further.iter().map(|(_, m)| m.frequency_hz).collect(),
            Style::Markers,
            2,
        ));
    }
    Built {
        figure: Figure {
            stem: "flutter-damping".into(),
            title: "Flutter clearance: the identified pair (and any further mode) against airspeed"
                .into(),
            panels: vec![
                Panel {
                    title: "damping ratio (±2σ bands)".into(),
                    x_label: "airspeed (m/s)".into(),
                    y_label: "damping ratio (1)".into(),
                    log_y: false,
                    x_categories: Vec::new(),
                    series: zeta,
                },
                Panel {
                    title: "frequency".into(),
                    x_label: "airspeed (m/s)".into(),
                    y_label: "frequency (Hz)".into(),
                    log_y: false,
                    x_categories: Vec::new(),
                    series: freq,
                },
            ],
        },
        csv,
        caption: "Frequency and damping ratio of the flutter pair identified at each \
                  clearance step from the known gust input (H1, modal fit), with ±2σ bands \
                  from the fit's covariance."
            .into(),
    }
}

fn margin(steps: &[StepReport], rho: f64) -> Built {
    let pts: Vec<MarginPoint> = steps.iter().filter_map(StepReport::margin_point).collect();
    let q: Vec<f64> = pts.iter().map(|p| p.dynamic_pressure_pa).collect();
    let f: Vec<f64> = pts.iter().map(|p| p.margin).collect();
    let mut panel_series = vec![
        series("measured F", q.clone(), f.clone(), Style::Markers, 0),
        series(
            "F + 2σ",
            q.clone(),
            pts.iter()
                .map(|p| p.margin + 2.0 * p.margin_sigma)
                .collect(),
            Style::Line,
            3,
        ),
        series(
            "F - 2σ",
            q.clone(),
            pts.iter()
                .map(|p| p.margin - 2.0 * p.margin_sigma)
                .collect(),
            Style::Line,
            3,
        ),
    ];
    let mut caption = String::from(
        "Zimmerman–Weissenburger flutter margin F of the pair at each step against dynamic \
         pressure, ±2σ, and the weighted quadratic fit over all steps extrapolated to F = 0 \
         (the flutter dynamic pressure).",
    );
    let mut csv = String::from("dynamic_pressure_pa,flutter_margin,flutter_margin_sigma\n");
    for p in &pts {
        csv.push_str(&format!(
            "{},{:e},{:e}\n",
            p.dynamic_pressure_pa, p.margin, p.margin_sigma
        ));
    }
    if pts.len() >= 2
        && let Ok(fit) = fit_margin(&pts, rho)
    {
        let q_max = q.iter().copied().fold(0.0, f64::max);
        let q_end = fit
            .flutter_dynamic_pressure_pa
            .map_or(1.5 * q_max, |qf| qf.max(q_max));
        let [b0, b1, b2] = fit.coefficients;
        let xs: Vec<f64> = (0..=100).map(|k| q_end * k as f64 / 100.0).collect();
        let ys: Vec<f64> = xs.iter().map(|x| b0 + b1 * x + b2 * x * x).collect();
        panel_series.push(series("quadratic fit", xs.clone(), ys, Style::Line, 1));
        panel_series.push(series(
            "F = 0",
            vec![0.0, q_end],
            vec![0.0, 0.0],
            Style::Line,
            2,
        ));
        caption.push_str(&match (
            fit.flutter_dynamic_pressure_pa,
            fit.predicted_flutter_speed_mps,
        ) {
            (Some(qf), Some(uf)) => format!(
                " The fit crosses zero at q = {qf:.1} Pa: U_F = {uf:.2} m/s, lower bound {}.",
                fit.predicted_flutter_speed_lower_mps
                    .map_or("none".to_string(), |l| format!("{l:.2} m/s"))
            ),
            _ => format!(
                " No crossing: {}.",
                fit.no_prediction_reason.unwrap_or_default()
            ),
        });
        csv.push_str(&format!("# fit F(q) = {b0:e} + {b1:e} q + {b2:e} q^2\n"));
    }
    Built {
        figure: Figure {
            stem: "flutter-margin".into(),
            title: "Flutter clearance: flutter margin against dynamic pressure".into(),
            panels: vec![Panel {
                title: "Zimmerman–Weissenburger margin".into(),
                x_label: "dynamic pressure (Pa)".into(),
                y_label: "F (1/s^4)".into(),
                log_y: false,
                x_categories: Vec::new(),
                series: panel_series,
            }],
        },
        csv,
        caption,
    }
}

fn updated(s: &StepReport) -> Option<f64> {
    s.model_update.as_ref()?.flutter_speed_mps
}

fn updated_lower(s: &StepReport) -> Option<f64> {
    s.model_update.as_ref()?.flutter_speed_lower_mps
}

fn estimates(steps: &[StepReport]) -> Built {
    let u: Vec<f64> = steps.iter().map(|s| s.airspeed_mps).collect();
    let col = |f: &dyn Fn(&StepReport) -> Option<f64>| -> Vec<f64> {
        steps.iter().map(|s| f(s).unwrap_or(f64::NAN)).collect()
    };
    let mut csv = String::from(
        "step,airspeed_mps,margin_fit_flutter_speed_mps,lower_bound_mps,damping_trend_mps,model_mps,updated_model_mps,updated_model_lower_mps,speed_limit_mps,decision,reason\n",
    );
    let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    for s in steps {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{:?},\"{}\"\n",
            s.step,
            s.airspeed_mps,
            opt(s.predicted_flutter_speed_mps),
            opt(s.predicted_flutter_speed_lower_mps),
            opt(s.damping_trend_flutter_speed_mps),
            opt(s.model_flutter_speed_mps),
            opt(updated(s)),
            opt(updated_lower(s)),
            opt(s.decision.speed_limit_mps),
            s.decision.action,
            s.decision.reason.replace('"', "'")
        ));
    }
    let series_list = vec![
        series(
            "margin fit U_F",
            u.clone(),
            col(&|s| s.predicted_flutter_speed_mps),
            Style::LineMarkers,
            0,
        ),
        series(
            "its lower bound",
            u.clone(),
            col(&|s| s.predicted_flutter_speed_lower_mps),
            Style::LineMarkers,
            4,
        ),
        series(
            "damping trend",
            u.clone(),
            col(&|s| s.damping_trend_flutter_speed_mps),
            Style::LineMarkers,
            2,
        ),
        series(
            "model",
            u.clone(),
            col(&|s| s.model_flutter_speed_mps),
            Style::Line,
            1,
        ),
        series(
            "updated model",
            u.clone(),
            col(&updated),
            Style::LineMarkers,
            6,
        ),
        series(
            "its lower bound (updated)",
            u.clone(),
            col(&updated_lower),
            Style::LineMarkers,
            7,
        ),
        series(
            "clearance limit",
            u.clone(),
            col(&|s| s.decision.speed_limit_mps),
            Style::Line,
            5,
        ),
        series("step airspeed", u.clone(), u, Style::Line, 3),
    ];
    let last = steps
        .last()
        .map(|s| s.decision.reason.clone())
        .unwrap_or_default();
    Built {
        figure: Figure {
            stem: "flutter-estimates".into(),
            title: "Flutter clearance: the flutter-speed estimates after each step".into(),
            panels: vec![Panel {
                title: "flutter speed estimates".into(),
                x_label: "step airspeed (m/s)".into(),
                y_label: "flutter speed (m/s)".into(),
                log_y: false,
                x_categories: Vec::new(),
                series: series_list,
            }],
        },
        csv,
        caption: format!(
            "After each step: the margin fit's flutter speed and its lower confidence bound, \
             the damping trend's zero crossing, the model's flutter speed, the model updated to \
             the measured modes with its lower bound, and the clearance limit (bound / safety.clearance_margin) the next step had to stay under. Last \
             decision: {last}"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gustrig_clearance::{Action, Decision, StepMode};

    fn step(k: u32, u: f64, f: f64) -> StepReport {
        StepReport {
            step: k,
            airspeed_mps: u,
            dynamic_pressure_pa: 0.6 * u * u,
            sweeps_used: 4,
            modes: vec![
                StepMode {
                    frequency_hz: 25.0,
                    frequency_sigma_hz: 0.01,
                    damping_ratio: 0.05,
                    damping_ratio_sigma: 0.001,
                },
                StepMode {
                    frequency_hz: 29.0,
                    frequency_sigma_hz: 0.01,
                    damping_ratio: 0.015 - 0.0002 * u,
                    damping_ratio_sigma: 0.0003,
                },
            ],
            extra_modes: if k == 0 {
                vec![StepMode {
                    frequency_hz: 27.4,
                    frequency_sigma_hz: 0.05,
                    damping_ratio: 0.02,
                    damping_ratio_sigma: 0.003,
                }]
            } else {
                Vec::new()
            },
            extra_mode_rejected: None,
            flutter_margin: Some(f),
            flutter_margin_sigma: Some(f * 0.02),
            identification_error: None,
            predicted_flutter_speed_mps: (k > 0).then_some(36.0),
            predicted_flutter_speed_lower_mps: (k > 0).then_some(35.0),
            no_prediction_reason: None,
            damping_trend_flutter_speed_mps: None,
            damping_trend_warning: None,
            model_flutter_speed_mps: Some(38.9),
            model_update: None,
            model_update_error: None,
            decision: Decision {
                action: Action::Step,
                next_airspeed_mps: Some(u + 3.0),
                stop: None,
                speed_limit_mps: (k > 0).then_some(33.3),
                reason: "nominal step".into(),
            },
        }
    }

    #[test]
    fn three_figures_with_the_fit_crossing_zero() {
        // F falling linearly in q to zero at q = 900 Pa (U = 38.7 m/s at 1.2 kg/m^3).
        let steps: Vec<StepReport> = [20.0, 23.0, 26.0, 29.0]
            .iter()
            .enumerate()
            .map(|(k, &u)| step(k as u32, u, 1e7 * (1.0 - 0.6 * u * u / 900.0)))
            .collect();
        let figs = figures(&steps, 1.2);
        assert_eq!(figs.len(), 3);
        let damping = &figs[0].figure;
        // Two modes: the ratio and its two bands each; a frequency line each; the further
        // mode of the first step as markers in both.
        assert_eq!(damping.panels[0].series.len(), 7);
        assert_eq!(damping.panels[1].series.len(), 3);
        assert!(figs[0].csv.contains(",further,27.4,"), "{}", figs[0].csv);
        let margin = &figs[1];
        let fit = margin.figure.panels[0]
            .series
            .iter()
            .find(|s| s.name == "quadratic fit")
            .expect("the fit is drawn");
        // The fit line reaches the zero crossing.
        let end = *fit.y.last().expect("points");
        assert!(end.abs() < 1e5, "F at the end of the fit line: {end}");
        assert!(margin.caption.contains("U_F = 38.7"), "{}", margin.caption);
        assert!(figs[2].csv.lines().count() == 5, "{}", figs[2].csv);
        assert!(figures(&[], 1.2).is_empty());
    }
}
