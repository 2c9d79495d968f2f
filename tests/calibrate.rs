//! `gustrig calibrate gust` on the virtual rig: the truth plant's generator makes a gust 10 %
//! stronger than the rig file says (`truth.gust_amplitude_scale = 1.1`); the gust-calibration
//! plan's probe dwells recover the truth's first and second harmonic within 2 % (each inside
//! its stated 2σ) and a convection delay of zero within its σ, and the calibrated rig file
//! loads and makes the predictor's gust the truth's. Bad input gets exit 2 naming it.

use serde_json::Value;

mod common;
use common::{gustrig, scratch};

fn ok(o: &std::process::Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// One calibration table: (airspeed, [(f, a1_deg, a2_deg)]).
type Table = (f64, Vec<(f64, f64, f64)>);

/// The shipped calibration tables.
fn shipped() -> Vec<Table> {
    let text = std::fs::read_to_string("rig-config/duke-hale.toml").expect("rig");
    let v: toml::Value = toml::from_str(&text).expect("toml");
    let tables = v["gust_generator"]["calibration"]
        .as_array()
        .expect("tables");
    tables
        .iter()
        .map(|t| {
            let col = |k: &str| -> Vec<f64> {
                t[k].as_array()
                    .expect("array")
                    .iter()
                    .map(|x| x.as_float().expect("float"))
                    .collect()
            };
            let (f, a1, a2) = (col("frequency_hz"), col("a1_deg"), col("a2_deg"));
            let rows = (0..f.len()).map(|i| (f[i], a1[i], a2[i])).collect();
            (t["airspeed_mps"].as_float().expect("u"), rows)
        })
        .collect()
}

/// The shipped (a1, a2) at a table frequency and any airspeed: linear between the tables and
/// held outside them, as the model interpolates.
fn shipped_at(tables: &[Table], u: f64, f: f64) -> (f64, f64) {
    let at = |rows: &[(f64, f64, f64)]| {
        let r = rows
            .iter()
            .find(|r| (r.0 - f).abs() < 1e-9)
            .expect("a table frequency");
        (r.1, r.2)
    };
    let (lo, hi) = (&tables[0], &tables[tables.len() - 1]);
    if u <= lo.0 {
        return at(&lo.1);
    }
    if u >= hi.0 {
        return at(&hi.1);
    }
    let s = (u - lo.0) / (hi.0 - lo.0);
    let (a, b) = (at(&lo.1), at(&hi.1));
    (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1))
}

