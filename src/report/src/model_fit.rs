//! The model-update section of a report: what `gustrig calibrate model --json` fitted (each
//! parameter from the file's value to the fitted one, with σ and whether the dwells determine
//! it), each channel's first-harmonic residual before and after, and where the fit leaves a
//! misfit (per dwell and channel, as a fraction of the measured line), with the lines no
//! fitted parameter explains named. The fit is read, not re-run: it took its sessions and
//! the model tens of seconds, and the report must say what the file that went on was fitted on.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::error::ReportError;
use super::figure::{Figure, Panel, Series, Style};
use super::figures::Built;
use super::html::{esc, fmt};

/// One fitted parameter.
#[derive(Debug, Clone, Deserialize)]
pub struct FitParameter {
    pub key: String,
    pub initial: f64,
    pub fitted: f64,
    pub sigma: f64,
    pub determined: bool,
}

/// One dwell and channel's misfit after the fit.
#[derive(Debug, Clone, Deserialize)]
pub struct FitResidual {
    pub session: String,
    pub point: String,
    pub frequency_hz: f64,
    pub channel: String,
    pub measured_amplitude: f64,
    pub residual: f64,
    pub residual_sigmas: f64,
}

impl FitResidual {
    /// The misfit as a fraction of the measured line (1).
    pub fn fraction(&self) -> f64 {
        self.residual / self.measured_amplitude.max(1e-300)
    }
}

/// The part of `gustrig calibrate model --json` a report shows.
#[derive(Debug, Clone, Deserialize)]
pub struct ModelFit {
    pub parameters: Vec<FitParameter>,
    pub residual_rms_before: BTreeMap<String, Option<f64>>,
    pub residual_rms_after: BTreeMap<String, Option<f64>>,
    pub residuals_after: Vec<FitResidual>,
    pub unexplained: Vec<FitResidual>,
    pub unexplained_sigmas: f64,
    pub unexplained_fraction: f64,
    pub reduced_chi_square: f64,
    pub sessions: Vec<String>,
    pub out: String,
}

/// Reads a fit's JSON; a file that is not one names the field or position that is wrong.
pub fn read_model_fit(path: &Path) -> Result<ModelFit, ReportError> {
    let bad = |message: String| ReportError::ModelFit {
        path: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| {
        bad(format!(
            "{e}: expected the JSON of `gustrig calibrate model ... --json`"
        ))
    })
}

/// The misfit figure: per channel, the misfit after the fit against the dwell's frequency, as
/// a fraction of the line, with the level above which a line is not explained.
pub fn figures(fit: &ModelFit) -> Vec<Built> {
    if fit.residuals_after.is_empty() {
        return Vec::new();
    }
    let mut by_channel: BTreeMap<&str, Vec<&FitResidual>> = BTreeMap::new();
    for r in &fit.residuals_after {
        by_channel.entry(&r.channel).or_default().push(r);
    }
    let mut series = Vec::new();
    let mut csv = String::from(
        "session,point,frequency_hz,channel,measured_amplitude,residual,residual_fraction,residual_sigmas,unexplained\n",
    );
    for (i, (ch, rows)) in by_channel.iter_mut().enumerate() {
        rows.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        series.push(Series {
            name: (*ch).to_string(),
            x: rows.iter().map(|r| r.frequency_hz).collect(),
            y: rows.iter().map(|r| 100.0 * r.fraction()).collect(),
            style: Style::LineMarkers,
            colour: i,
        });
        for r in rows.iter() {
            let unexplained = r.residual_sigmas > fit.unexplained_sigmas
                && r.fraction() > fit.unexplained_fraction;
            csv.push_str(&format!(
                "{},{},{},{},{:e},{:e},{:e},{:e},{unexplained}\n",
                r.session.replace(',', ";"),
                r.point.replace(',', ";"),
                r.frequency_hz,
                r.channel,
                r.measured_amplitude,
                r.residual,
                r.fraction(),
                r.residual_sigmas
            ));
        }
    }
    let (lo, hi) = fit
        .residuals_after
        .iter()
        .map(|r| r.frequency_hz)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), f| {
            (a.min(f), b.max(f))
        });
    series.push(Series {
        name: format!("{:.0} % level", 100.0 * fit.unexplained_fraction),
        x: vec![lo, hi],
        y: vec![100.0 * fit.unexplained_fraction; 2],
        style: Style::Line,
        colour: 5,
    });
    vec![Built {
        figure: Figure {
            stem: "model-fit-residuals".into(),
            title: "Model update: first-harmonic misfit per dwell after the fit".into(),
            panels: vec![Panel {
                title: "misfit |predicted - measured| / |measured|, per channel".into(),
                x_label: "gust frequency [Hz]".into(),
                y_label: "misfit [% of the line]".into(),
                log_y: true,
                x_categories: Vec::new(),
                series,
            }],
        },
        csv,
        caption: format!(
            "Model update ({}): the first-harmonic misfit each dwell keeps after the fit, per \
             channel, as a fraction of the measured line. {}",
            fit.sessions.join(", "),
            verdict(fit)
        ),
    }]
}

