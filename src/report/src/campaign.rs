//! The summary page of a campaign (`gustrig report DIR`): one row per session and point
//! (start, plan, support, θ0, airspeed, measured and predicted RMS per channel, trips), the
//! frequency responses of every session's harmonic points overlaid by support, and a link to
//! each session's own report.

use std::collections::BTreeMap;
use std::path::Path;

use crate::data::{Kind, N, Session};
use crate::figure::{Figure, Panel, Series, Style};
use crate::figures::{Built, unit};
use crate::html::{esc, fmt, page_head};

/// One session of the campaign, as its summary row needs it.
#[derive(Debug, Clone)]
pub struct SessionSummary {
    pub name: String,
    /// The session's own report, relative to the summary page.
    pub report_dir: String,
    pub start_utc: String,
    pub plan: String,
    /// Each trip's sentence, "(re-armed)" when the plan went on.
    pub trips: Vec<String>,
    pub points: Vec<PointRow>,
}

#[derive(Debug, Clone)]
pub struct PointRow {
    pub label: String,
    pub kind: Kind,
    pub support: String,
    pub theta0_deg: f64,
    pub airspeed_mps: f64,
    pub gust_frequency_hz: f64,
    /// (channel, measured RMS, predicted RMS), SI.
    pub channels: Vec<(String, f64, f64)>,
}

/// The summary of one loaded session; support and θ0 come from its attached plan (a point
/// without a support runs the rig file's default one).
pub fn summarize(path: &Path, report_dir: &str, s: &Session) -> SessionSummary {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    // The session's own plan and rig, as `load` read them.
    let plan = s.plan.as_ref();
    let default_support = s
        .rig
        .as_ref()
        .map(|c| c.root.default_support.clone())
        .unwrap_or_else(|| "default".into());
    let start_utc = s
        .metadata
        .get("log_time_origin_unix_ns")
        .and_then(|v| v.parse::<u64>().ok())
        .map(gustrig_telemetry::utc::format_rfc3339)
        .unwrap_or_else(|| "-".into());
    let points = s
        .points
        .iter()
        .map(|p| {
            let seg = plan.and_then(|pl| pl.segments.get(p.result.segment as usize));
            PointRow {
                label: p.result.label.clone(),
                kind: p.kind,
                support: seg
                    .and_then(|g| g.support.clone())
                    .unwrap_or_else(|| default_support.clone()),
                theta0_deg: seg.map_or(f64::NAN, |g| g.theta0_deg),
                airspeed_mps: p.result.airspeed_mps,
                gust_frequency_hz: p.result.gust_frequency_hz,
                channels: p
                    .result
                    .channels
                    .iter()
                    .take(N)
                    .map(|c| (c.channel.clone(), c.measured_rms, c.predicted_rms))
                    .collect(),
            }
        })
        .collect();
    SessionSummary {
        name,
        report_dir: report_dir.into(),
        start_utc,
        plan: s
            .metadata
            .get("plan")
            .cloned()
            .unwrap_or_else(|| "-".into()),
        trips: s
            .trips
            .iter()
            .map(|(_, text, rearmed)| match rearmed {
                Some(_) => format!("{text} (re-armed)"),
                None => text.clone(),
            })
            .collect(),
        points,
    }
}

/// The channel names of the first point that has them all.
fn channel_names(sessions: &[SessionSummary]) -> Option<Vec<String>> {
    sessions
        .iter()
        .flat_map(|s| &s.points)
        .find(|p| p.channels.len() == N)
        .map(|p| p.channels.iter().map(|c| c.0.clone()).collect())
}

/// Measured (markers) and predicted (line) RMS against gust frequency per channel, one pair
/// of series per support, every session's harmonic points pooled: how the supports compare
/// over a tunnel day. None without harmonic points.
pub fn frequency_responses(sessions: &[SessionSummary]) -> Option<Built> {
    let mut by_support: BTreeMap<&str, Vec<&PointRow>> = BTreeMap::new();
    for p in sessions.iter().flat_map(|s| &s.points) {
        if p.kind == Kind::Harmonic && p.gust_frequency_hz > 0.0 {
            by_support.entry(p.support.as_str()).or_default().push(p);
        }
    }
    if by_support.is_empty() {
        return None;
    }
    let names =
        channel_names(sessions).unwrap_or_else(|| (0..N).map(|i| format!("channel {i}")).collect());
    let mut csv = String::from("support,session_point,gust_frequency_hz,airspeed_mps");
    for n in &names {
        csv.push_str(&format!(",{n}_measured_rms,{n}_predicted_rms"));
    }
    csv.push('\n');
    let mut panels: Vec<Panel> = names
        .iter()
        .map(|n| Panel {
            title: format!("{n} RMS against gust frequency, by support"),
            x_label: "gust frequency [Hz]".into(),
            y_label: format!("RMS [{}]", unit(n)),
            log_y: true,
            x_categories: Vec::new(),
            series: Vec::new(),
        })
        .collect();
    for (k, (support, pts)) in by_support.iter().enumerate() {
        let mut pts = pts.clone();
        pts.sort_by(|a, b| a.gust_frequency_hz.total_cmp(&b.gust_frequency_hz));
        let x: Vec<f64> = pts.iter().map(|p| p.gust_frequency_hz).collect();
        for (c, panel) in panels.iter_mut().enumerate() {
            let col = |j: usize| -> Vec<f64> {
                pts.iter()
                    .map(|p| {
                        p.channels
                            .get(c)
                            .map_or(f64::NAN, |v| if j == 0 { v.1 } else { v.2 })
                    })
                    .collect()
            };
            // One colour per support: its test markers and theory line read as a pair.
            panel.series.push(Series {
                name: format!("{support} test"),
                x: x.clone(),
                y: col(0),
                style: Style::Markers,
                colour: k,
            });
            panel.series.push(Series {
                name: format!("{support} theory"),
                x: x.clone(),
                y: col(1),
                style: Style::Line,
                colour: k,
            });
        }
        for p in &pts {
            csv.push_str(&format!(
                "{support},{},{},{}",
                p.label.replace(',', ";"),
                p.gust_frequency_hz,
                p.airspeed_mps
            ));
            for c in 0..N {
                let (m, q) = p
                    .channels
                    .get(c)
                    .map_or((f64::NAN, f64::NAN), |v| (v.1, v.2));
                csv.push_str(&format!(",{m:e},{q:e}"));
            }
            csv.push('\n');
        }
    }
    Some(Built {
        figure: Figure {
            stem: "campaign_frf".into(),
            title: "Frequency responses of every session, by support".into(),
            panels,
        },
        csv,
        caption: "RMS at each harmonic dwell of every session (test: measured, theory: \
                  predicted), one pair of series per support"
            .into(),
    })
}