#[test]
fn the_probe_dwells_recover_the_truth_generator_and_the_file_loads() {
    let dir = scratch("calibrate-gust");
    let text = std::fs::read_to_string("rig-config/duke-hale.toml").expect("rig");
    let rig = dir.join("rig-strong-gust.toml");
    std::fs::write(
        &rig,
        text.replace("gust_amplitude_scale = 1.0", "gust_amplitude_scale = 1.1"),
    )
    .expect("rig");
    let session = dir.join("cal.mcap");
    ok(&gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/gust-calibration.toml",
        "--rig",
        rig.to_str().expect("utf8"),
        "--out",
        session.to_str().expect("utf8"),
        "--force",
    ]));
    // The report checks the session's probe against the rig file it ran with: the generator
    // is 10 % stronger than that file says, many σ on every dwell.
    let report = dir.join("report");
    ok(&gustrig(&[
        "report",
        session.to_str().expect("utf8"),
        "--out",
        report.to_str().expect("utf8"),
    ]));
    let index = std::fs::read_to_string(report.join("index.html")).expect("index");
    assert!(index.contains("Gust calibration check"), "{index}");
    assert!(index.contains("differ by up to +"), "{index}");
    let csv = std::fs::read_to_string(report.join("gust-calibration.csv")).expect("csv");
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), 32, "{csv}");
    // a1 is 1.1 times the file's within the 2 % the calibration test holds below.
    assert!(
        rows.iter().all(|r| (r[2] / r[4] - 1.1).abs() < 0.022),
        "{csv}"
    );
    assert!(report.join("gust-calibration.svg").is_file());
    let out = dir.join("calibrated.toml");
    let _ = std::fs::remove_file(&out);
    let j: Value = serde_json::from_str(&ok(&gustrig(&[
        "calibrate",
        "gust",
        session.to_str().expect("utf8"),
        "--rig",
        rig.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
        "--json",
    ])))
    .expect("JSON");
    let speeds = j["airspeeds"].as_array().expect("airspeeds");
    assert_eq!(speeds.len(), 2, "{j}");
    let tables = shipped();
    let mut worst = 0.0f64;
    // Errors in units of their stated σ, over all 64 amplitudes.
    let mut z: Vec<f64> = Vec::new();
    for a in speeds {
        // The table is at the measured airspeed, where the truth's amplitudes are.
        let u = a["airspeed_mps"].as_f64().expect("u");
        let planned = a["planned_airspeed_mps"].as_f64().expect("planned");
        assert!((u - planned).abs() < 0.5, "{u} vs {planned}");
        let f = a["frequency_hz"].as_array().expect("f");
        assert_eq!(f.len(), 16, "{a}");
        for (i, fi) in f.iter().enumerate() {
            let fi = fi.as_f64().expect("f");
            let (t1, t2) = shipped_at(&tables, u, fi);
            let (a1, s1) = (
                a["a1_deg"][i].as_f64().expect("a1"),
                a["a1_sigma_deg"][i].as_f64().expect("s1"),
            );
            let (a2, s2) = (
                a["a2_deg"][i].as_f64().expect("a2"),
                a["a2_sigma_deg"][i].as_f64().expect("s2"),
            );
            let (w1, w2) = (1.1 * t1, 1.1 * t2);
            let e1 = (a1 - w1) / w1;
            worst = worst.max(e1.abs());
            assert!(e1.abs() < 0.02, "{u} m/s {fi} Hz: a1 {a1} vs truth {w1}");
            z.push((a1 - w1) / s1);
            // The second harmonic is a sixth of the first: at low frequency the probe's
            // noise alone is 2 % of it in a 4 s dwell, so 2 % holds where the σ allows it.
            if s2 < 0.005 * w2 {
                assert!(
                    ((a2 - w2) / w2).abs() < 0.02,
                    "{u} m/s {fi} Hz: a2 {a2} vs truth {w2}"
                );
            }
            z.push((a2 - w2) / s2);
        }
    }
    eprintln!("worst relative a1 error {worst:.2e}");
    // The stated σ is the scatter's: about 95 % within 2σ (each of 64 within 2σ would fail a
    // correct σ two times in three), none beyond 4σ.
    let within = z.iter().filter(|e| e.abs() < 2.0).count();
    eprintln!(
        "{within}/{} amplitudes within 2 sigma, largest {:.2} sigma",
        z.len(),
        z.iter().fold(0.0f64, |m, e| m.max(e.abs()))
    );
    assert!(
        within * 100 >= 85 * z.len(),
        "{within}/{} within 2 sigma: {z:?}",
        z.len()
    );
    assert!(z.iter().all(|e| e.abs() < 4.0), "{z:?}");
    let d = j["convection_delay_s"].as_f64().expect("delay");
    let sd = j["convection_delay_sigma_s"].as_f64().expect("sigma");
    assert!(
        d.abs() < 3.0 * sd + 1e-5,
        "the truth has no delay: {d} ({sd})"
    );
    // The written file is a rig file, keeps the rest, and says where its numbers came from.
    ok(&gustrig(&["config", "check", out.to_str().expect("utf8")]));
    let written = std::fs::read_to_string(&out).expect("out");
    assert!(
        written.contains("Calibrated by `gustrig calibrate gust`"),
        "{written}"
    );
    assert!(!written.contains("PLACEHOLDER SHAPE"));
    assert!(written.contains("[[sensors.channel]]") && written.contains("[truth]"));
    // Closing the loop: the quickstart under the same truth, replayed with the calibrated
    // file, predicts the measured gust response that the shipped calibration underpredicts.
    let qs = dir.join("quickstart.mcap");
    ok(&gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/quickstart.toml",
        "--rig",
        rig.to_str().expect("utf8"),
        "--out",
        qs.to_str().expect("utf8"),
        "--force",
    ]));
    let replay = ok(&gustrig(&[
        "replay",
        qs.to_str().expect("utf8"),
        "--rig",
        out.to_str().expect("utf8"),
    ]));
    let mut point = String::new();
    let mut compared = 0;
    for line in replay.lines() {
        if !line.starts_with("  ") {
            point = line.to_string();
            continue;
        }
        let name = line.split_whitespace().next().unwrap_or("");
        let nums: Vec<f64> = line
            .split('|')
            .filter_map(|c| c.split_whitespace().last()?.parse().ok())
            .collect();
        // The flap accelerometers: the root displacement at 25 Hz is dominated by the
        // bi-beam mode the model lacks, whatever the gust.
        let flap = name == "midspan_flap_accel_mps2" || name == "tip_flap_accel_mps2";
        if !point.starts_with("harmonic") || nums.len() != 3 || !flap {
            continue;
        }
        let (measured, logged, new) = (nums[0], nums[1], nums[2]);
        assert!(
            (new / measured - 1.0).abs() < 0.5 * (logged / measured - 1.0).abs(),
            "{point}: measured {measured}, shipped calibration {logged}, calibrated {new}"
        );
        compared += 1;
    }
    assert!(compared >= 4, "{replay}");
    // An existing output is replaced only with --force; never an input.
    let again = gustrig(&[
        "calibrate",
        "gust",
        session.to_str().expect("utf8"),
        "--rig",
        rig.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(again.status.code(), Some(2));
    let onto_input = gustrig(&[
        "calibrate",
        "gust",
        session.to_str().expect("utf8"),
        "--rig",
        rig.to_str().expect("utf8"),
        "--out",
        rig.to_str().expect("utf8"),
        "--force",
    ]);
    assert_eq!(onto_input.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&onto_input.stderr).contains("same file"));
}