fn verdict(fit: &ModelFit) -> String {
    let Some(worst) = fit.unexplained.first() else {
        return format!(
            "No line is above {:.0} % and {:.0} σ: the fitted parameters explain every dwell.",
            100.0 * fit.unexplained_fraction,
            fit.unexplained_sigmas
        );
    };
    let mut freqs: Vec<f64> = fit.unexplained.iter().map(|r| r.frequency_hz).collect();
    freqs.sort_by(f64::total_cmp);
    let mut channels: Vec<&str> = fit.unexplained.iter().map(|r| r.channel.as_str()).collect();
    channels.sort_unstable();
    channels.dedup();
    format!(
        "{} line(s) are not explained by the fitted parameters (a parameter left out, or \
         structure the model lacks), at {:.2}-{:.2} Hz on {}; the largest {:.1} % ({:.0} σ) on \
         {} at {:.2} Hz.",
        fit.unexplained.len(),
        freqs[0],
        freqs[freqs.len() - 1],
        channels.join(", "),
        100.0 * worst.fraction(),
        worst.residual_sigmas,
        worst.channel,
        worst.frequency_hz
    )
}

/// The section's HTML: parameters, residuals before and after, the unexplained lines.
pub fn section(fit: &ModelFit) -> String {
    let mut h = format!(
        "<h2>Model update</h2>\n<p>Fitted by <code>gustrig calibrate model</code> to {} into \
         <code>{}</code>; reduced χ² {:.2}.</p>\n<table>\n<tr><th>parameter</th><th>file</th>\
         <th>fitted</th><th>σ</th><th>change</th><th>determined</th></tr>\n",
        esc(&fit.sessions.join(", ")),
        esc(&fit.out),
        fit.reduced_chi_square
    );
    for p in &fit.parameters {
        h.push_str(&format!(
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:+.2} %</td>\
             <td class=\"l\">{}</td></tr>\n",
            esc(&p.key),
            fmt(p.initial),
            fmt(p.fitted),
            fmt(p.sigma),
            100.0 * (p.fitted / p.initial - 1.0),
            if p.determined {
                "yes"
            } else {
                "<b>no: the dwells do not determine it</b>"
            }
        ));
    }
    h.push_str(
        "</table>\n<h3>First-harmonic residual RMS per channel</h3>\n<table>\n\
         <tr><th>channel</th><th>before</th><th>after</th><th>removed</th></tr>\n",
    );
    for (ch, before) in &fit.residual_rms_before {
        let b = before.unwrap_or(f64::NAN);
        let a = fit
            .residual_rms_after
            .get(ch)
            .copied()
            .flatten()
            .unwrap_or(f64::NAN);
        h.push_str(&format!(
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{:.1} %</td></tr>\n",
            esc(ch),
            fmt(b),
            fmt(a),
            100.0 * (1.0 - a / b)
        ));
    }
    h.push_str("</table>\n");
    h.push_str(&format!(
        "<p class=\"verdict\">{}</p>\n",
        esc(&verdict(fit))
    ));
    if !fit.unexplained.is_empty() {
        h.push_str(
            "<table class=\"unexplained\">\n<tr><th>point</th><th>f gust [Hz]</th>\
             <th>channel</th><th>measured</th><th>misfit</th><th>% of the line</th><th>σ</th></tr>\n",
        );
        for r in &fit.unexplained {
            h.push_str(&format!(
                "<tr><td class=\"l\">{}</td><td>{:.2}</td><td class=\"l\">{}</td><td>{}</td>\
                 <td>{}</td><td>{:.1}</td><td>{:.0}</td></tr>\n",
                esc(&r.point),
                r.frequency_hz,
                esc(&r.channel),
                fmt(r.measured_amplitude),
                fmt(r.residual),
                100.0 * r.fraction(),
                r.residual_sigmas
            ));
        }
        h.push_str("</table>\n");
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit_json(unexplained: bool) -> String {
        let r = |f: f64, ch: &str, res: f64| {
            format!(
                "{{\"session\":\"s.mcap\",\"point\":\"harmonic {f} Hz\",\"frequency_hz\":{f},\
                 \"airspeed_mps\":18.5,\"channel\":\"{ch}\",\"measured_amplitude\":10.0,\
                 \"predicted_amplitude\":9.0,\"residual\":{res},\"residual_sigmas\":500.0}}"
            )
        };
        let big = r(27.0, "tip_flap_accel_mps2", 2.5);
        let small = r(12.0, "tip_flap_accel_mps2", 0.1);
        let left = if unexplained {
            big.clone()
        } else {
            String::new()
        };
        format!(
            "{{\"parameters\":[{{\"key\":\"wing.gj_n_m2\",\"initial\":1.178,\"fitted\":1.08,\
             \"sigma\":0.001,\"determined\":true}}],\"residual_rms_before\":{{\"tip_flap_accel_mps2\":3.0}},\
             \"residual_rms_after\":{{\"tip_flap_accel_mps2\":1.0}},\"residuals_after\":[{big},{small}],\
             \"unexplained\":[{left}],\"unexplained_sigmas\":10.0,\"unexplained_fraction\":0.1,\
             \"correlations\":[[1.0]],\"reduced_chi_square\":600.0,\"sessions\":[\"s.mcap\"],\
             \"out\":\"fitted.toml\",\"dwells\":2}}"
        )
    }

    #[test]
    fn the_section_names_what_the_fit_leaves_and_where() {
        let fit: ModelFit = serde_json::from_str(&fit_json(true)).expect("fit");
        let h = section(&fit);
        assert!(h.contains("wing.gj_n_m2") && h.contains("-8.32 %"), "{h}");
        assert!(h.contains("66.7 %"), "{h}");
        assert!(
            h.contains("at 27.00-27.00 Hz on tip_flap_accel_mps2"),
            "{h}"
        );
        let f = figures(&fit);
        assert_eq!(f.len(), 1);
        assert!(f[0].csv.contains(",27,tip_flap_accel_mps2,") && f[0].csv.contains(",true\n"));
        let fit: ModelFit = serde_json::from_str(&fit_json(false)).expect("fit");
        assert!(section(&fit).contains("explain every dwell"));
    }

    #[test]
    fn a_file_that_is_not_a_fit_names_the_field() {
        let dir = std::env::temp_dir().join(format!("gustrig-model-fit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let p = dir.join("fit.json");
        std::fs::write(&p, "{\"parameters\":[]}").expect("write");
        let e = read_model_fit(&p).expect_err("not a fit").to_string();
        assert!(
            e.contains("residual_rms_before") && e.contains("calibrate model"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