/// One row per session and point, for `campaign.csv`.
pub fn rows_csv(sessions: &[SessionSummary]) -> String {
    let mut out = String::from(
        "session,start_utc,plan,point,kind,support,theta0_deg,airspeed_mps,gust_frequency_hz",
    );
    let names = channel_names(sessions).unwrap_or_default();
    for n in &names {
        out.push_str(&format!(",{n}_measured_rms,{n}_predicted_rms"));
    }
    out.push_str(",trips\n");
    for s in sessions {
        for p in &s.points {
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{}",
                s.name,
                s.start_utc,
                s.plan,
                p.label.replace(',', ";"),
                p.kind.name(),
                p.support,
                p.theta0_deg,
                p.airspeed_mps,
                p.gust_frequency_hz
            ));
            for c in 0..names.len() {
                let (m, q) = p
                    .channels
                    .get(c)
                    .map_or((f64::NAN, f64::NAN), |v| (v.1, v.2));
                out.push_str(&format!(",{m:e},{q:e}"));
            }
            out.push_str(&format!(",{}\n", s.trips.len()));
        }
    }
    out
}

/// The summary page: sessions with their trips and links, the point table, the figure.
pub fn index(
    dir: &Path,
    sessions: &[SessionSummary],
    failed: &[(String, String)],
    figs: &[&Built],
) -> String {
    let n = dir.display().to_string();
    let mut h = page_head(
        &format!("gustrig campaign: {n}"),
        &format!("Campaign report: {n}"),
    );
    h.push_str(&format!(
        "<p>{} sessions, {} points.</p>\n",
        sessions.len(),
        sessions.iter().map(|s| s.points.len()).sum::<usize>(),
    ));
    for (name, why) in failed {
        h.push_str(&format!(
            "<p class=\"failed\" style=\"border:2px solid #c00;padding:6px\"><b>{}: no report</b>: {}</p>\n",
            esc(name),
            esc(why)
        ));
    }
    h.push_str("<h2>Sessions</h2>\n<table>\n<tr><th>session</th><th>start (UTC)</th><th>plan</th><th>points</th><th>trips</th></tr>\n");
    for s in sessions {
        h.push_str(&format!(
            "<tr><td class=\"l\"><a href=\"{}/index.html\">{}</a></td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}</td></tr>\n",
            esc(&s.report_dir),
            esc(&s.name),
            esc(&s.start_utc),
            esc(&s.plan),
            s.points.len(),
            if s.trips.is_empty() { "-".to_string() } else { esc(&s.trips.join("; ")) }
        ));
    }
    h.push_str("</table>\n<h2>Points</h2>\n<table>\n<tr><th>session</th><th>point</th><th>support</th><th>θ0 [deg]</th><th>U [m/s]</th><th>f [Hz]</th>");
    let names = channel_names(sessions).unwrap_or_default();
    for n in &names {
        h.push_str(&format!(
            "<th>{} RMS test / theory [{}]</th>",
            esc(n),
            unit(n)
        ));
    }
    h.push_str("</tr>\n");
    for s in sessions {
        for p in &s.points {
            h.push_str(&format!(
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{:.2}</td><td>{}</td>",
                esc(&s.name),
                esc(&p.label),
                esc(&p.support),
                if p.theta0_deg.is_finite() { format!("{}", p.theta0_deg) } else { "-".into() },
                p.airspeed_mps,
                if p.gust_frequency_hz > 0.0 { format!("{:.2}", p.gust_frequency_hz) } else { "-".into() }
            ));
            for c in 0..names.len() {
                let (m, q) = p
                    .channels
                    .get(c)
                    .map_or((f64::NAN, f64::NAN), |v| (v.1, v.2));
                h.push_str(&format!("<td>{} / {}</td>", fmt(m), fmt(q)));
            }
            h.push_str("</tr>\n");
        }
    }
    h.push_str("</table>\n<p><a href=\"campaign.csv\">campaign.csv</a>: the same table.</p>\n");
    for b in figs {
        let stem = &b.figure.stem;
        h.push_str(&format!(
            "<h2>{}</h2>\n<p>{}</p>\n<img src=\"{stem}.png\" alt=\"{}\">\n<p><a href=\"{stem}.svg\">SVG</a> · <a href=\"{stem}.csv\">CSV</a></p>\n",
            esc(&b.figure.title),
            esc(&b.caption),
            esc(&b.figure.title)
        ));
    }
    h.push_str("</body></html>\n");
    h
}