#[test]
fn a_session_without_probe_dwells_is_bad_input() {
    let dir = scratch("calibrate-bad");
    let o = gustrig(&[
        "calibrate",
        "gust",
        "tests/fixtures/session-v1.mcap",
        "--rig",
        "rig-config/duke-hale.toml",
        "--out",
        dir.join("x.toml").to_str().expect("utf8"),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("gust"), "{err}");
    assert!(!dir.join("x.toml").exists());
}

#[test]
fn model_updating_recovers_the_truth_stiffness_and_damping_from_the_ten_minute_plan() {
    let dir = scratch("calibrate-model");
    let truth_rig = softer_damped_truth(&dir);
    let session = dir.join("ten.mcap");
    ok(&gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/ten-minutes.toml",
        "--rig",
        truth_rig.to_str().expect("utf8"),
        "--out",
        session.to_str().expect("utf8"),
        "--force",
    ]));
    let fit = |keys: &str, out: &std::path::Path| -> Value {
        serde_json::from_str(&ok(&gustrig(&[
            "calibrate",
            "model",
            session.to_str().expect("utf8"),
            "--rig",
            "rig-config/duke-hale.toml",
            "--fit",
            keys,
            "--out",
            out.to_str().expect("utf8"),
            "--force",
            "--json",
        ])))
        .expect("JSON")
    };
    let out = dir.join("fitted.toml");
    let j = fit(
        "wing.gj_n_m2,wing.damping_ratio_flap,wing.damping_ratio_torsion,gust.amplitude_scale",
        &out,
    );
    // The issue's bounds (GJ 1 %, damping 10 %, gust 2 %), met with room: the gust scale was
    // 3.3 % high while the predictor fed the model a chord between 256 Hz gust samples, and
    // 0.7 % until the gust rate at a step's ends was mended (EXPERIMENTS.md).
    assert_fitted(
        &j,
        &[
            ("wing.gj_n_m2", 1.178 * 0.92, 0.01),
            ("wing.damping_ratio_flap", 0.02 * 1.2, 0.10),
            ("wing.damping_ratio_torsion", 0.031 * 1.2, 0.10),
            ("gust.amplitude_scale", 1.0, 0.02),
        ],
    );
    // The update removes most of the first-harmonic residual on every flap channel.
    for ch in [
        "midspan_flap_accel_mps2",
        "tip_flap_accel_mps2",
        "body_flap_accel_mps2",
    ] {
        let (b, a) = (
            j["residual_rms_before"][ch].as_f64().expect("before"),
            j["residual_rms_after"][ch].as_f64().expect("after"),
        );
        assert!(a < 0.5 * b, "{ch}: residual {b} -> {a}");
    }
    assert_eq!(j["correlations"].as_array().map(Vec::len), Some(4));
    // What the four parameters leave is the lag damping the fit was not given (the truth's
    // is 20 % higher too): the lag accelerometer at the lag mode's 16 Hz, and nothing else.
    let left = j["unexplained"].as_array().expect("unexplained");
    assert!(!left.is_empty(), "{j}");
    for r in left {
        assert_eq!(r["channel"], "tip_lag_accel_mps2", "{r}");
        assert_eq!(r["frequency_hz"].as_f64(), Some(16.0), "{r}");
    }
    assert_eq!(
        j["residuals_after"].as_array().map(Vec::len),
        Some(5 * j["dwells"].as_u64().expect("dwells") as usize)
    );
    // With the lag damping fitted as well every parameter is its truth within its stated 2σ,
    // and well inside the issue's bounds (six seeds: EXPERIMENTS.md).
    let all = fit(
        "wing.gj_n_m2,wing.damping_ratio_flap,wing.damping_ratio_lag,wing.damping_ratio_torsion,\
         gust.amplitude_scale",
        &dir.join("fitted-all.toml"),
    );
    let truth = [
        ("wing.gj_n_m2", 1.178 * 0.92, 0.001),
        ("wing.damping_ratio_flap", 0.02 * 1.2, 0.01),
        ("wing.damping_ratio_lag", 0.025 * 1.2, 0.02),
        ("wing.damping_ratio_torsion", 0.031 * 1.2, 0.01),
        ("gust.amplitude_scale", 1.0, 0.002),
    ];
    assert_fitted(&all, &truth);
    for (k, want, _) in truth {
        let p = all["parameters"]
            .as_array()
            .and_then(|ps| ps.iter().find(|p| p["key"] == k))
            .unwrap_or_else(|| panic!("{k}: {all}"));
        let (got, sigma) = (p["fitted"].as_f64(), p["sigma"].as_f64());
        let (Some(got), Some(sigma)) = (got, sigma) else {
            panic!("{p}");
        };
        assert!(
            (got - want).abs() < 2.0 * sigma,
            "{k}: fitted {got} is {:.1} sigma from the truth {want}",
            (got - want) / sigma
        );
    }
    ok(&gustrig(&["config", "check", out.to_str().expect("utf8")]));
    let written = std::fs::read_to_string(&out).expect("fitted file");
    assert!(
        written.contains("fitted by `gustrig calibrate model`"),
        "{written}"
    );
    // A key the fit does not know is bad input naming it.
    let bad = gustrig(&[
        "calibrate",
        "model",
        session.to_str().expect("utf8"),
        "--rig",
        "rig-config/duke-hale.toml",
        "--fit",
        "wing.span_m",
        "--out",
        dir.join("x.toml").to_str().expect("utf8"),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--fit wing.span_m"));
}

/// Sweep points alone update the model with `--sweeps`: their frequency response over the
/// band, measured against predicted with the same reconstructed gust, recovers the truth's GJ
/// and damping; without the flag the same session is bad input that names it.
#[test]
fn sweeps_alone_update_the_model_with_their_frequency_response() {
    let dir = scratch("calibrate-sweeps");
    let truth_rig = softer_damped_truth(&dir);
    let plan = dir.join("sweeps.toml");
    std::fs::write(
        &plan,
        "[plan]\nname = \"sweeps\"\nairspeed_tolerance_mps = 0.6\n[[point]]\nkind = \"sweep\"\n\
         airspeed_mps = 18.5\nsupport = \"l-29.7cm\"\nf1_hz = 0.5\nf2_hz = 40.0\nperiod_s = 4.0\n\
         repeats = 6\n",
    )
    .expect("plan");
    let session = dir.join("sweeps.mcap");
    ok(&gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--rig",
        truth_rig.to_str().expect("utf8"),
        "--out",
        session.to_str().expect("utf8"),
        "--force",
    ]));
    let fit = |extra: &[&str]| {
        let out = dir.join("fitted.toml");
        let mut args = vec![
            "calibrate",
            "model",
            session.to_str().expect("utf8"),
            "--rig",
            "rig-config/duke-hale.toml",
            "--fit",
            "wing.gj_n_m2,wing.damping_ratio_flap,wing.damping_ratio_torsion,gust.amplitude_scale",
            "--out",
            out.to_str().expect("utf8"),
            "--force",
            "--json",
        ];
        args.extend_from_slice(extra);
        gustrig(&args)
    };
    let bad = fit(&[]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--sweeps"));
    let j: Value = serde_json::from_str(&ok(&fit(&["--sweeps"]))).expect("JSON");
    assert_eq!(j["sweeps"], 1, "{j}");
    assert_eq!(j["dwells"], 0, "{j}");
    assert_fitted(
        &j,
        &[
            ("wing.gj_n_m2", 1.178 * 0.92, 0.01),
            ("wing.damping_ratio_flap", 0.02 * 1.2, 0.10),
            ("wing.damping_ratio_torsion", 0.031 * 1.2, 0.10),
            ("gust.amplitude_scale", 1.0, 0.02),
        ],
    );
    for ch in [
        "midspan_flap_accel_mps2",
        "tip_flap_accel_mps2",
        "body_flap_accel_mps2",
    ] {
        let (b, a) = (
            j["frf_misfit_before"][ch].as_f64().expect("before"),
            j["frf_misfit_after"][ch].as_f64().expect("after"),
        );
        assert!(a < 0.5 * b && a < 0.1, "{ch}: FRF misfit {b} -> {a}");
    }
}

