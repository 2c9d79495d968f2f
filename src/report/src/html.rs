//! `index.html`: the summary table and links to every figure's PNG, SVG and CSV.

use std::path::Path;

use super::data::Session;
use super::figures::Built;

pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The head of every report page (session and campaign): one style, so the pages read alike.
pub(crate) fn page_head(title: &str, heading: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{}</title>\n\
         <style>body{{font-family:sans-serif;margin:1.5em}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #bbb;padding:2px 6px;text-align:right}}\
         th{{background:#eee}}td.l{{text-align:left}}img{{max-width:100%}}</style></head><body>\n\
         <h1>{}</h1>\n",
        esc(title),
        esc(heading)
    )
}

pub(crate) fn fmt(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4e}")
    } else {
        "-".into()
    }
}

/// A metadata value that is a JSON object (the control limits) as a two-column table, so it
/// reads as limits and wraps on the page instead of one long line; None for other values.
fn json_object_table(v: &str) -> Option<String> {
    let serde_json::Value::Object(m) = serde_json::from_str::<serde_json::Value>(v).ok()? else {
        return None;
    };
    let mut t = String::from("<table class=\"limits\">");
    for (k, x) in &m {
        let text = match x {
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        t.push_str(&format!(
            "<tr><td class=\"l\">{}</td><td>{}</td></tr>",
            esc(k),
            esc(&text)
        ));
    }
    t.push_str("</table>");
    Some(t)
}

/// The session's page; `sections` (HTML, e.g. the model update's) go before the figures.
pub fn index(session_path: &Path, s: &Session, figs: &[&Built], sections: &[String]) -> String {
    let name = session_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut h = page_head(
        &format!("gustrig report: {name}"),
        &format!("Session report: {name}"),
    );
    for (tick, text, rearmed) in &s.trips {
        let at = *tick as f64 / s.sample_rate_hz;
        h.push_str(&match rearmed {
            None => format!(
                "<p class=\"partial\" style=\"border:2px solid #c00;padding:6px\"><b>PARTIAL \
                 REPORT: the run tripped at tick {tick} ({at:.2} s): {}.</b> What follows is \
                 what was recorded; a point the trip interrupted has no result.</p>\n",
                esc(text)
            ),
            Some(r) => format!(
                "<p class=\"trip\"><b>Trip at tick {tick} ({at:.2} s): {}</b>; re-armed by the \
                 operator at tick {r}, and the plan went on.</p>\n",
                esc(text)
            ),
        });
    }
    if !s.metadata.is_empty() {
        h.push_str("<h2>Session</h2>\n<table>\n");
        for (k, v) in &s.metadata {
            h.push_str(&format!(
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>\n",
                esc(k),
                json_object_table(v).unwrap_or_else(|| esc(v))
            ));
        }
        h.push_str("</table>\n");
    }
    if s.bad_messages > 0 {
        h.push_str(&format!(
            "<p><b>{} message(s) could not be decoded and were skipped.</b></p>\n",
            s.bad_messages
        ));
    }
    h.push_str(
        "<h2>Points: measured (test) vs predicted (theory) RMS</h2>\n<table>\n\
         <tr><th>segment</th><th>point</th><th>kind</th><th>f gust [Hz]</th><th>U [m/s]</th>\
         <th>samples</th><th>channel</th><th>measured RMS</th><th>predicted RMS</th><th>ratio</th></tr>\n",
    );
    for p in &s.points {
        let r = &p.result;
        let rows = r.channels.len().max(1);
        for (i, c) in r.channels.iter().enumerate() {
            h.push_str("<tr>");
            if i == 0 {
                h.push_str(&format!(
                    "<td rowspan=\"{rows}\">{}</td><td rowspan=\"{rows}\" class=\"l\">{}</td>\
                     <td rowspan=\"{rows}\">{}</td><td rowspan=\"{rows}\">{:.3}</td>\
                     <td rowspan=\"{rows}\">{:.2}</td><td rowspan=\"{rows}\">{}</td>",
                    r.segment,
                    esc(&r.label),
                    p.kind.name(),
                    r.gust_frequency_hz,
                    r.airspeed_mps,
                    r.samples
                ));
            }
            let ratio = match c.ratio {
                Some(v) if crate::figures::ratio_outside(v) => format!(
                    "<td class=\"outside\" style=\"background:#fdd\" title=\"outside the \
                     ±{:.0} % band\"><b>{v:.3}</b></td>",
                    crate::figures::RATIO_TOLERANCE * 100.0
                ),
                Some(v) => format!("<td>{v:.3}</td>"),
                None => "<td>-</td>".into(),
            };
            h.push_str(&format!(
                "<td class=\"l\">{}</td><td>{}</td><td>{}</td>{ratio}</tr>\n",
                esc(&c.channel),
                fmt(c.measured_rms),
                fmt(c.predicted_rms),
            ));
        }
    }
    h.push_str("</table>\n");
    for sec in sections {
        h.push_str(sec);
    }
    h.push_str("<h2>Figures</h2>\n");
    for f in figs {
        let stem = esc(&f.figure.stem);
        h.push_str(&format!(
            "<h3>{}</h3>\n<p>{} &mdash; <a href=\"{stem}.png\">PNG</a> \
             <a href=\"{stem}.svg\">SVG</a> <a href=\"{stem}.csv\">CSV</a></p>\n\
             <img src=\"{stem}.png\" alt=\"{stem}\">\n",
            esc(&f.figure.title),
            esc(&f.caption)
        ));
    }
    h.push_str("</body></html>\n");
    h
}
