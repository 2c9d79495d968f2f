//! End-to-end: `gustrig report DIR` over a tunnel day's sessions writes each session's report,
//! a summary page with a row per session and point (support and θ0 from the session's plan),
//! `campaign.csv`, and the frequency responses of all sessions overlaid by support; a
//! session that cannot be reported is named and fails the command after the rest.

mod common;
use common::{gustrig, scratch};

fn plan(support: &str) -> String {
    format!(
        "[plan]\nname = \"day-{support}\"\n[[point]]\nkind = \"harmonic\"\nairspeed_mps = 18.5\n\
         support = \"{support}\"\nfrequencies_hz = [8.0, 12.5]\nsettle_s = 1.0\nrecord_s = 1.0\n"
    )
}

fn s(p: &std::path::Path) -> &str {
    p.to_str().expect("utf8")
}

#[test]
fn a_campaign_report_summarises_every_session_and_overlays_the_supports() {
    let dir = scratch("report-campaign");
    let sessions = dir.join("sessions");
    std::fs::create_dir_all(&sessions).expect("dir");
    for (name, support, seed) in [
        ("1-soft.mcap", "l-29.7cm", "1"),
        ("2-soft.mcap", "l-29.7cm", "2"),
        ("3-stiff.mcap", "l-9.7cm", "3"),
    ] {
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(&p, plan(support)).expect("plan");
        let o = gustrig(&[
            "run",
            "--plan",
            s(&p),
            "--seed",
            seed,
            "--out",
            s(&sessions.join(name)),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let out = dir.join("report");
    let o = gustrig(&["report", s(&sessions), "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for stem in ["1-soft", "2-soft", "3-stiff"] {
        assert!(
            out.join(stem).join("index.html").is_file(),
            "{stem}'s own report"
        );
    }
    let csv = std::fs::read_to_string(out.join("campaign.csv")).expect("campaign.csv");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 6, "three sessions of two points: {csv}");
    assert_eq!(
        rows.iter().filter(|r| r.contains(",l-9.7cm,")).count(),
        2,
        "{csv}"
    );
    assert!(
        rows[0].starts_with("1-soft.mcap,20"),
        "start time in UTC: {}",
        rows[0]
    );
    let html = std::fs::read_to_string(out.join("index.html")).expect("index");
    for want in [
        "href=\"1-soft/index.html\"",
        "href=\"3-stiff/index.html\"",
        "campaign_frf.png",
        "l-9.7cm",
    ] {
        assert!(html.contains(want), "{want} in the summary page");
    }
    // The overlay: per channel, a test and a theory series per support.
    let svg = std::fs::read_to_string(out.join("campaign_frf.svg")).expect("svg");
    for series in [
        "l-29.7cm test",
        "l-29.7cm theory",
        "l-9.7cm test",
        "l-9.7cm theory",
    ] {
        assert_eq!(
            svg.matches(series).count(),
            5,
            "{series}: one per channel panel"
        );
    }
    let frf = std::fs::read_to_string(out.join("campaign_frf.csv")).expect("frf csv");
    assert_eq!(frf.lines().count(), 1 + 6);

    // A damaged session: the others are still reported, the page names it, exit 1.
    std::fs::write(sessions.join("4-broken.mcap"), b"not an mcap file").expect("write");
    let out2 = dir.join("report2");
    let o = gustrig(&["report", s(&sessions), "--out", s(&out2)]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("4-broken.mcap"));
    let html = std::fs::read_to_string(out2.join("index.html")).expect("index");
    assert!(html.contains("4-broken.mcap: no report"));
    assert!(out2.join("3-stiff").join("index.html").is_file());
    // A directory without sessions is bad input.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    assert_eq!(
        gustrig(&["report", s(&empty), "--out", s(&dir.join("r3"))])
            .status
            .code(),
        Some(2)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The frequency response carries the model's continuous curve under the dwells (the 8 Hz
/// lag resonance between the quickstart's 4 and 12.5 Hz points shows), and at each tested
/// frequency the curve agrees with the dwell's own prediction.
#[test]
fn the_frequency_response_has_the_model_curve_under_its_points() {
    let dir = scratch("report-curve");
    let session = dir.join("q.mcap");
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/quickstart.toml",
        "--out",
        s(&session),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("report");
    let o = gustrig(&["report", s(&session), "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let curve = std::fs::read_to_string(out.join("frequency_response_model.csv")).expect("curve");
    let header: Vec<&str> = curve.lines().next().expect("header").split(',').collect();
    let rows: Vec<Vec<f64>> = curve
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), 80);
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let at = |f: f64, c: usize| {
        rows.iter()
            .min_by(|a, b| (a[0] - f).abs().total_cmp(&(b[0] - f).abs()))
            .map(|r| r[c])
            .expect("rows")
    };
    // The lag resonance between the test points: well above both neighbours.
    let lag = col("tip_lag_accel_mps2_rms");
    let peak = rows
        .iter()
        .filter(|r| (6.0..10.0).contains(&r[0]))
        .map(|r| r[lag])
        .fold(0.0, f64::max);
    assert!(
        peak > 5.0 * at(4.0, lag) && peak > 5.0 * at(12.5, lag),
        "{peak}"
    );
    // At the tested frequencies the curve is the dwells' theory (the grid point nearest).
    let fr = std::fs::read_to_string(out.join("frequency_response.csv")).expect("points");
    for line in fr.lines().skip(1) {
        let v: Vec<&str> = line.rsplitn(9, ',').collect();
        // rsplitn: ratio, predicted, measured, channel, samples, airspeed, f, kind, rest.
        let (predicted, channel, f): (f64, &str, f64) = (
            v[1].parse().expect("predicted"),
            v[3],
            v[6].parse().expect("frequency"),
        );
        let name = format!("{channel}_rms");
        if !header.contains(&name.as_str()) || channel == "tip_lag_accel_mps2" {
            // The lag response near 4 Hz is the slope of a resonance where a 0.27 Hz grid
            // step moves it by a factor.
            continue;
        }
        let c = at(f, col(&name));
        assert!(
            (c / predicted - 1.0).abs() < 0.05,
            "{channel} at {f} Hz: curve {c} against the dwell's prediction {predicted}"
        );
    }
    let svg = std::fs::read_to_string(out.join("frequency_response.svg")).expect("svg");
    // Every channel of the session, the tip-body accelerometer included.
    assert_eq!(svg.matches("model curve").count(), 5, "every study channel");
    let _ = std::fs::remove_dir_all(&dir);
}