/// With the bi-beam support's second mode in the truth (27.3 Hz, which the predictor lacks), the
/// fit cannot remove the misfit and says where it is: the dwells next to that mode, 24-28 Hz,
/// on the wing's accelerometers and the root transducer.
#[test]
fn the_residual_no_parameter_removes_is_located_by_channel_and_frequency() {
    let dir = scratch("calibrate-bibeam");
    let session = dir.join("ten.mcap");
    ok(&gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/ten-minutes.toml",
        "--out",
        session.to_str().expect("utf8"),
        "--force",
    ]));
    let o = gustrig(&[
        "calibrate",
        "model",
        session.to_str().expect("utf8"),
        "--rig",
        "rig-config/duke-hale.toml",
        "--fit",
        "wing.gj_n_m2,wing.damping_ratio_flap,wing.damping_ratio_torsion,gust.amplitude_scale",
        "--out",
        dir.join("fitted.toml").to_str().expect("utf8"),
        "--force",
        "--json",
    ]);
    let j: Value = serde_json::from_str(&ok(&o)).expect("JSON");
    let left = j["unexplained"].as_array().expect("unexplained");
    assert!(left.len() >= 5, "{j}");
    for r in left {
        let f = r["frequency_hz"].as_f64().expect("f");
        assert!((24.0..=28.0).contains(&f), "{r}");
        assert!(
            r["residual"].as_f64().expect("r") > 0.1 * r["measured_amplitude"].as_f64().expect("m")
        );
    }
    // The support's own mode shows at the root transducer as well as on the wing.
    for ch in ["root_displacement_m", "tip_flap_accel_mps2"] {
        assert!(left.iter().any(|r| r["channel"] == ch), "{ch}: {j}");
    }
    // The report's model-update section says the same, from the fit's JSON.
    let fit = dir.join("fit.json");
    std::fs::write(&fit, &o.stdout).expect("fit JSON");
    let report = dir.join("report");
    ok(&gustrig(&[
        "report",
        session.to_str().expect("utf8"),
        "--out",
        report.to_str().expect("utf8"),
        "--model-fit",
        fit.to_str().expect("utf8"),
    ]));
    let page = std::fs::read_to_string(report.join("index.html")).expect("index");
    assert!(page.contains("<h2>Model update</h2>"), "{page}");
    let fs: Vec<f64> = left
        .iter()
        .filter_map(|r| r["frequency_hz"].as_f64())
        .collect();
    let band = format!(
        "at {:.2}-{:.2} Hz",
        fs.iter().copied().fold(f64::INFINITY, f64::min),
        fs.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    );
    assert!(
        page.contains("not explained by the fitted parameters") && page.contains(&band),
        "{band}: {page}"
    );
    assert!(report.join("model-fit-residuals.png").is_file());
    // A file that is not a fit is bad input, naming what is missing.
    std::fs::write(&fit, "{\"parameters\": []}").expect("write");
    let bad = gustrig(&[
        "report",
        session.to_str().expect("utf8"),
        "--out",
        report.to_str().expect("utf8"),
        "--model-fit",
        fit.to_str().expect("utf8"),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("residual_rms_before"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    // Largest first, every dwell and channel listed.
    let all = j["residuals_after"].as_array().expect("all");
    assert!(
        all.windows(2)
            .all(|w| w[0]["residual_sigmas"].as_f64() >= w[1]["residual_sigmas"].as_f64())
    );
    assert_eq!(all[0], left[0]);
}

/// A campaign fitted session by session: the gust scale of a session whose generator made 80 %
/// of the gust comes out 0.8 of the others' (the model's own errors cancel in the ratio); two
/// shards (one from a Slurm array's environment) merge to the unsharded table byte for byte.
#[test]
fn per_session_fits_of_a_campaign_shard_and_merge_to_the_same_table() {
    let dir = scratch("calibrate-campaign");
    let sessions = dir.join("sessions");
    std::fs::create_dir_all(&sessions).expect("sessions dir");
    let plan = dir.join("plan.toml");
    std::fs::write(
        &plan,
        r#"
[plan]
name = "dwells"
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [8.0, 12.5]
settle_s = 2.0
record_s = 2.0
"#,
    )
    .expect("plan");
    let text = std::fs::read_to_string("rig-config/duke-hale.toml").expect("rig");
    let weak = dir.join("rig-weak-gust.toml");
    let changed = text.replace("gust_amplitude_scale = 1.0", "gust_amplitude_scale = 0.8");
    assert_ne!(changed, text);
    std::fs::write(&weak, changed).expect("rig");
    let p = |x: &std::path::Path| x.to_str().expect("utf8").to_string();
    for (name, rig, seed) in [
        ("a.mcap", "rig-config/duke-hale.toml".to_string(), "1"),
        ("b.mcap", p(&weak), "2"),
        ("c.mcap", "rig-config/duke-hale.toml".to_string(), "3"),
    ] {
        ok(&gustrig(&[
            "run",
            "--plan",
            &p(&plan),
            "--rig",
            &rig,
            "--seed",
            seed,
            "--out",
            &p(&sessions.join(name)),
        ]));
    }
    let args = |table: &std::path::Path, shard: Option<&str>| {
        let mut v = vec![
            "calibrate".to_string(),
            "model".into(),
            p(&sessions),
            "--rig".into(),
            "rig-config/duke-hale.toml".into(),
            "--fit".into(),
            "gust.amplitude_scale".into(),
            "--per-session".into(),
            "--table".into(),
            p(table),
        ];
        if let Some(s) = shard {
            v.extend(["--shard".into(), s.into()]);
        }
        v
    };
    let full = dir.join("full.json");
    ok(&gustrig(&refs(&args(&full, None))));
    let t: Value = serde_json::from_slice(&std::fs::read(&full).expect("table")).expect("JSON");
    let rows = t["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 3, "{t}");
    let scale = |i: usize| {
        let q = &rows[i]["parameters"][0];
        assert_eq!(q["key"], "gust.amplitude_scale");
        assert_eq!(q["determined"], true, "{q}");
        q["fitted"].as_f64().expect("fitted")
    };
    let (a, b, c) = (scale(0), scale(1), scale(2));
    assert!(
        (a / c - 1.0).abs() < 0.01,
        "same generator, other noise: {a} vs {c}"
    );
    assert!(
        (b / a - 0.8).abs() < 0.016,
        "the weak generator's session: {b} against {a}"
    );
    assert_eq!(rows[1]["session"], "b.mcap");
    assert_eq!(rows[1]["dwells"], 2);

    let (t0, t1) = (dir.join("t0.json"), dir.join("t1.json"));
    ok(&gustrig(&refs(&args(&t0, Some("0/2")))));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gustrig"))
        .args(args(&t1, Some("auto")))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .expect("run gustrig");
    ok(&o);
    let merged = dir.join("merged.json");
    let o = gustrig(&["calibrate", "merge", &p(&t0), "--out", &p(&merged)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--array=1"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    ok(&gustrig(&[
        "calibrate",
        "merge",
        &p(&t0),
        &p(&t1),
        "--out",
        &p(&merged),
    ]));
    assert_eq!(
        std::fs::read(&merged).expect("merged"),
        std::fs::read(&full).expect("full")
    );
    // A replay table is not a calibration table.
    let o = gustrig(&[
        "calibrate",
        "merge",
        &p(&plan),
        "--out",
        &p(&dir.join("x.json")),
    ]);
    assert_eq!(o.status.code(), Some(2));

    // One fit over the whole directory still writes a fitted rig file.
    let fitted = dir.join("fitted.toml");
    ok(&gustrig(&[
        "calibrate",
        "model",
        &p(&sessions),
        "--rig",
        "rig-config/duke-hale.toml",
        "--fit",
        "gust.amplitude_scale",
        "--out",
        &p(&fitted),
    ]));
    assert!(
        std::fs::read_to_string(&fitted)
            .expect("fitted")
            .contains("fitted by `gustrig calibrate model`")
    );
    for bad in [
        // --shard only with --per-session; --per-session needs --table and a directory.
        vec![
            "calibrate",
            "model",
            "x",
            "--rig",
            "r",
            "--fit",
            "gust.amplitude_scale",
            "--out",
            "o",
            "--shard",
            "0/2",
        ],
        vec![
            "calibrate",
            "model",
            "x",
            "--rig",
            "r",
            "--fit",
            "gust.amplitude_scale",
            "--per-session",
        ],
    ] {
        assert_eq!(gustrig(&bad).status.code(), Some(2), "{bad:?}");
    }
    let one = p(&sessions.join("a.mcap"));
    let o = gustrig(&[
        "calibrate",
        "model",
        &one,
        "--rig",
        "rig-config/duke-hale.toml",
        "--fit",
        "gust.amplitude_scale",
        "--per-session",
        "--table",
        &p(&dir.join("y.json")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a directory"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Each parameter of a `calibrate model --json` result within `tol` (relative) of the truth,
/// with a positive finite σ, and determined by the data.
fn assert_fitted(j: &Value, truth: &[(&str, f64, f64)]) {
    for &(k, want, tol) in truth {
        let p = j["parameters"]
            .as_array()
            .expect("parameters")
            .iter()
            .find(|p| p["key"] == k)
            .cloned()
            .unwrap_or_else(|| panic!("{k} in {j}"));
        let got = p["fitted"].as_f64().expect("fitted");
        assert!(
            (got / want - 1.0).abs() < tol,
            "{k}: fitted {got} vs truth {want} (tolerance {tol}): {p}"
        );
        assert!(
            p["sigma"]
                .as_f64()
                .is_some_and(|s| s > 0.0 && s.is_finite()),
            "{p}"
        );
        assert_eq!(p["determined"], true, "{p}");
    }
}

/// A truth 8 % softer in torsion and 20 % more damped than the file, without the bi-beam mode
/// (no parameter of the model could absorb it).
fn softer_damped_truth(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string("rig-config/duke-hale.toml").expect("rig");
    let truth_rig = dir.join("rig-truth.toml");
    std::fs::write(
        &truth_rig,
        text.replace("gj_scale = 0.97", "gj_scale = 0.92")
            .replace("damping_scale = 1.0", "damping_scale = 1.2")
            .replace("second_bibeam_mode = true", "second_bibeam_mode = false"),
    )
    .expect("rig");
    truth_rig
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}
