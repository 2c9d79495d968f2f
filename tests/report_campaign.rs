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
