//! End-to-end: `gustrig study` reproduces the physics the paper states (resonances, trends),
//! writes CSV/PNG/SVG/summary files that parse, merges shards into exactly the unsharded
//! result, and rejects bad arguments with exit 2 naming the argument.
//!
//! Sizes are reduced so that each test runs in about a second: a few gust frequencies around
//! the resonance being checked, 3 s of settling (the slowest structural transient, the lag
//! mode at 2.5 % damping, decays with a 0.4 s time constant) and 2 s records (512 samples,
//! an FFT length). Tolerances are stated where they are used.

use std::path::{Path, PathBuf};

use serde_json::Value;

mod common;
use common::{gustrig, scratch};

const RIG: &str = "rig-config/duke-hale.toml";
const SHORT: [&str; 4] = ["--settle-s", "3", "--record-s", "2"];

fn s(p: &Path) -> &str {
    p.to_str().expect("utf8 path")
}

/// Runs `gustrig study KIND --rig RIG --out DIR ARGS` and returns the summary.
fn study(kind: &str, out: &Path, args: &[&str]) -> Value {
    let mut all = vec!["study", kind, "--rig", RIG, "--out", s(out)];
    all.extend_from_slice(args);
    let o = gustrig(&all);
    assert!(
        o.status.success(),
        "{all:?}: exit {:?}\nstderr: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    let summary = read_json(&out.join("summary.json"));
    check_outputs(out, &summary);
    summary
}

fn read_json(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A CSV as (header, rows of cells).
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header line")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// Every file the summary lists exists and parses: CSV rows as wide as the header, with
/// numbers wherever a cell is not a mode kind or empty; PNG and SVG signatures; JSON.
fn check_outputs(dir: &Path, summary: &Value) {
    let files = summary["files"].as_array().expect("files list");
    assert!(files.iter().any(|f| f == "summary.json"));
    assert!(files.iter().any(|f| f == "cases.json"));
    for f in files {
        let name = f.as_str().expect("file name");
        let path = dir.join(name);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if name.ends_with(".csv") {
            let (header, rows) = read_csv(&path);
            assert!(!rows.is_empty(), "{name}: no rows");
            for r in &rows {
                assert_eq!(r.len(), header.len(), "{name}: ragged row {r:?}");
                for (cell, col) in r.iter().zip(&header) {
                    if !cell.is_empty() && !col.ends_with("_kind") {
                        let v: f64 = cell
                            .parse()
                            .unwrap_or_else(|_| panic!("{name}: {col} = `{cell}` is not a number"));
                        assert!(v.is_finite(), "{name}: {col} = {cell}");
                    }
                }
            }
        } else if name.ends_with(".png") {
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{name}: not a PNG");
        } else if name.ends_with(".svg") {
            let text = String::from_utf8(bytes).expect("svg is text");
            assert!(text.contains("<svg") && text.contains("</svg>"), "{name}");
        } else if name.ends_with(".json") {
            let v: Value = serde_json::from_slice(&bytes).expect("json");
            assert!(v.is_object(), "{name}");
        }
    }
    assert_eq!(summary["failed_cases"].as_array().map(Vec::len), Some(0));
}

/// `ours_value` of the comparison row whose quantity starts with `prefix`.
fn ours(summary: &Value, prefix: &str) -> f64 {
    summary["comparison"]
        .as_array()
        .expect("comparison rows")
        .iter()
        .find(|r| {
            r["quantity"]
                .as_str()
                .is_some_and(|q| q.starts_with(prefix))
        })
        .unwrap_or_else(|| panic!("no comparison row `{prefix}`"))["ours_value"]
        .as_f64()
        .unwrap_or_else(|| panic!("`{prefix}`: no value"))
}

fn near(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

/// Relative tolerance of our own numbers: the studies are deterministic, so a pinned value
/// moves only when the model or the analysis does (EXPERIMENTS.md's tables are held to the
/// model by `experiments_numbers.rs`; these hold what the tests below compare with the paper).
const PINNED: f64 = 1e-6;

/// `ours_value` of `prefix`, asserted equal to our pinned number.
fn pinned(summary: &Value, prefix: &str, want: f64) -> f64 {
    let got = ours(summary, prefix);
    assert!(
        near(got, want, PINNED),
        "`{prefix}`: {got:.9}, pinned at {want:.9}: the model or the analysis changed; \
         update the pin and EXPERIMENTS.md together"
    );
    got
}

/// Column `name` of a CSV as numbers.
fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    rows.iter().map(|r| r[i].parse().expect("number")).collect()
}

fn frequency_list(parts: &[(f64, f64, f64)]) -> String {
    let mut v = Vec::new();
    for &(lo, hi, step) in parts {
        let n = ((hi - lo) / step).round() as usize;
        v.extend((0..=n).map(|i| format!("{}", ((lo + i as f64 * step) * 100.0).round() / 100.0)));
    }
    v.join(",")
}

/// The soft support, U = 18.5 m/s (paper Figs. 8, 10, 13).
#[test]
fn harmonic_frf_soft_support_has_the_papers_resonances() {
    let out = scratch("study-frf-soft");
    let list = frequency_list(&[
        (0.6, 2.0, 0.1),
        (6.0, 10.0, 1.0),
        (14.0, 17.0, 0.5),
        (22.0, 33.0, 1.0),
    ]);
    let mut args = vec!["--frequency-list-hz", &list];
    args.extend_from_slice(&SHORT);
    let v = study("harmonic-frf", &out, &args);
    assert_eq!(v["study"], "harmonic-frf");
    // Rigid-body-like root mode: the paper's 1.06 Hz, with the spec's +-15 % for it (§9.3:
    // heavy aerodynamic damping moves the displacement peak below the in-vacuo 1.25 Hz).
    // Read per unit gust angle: the calibration's gust grows with frequency and pushes the
    // RMS peak itself up (to ~1.3 Hz), which the next check bounds.
    let per_gust = pinned(&v, "root displacement per unit gust angle", 1.052371343601);
    assert!(
        near(per_gust, 1.06, 0.15),
        "root per-gust peak {per_gust} Hz"
    );
    let rms_peak = pinned(&v, "root displacement resonance", 1.289889893172);
    assert!(
        (1.0..=1.6).contains(&rms_peak),
        "root RMS peak {rms_peak} Hz"
    );
    // Mid-span and tip flap acceleration at 25 Hz: 4 % is one grid step of 1 Hz (the
    // parabolic vertex is within it); the spec's model gives 25.05-25.4 Hz.
    for (q, pin) in [
        ("mid-span flap acceleration main", 25.226745690366),
        ("tip flap acceleration main", 25.025821867532),
    ] {
        let f = pinned(&v, q, pin);
        assert!(near(f, 25.0, 0.04), "{q}: {f} Hz");
    }
    // "The rms amplitude at midspan is larger than the amplitude at the wing tip."
    let ratio = pinned(&v, "mid-span over tip", 2.099479747272);
    assert!(ratio > 1.0, "mid-span/tip {ratio}");
    // Twist at 30.5 Hz: the one-mode torsion basis puts the mode at 30.9 Hz (spec §9.2); 3 %.
    let twist = pinned(&v, "tip twist main", 30.088828043002);
    assert!(near(twist, 30.5, 0.03), "twist {twist} Hz");
    // Lag at 8 Hz (the 16 Hz lag response to an 8 Hz gust): 5 %. Near 16 Hz this model has
    // two lag peaks of about equal height, the lag mode at 16 Hz and 15 Hz where the gust's
    // second harmonic (30 Hz) meets the torsion mode, so the largest in 12-20 Hz is within
    // 7 % of the paper's 16 Hz and one of the peaks within 3 %.
    let lag1 = pinned(
        &v,
        "tip lag acceleration: largest resonance below 12 Hz",
        8.022751809752,
    );
    let lag2 = pinned(
        &v,
        "tip lag acceleration: largest resonance in 12-20 Hz",
        14.977508827220,
    );
    assert!(near(lag1, 8.0, 0.05), "lag peak below 12 Hz: {lag1} Hz");
    assert!(near(lag2, 16.0, 0.07), "lag peak in 12-20 Hz: {lag2} Hz");
    let lag_peaks = v["findings"]["rms_peaks"]["tip_lag_accel_mps2"]
        .as_array()
        .expect("lag peaks");
    assert!(
        lag_peaks.iter().any(|p| p["frequency_hz"]
            .as_f64()
            .is_some_and(|f| near(f, 16.0, 0.03))),
        "no lag peak near 16 Hz: {lag_peaks:?}"
    );
    // The 8 Hz lag response is at twice the gust frequency (paper Fig. 14).
    let (h, rows) = read_csv(&out.join("frf.csv"));
    let f = column(&h, &rows, "frequency_hz");
    let dom = column(&h, &rows, "tip_lag_accel_dominant_hz");
    let i8 = f.iter().position(|x| *x == 8.0).expect("8 Hz row");
    assert!(
        (dom[i8] - 16.0).abs() < 0.6,
        "lag response at an 8 Hz gust: {} Hz",
        dom[i8]
    );
}

/// The stiff support: two root peaks, the rigid-body one larger (paper Fig. 15).
#[test]
fn harmonic_frf_stiff_support_has_two_root_peaks() {
    let out = scratch("study-frf-stiff");
    let list = frequency_list(&[(2.0, 9.0, 0.25)]);
    let mut args = vec!["--support", "l-9.7cm", "--frequency-list-hz", &list];
    args.extend_from_slice(&SHORT);
    let v = study("harmonic-frf", &out, &args);
    // The paper's 6.5 Hz: ours is 12.8 % above, as the spec's own model is (7.35 Hz, +13 %,
    // §9.3; EXPERIMENTS.md, Fig. 15: an extra ~0.07 kg at the root or a softer effective kr
    // would be needed). Held to 13 % so that a model moving further from the paper fails.
    let rigid = pinned(&v, "largest root displacement peak", 7.329715607637);
    assert!(near(rigid, 6.5, 0.13), "rigid-body root peak {rigid} Hz");
    // 3 Hz, the wing's first flap mode (in vacuo 3.02 Hz): ours is 2.4 % below; 3 %.
    let wing = pinned(&v, "second root displacement peak", 2.926663193732);
    assert!(near(wing, 3.0, 0.03), "wing flap root peak {wing} Hz");
    let peaks = v["findings"]["rms_peaks"]["root_displacement_m"]
        .as_array()
        .expect("root peaks");
    assert!(peaks[0]["frequency_hz"].as_f64() > peaks[1]["frequency_hz"].as_f64());
}

/// Fig. 4: only the first two flap modes depend on kr; the others sit at the paper's values.
#[test]
fn frequencies_vs_kr_only_the_first_two_flap_modes_move() {
    let out = scratch("study-freq");
    let v = study("frequencies-vs-kr", &out, &["--kr-points", "4"]);
    let modes = v["findings"]["modes"].as_array().expect("modes");
    assert_eq!(modes.len(), 6);
    for (i, m) in modes.iter().enumerate() {
        let spread = m["relative_spread"].as_f64().expect("spread");
        // The rigid and first elastic flap modes change by more than 50 % over Table 2;
        // the rest by under 1 % (spec §9.2: 25.06-25.17 Hz is the largest, 0.45 %).
        if i < 2 {
            assert!(spread > 0.5, "mode {} spread {spread}", i + 1);
        } else {
            assert!(spread < 0.01, "mode {} spread {spread}", i + 1);
        }
    }
    // Against the paper: 2 % on the kr-independent modes (ours are 1.4-1.9 % high, the
    // model's Ritz truncation, spec §9.2) and 3 % on the second flap mode against the paper's
    // measured FFT peak (ours +2.6 %).
    for (q, pin, paper, tol) in [
        ("first lag", 16.004154270754, 15.7, 0.02),
        ("kr-independent flap", 25.059949765780, 24.7, 0.02),
        ("first torsion", 30.916663323895, 30.5, 0.02),
        ("second flap", 3.828737883407, 3.73, 0.03),
    ] {
        let f = pinned(&v, q, pin);
        assert!(
            near(f, paper, tol),
            "{q}: {f} Hz against the paper's {paper}"
        );
    }
    let (h, rows) = read_csv(&out.join("frequencies_vs_kr.csv"));
    // The rig's five supports plus the grid points that are not on them.
    assert!(rows.len() >= 7, "{} kr rows", rows.len());
    assert_eq!(h.len(), 1 + 2 * 6);
}

/// Fig. 5: the static root displacement falls with kr, is zero at theta0 = 0, and at 2 deg on
/// the soft support exceeds the rig's travel.
#[test]
fn static_vs_kr_falls_with_stiffness() {
    let out = scratch("study-static");
    let v = study(
        "static-vs-kr",
        &out,
        &["--kr-list", "22.7625,77.4417,487.925"],
    );
    let (h, rows) = read_csv(&out.join("static_vs_kr.csv"));
    let t = column(&h, &rows, "theta0_deg");
    let s = column(&h, &rows, "root_displacement_m");
    let at = |theta: f64| -> Vec<f64> {
        t.iter()
            .zip(&s)
            .filter(|(a, _)| **a == theta)
            .map(|(_, b)| *b)
            .collect()
    };
    // The symmetric hanging wing has w = phi = 0 exactly at theta0 = 0 (spec §11 item 21).
    assert!(at(0.0).iter().all(|x| x.abs() < 1e-9), "{:?}", at(0.0));
    for theta in [1.0, 2.0] {
        let d = at(theta);
        assert!(d.windows(2).all(|w| w[1] < w[0]), "theta0 {theta}: {d:?}");
    }
    // Linear in theta0 to 10 % (small angles, attached flow).
    let (one, two) = (at(1.0), at(2.0));
    for (a, b) in one.iter().zip(&two) {
        assert!(near(b / a, 2.0, 0.10), "2 deg / 1 deg = {}", b / a);
    }
    // "Beyond the structural constraint range": more than the rig's 0.04 m trip limit.
    let big = pinned(&v, "root displacement at theta0 = 2 deg", 0.049544313342);
    assert!(big > 0.04, "{big} m");
}

/// Fig. 6: flutter is the flap-3/torsion coupling and hardly depends on kr.
#[test]
fn flutter_vs_kr_is_flap_torsion_and_insensitive_to_kr() {
    let out = scratch("study-flutter");
    let v = study(
        "flutter-vs-kr",
        &out,
        &[
            "--kr-list",
            "22.7625,487.925",
            "--theta0-list-deg",
            "0,2",
            "--u-min-mps",
            "30",
            "--u-max-mps",
            "50",
        ],
    );
    let (h, rows) = read_csv(&out.join("flutter_vs_kr.csv"));
    let u = column(&h, &rows, "flutter_speed_mps");
    let f = column(&h, &rows, "flutter_frequency_hz");
    assert_eq!(u.len(), 4, "flutter found in every case");
    // (kr, theta0) = (22.8, 0), (487.9, 0), (22.8, 2 deg), (487.9, 2 deg).
    let pins_u = [
        38.87091064453125,
        38.85455322265625,
        40.34332275390625,
        40.21173095703125,
    ];
    let pins_f = [
        27.698042752656,
        27.720240928942,
        28.832481128383,
        28.813782961906,
    ];
    for (got, want) in u.iter().zip(pins_u).chain(f.iter().zip(pins_f)) {
        assert!(
            near(*got, want, PINNED),
            "{got}, pinned at {want}: {u:?} {f:?}"
        );
    }
    // The paper gives no flutter speed; the spec's model has 39.8 m/s with paper-literal
    // damping. Ours are 2.4 % below it at theta0 = 0 and 1.4 % above at 2 deg
    // (EXPERIMENTS.md, Fig. 6): held to 3 %.
    assert!(u.iter().all(|x| near(*x, 39.8, 0.03)), "{u:?}");
    // Between the third flap (25.1 Hz) and the torsion (30.9 Hz) frequencies.
    assert!(f.iter().all(|x| (25.0..=31.0).contains(x)), "{f:?}");
    for p in v["findings"]["theta0"].as_array().expect("theta0") {
        let spread = p["flutter_speed_relative_spread"].as_f64().expect("spread");
        assert!(spread < 0.02, "kr changes U_F by {spread}");
    }
}

/// Fig. 12: the nonlinear structure hardly changes flap and twist but changes the lag
/// response near its resonance.
#[test]
fn nonlinearity_matters_for_lag_only() {
    let out = scratch("study-nonlinear");
    let mut args = vec!["--frequency-list-hz", "8,14,15,16,17,24,25,26"];
    args.extend_from_slice(&SHORT);
    let v = study("nonlinearity", &out, &args);
    let mid = pinned(
        &v,
        "effect of the structural nonlinearity on the mid-span",
        0.001539892896,
    );
    let twist = pinned(
        &v,
        "effect of the structural nonlinearity on the tip twist",
        0.011731337772,
    );
    let lag = pinned(
        &v,
        "effect of the structural nonlinearity on the tip lag response near",
        0.559299244725,
    );
    // "Very small" taken as under 1 % (flap) and 5 % (twist); "significant" as over 20 %.
    assert!(mid < 0.01, "mid-span {mid}");
    assert!(twist < 0.05, "twist {twist}");
    assert!(lag.abs() > 0.20, "lag {lag}");
}

/// Figs. 28-30: a gust centred nearer the tip gives a larger response; twist and lag grow
/// monotonically with the centre.
#[test]
fn gust_distribution_response_grows_towards_the_tip() {
    let out = scratch("study-distribution");
    let mut args = vec!["--frequency-list-hz", "2,4,8,16,25,30"];
    args.extend_from_slice(&SHORT);
    let v = study("gust-distribution", &out, &args);
    let ch = &v["findings"]["channels"];
    for name in [
        "root_displacement_m",
        "midspan_flap_accel_mps2",
        "tip_flap_accel_mps2",
        "tip_lag_accel_mps2",
        "tip_twist_rad",
    ] {
        let r: Vec<f64> = ch[name]["mean_rms_over_uniform"]
            .as_array()
            .expect("ratios")
            .iter()
            .map(|x| x.as_f64().expect("ratio"))
            .collect();
        assert_eq!(r.len(), 3);
        assert!(r[2] > r[0], "{name}: m = 0.75 vs 0.25: {r:?}");
        if name == "tip_lag_accel_mps2" || name == "tip_twist_rad" {
            assert!(r[0] < r[1] && r[1] < r[2], "{name}: {r:?}");
        }
    }
    let (h, rows) = read_csv(&out.join("gust_shapes.csv"));
    assert_eq!(rows.len(), 101);
    assert_eq!(h.len(), 5);
}

/// Figs. 20-25: the root PSD concentrates at the rigid-body mode on the soft support, the
/// mid-span and tip PSDs near 25 Hz on both.
#[test]
fn sweep_psd_peaks() {
    let out = scratch("study-sweep");
    let v = study(
        "sweep-psd",
        &out,
        &["--settle-periods", "1", "--record-periods", "3"],
    );
    // The paper's 1.5 Hz: ours is one 0.25 Hz PSD bin below.
    let root = pinned(&v, "root displacement PSD maximum", 1.25);
    assert!((root - 1.5).abs() <= 0.25, "root PSD peak {root} Hz");
    // ~25 Hz (the flap resonance at 25 m/s, spec §9.6: 25.05-25.4 Hz): the tip within one
    // bin at both supports, the soft support's mid-span within two.
    let mid = pinned(
        &v,
        "mid-span flap acceleration PSD maximum, kr = 22.7625",
        25.5,
    );
    assert!((mid - 25.0).abs() <= 0.5, "mid-span PSD peak {mid} Hz");
    for kr in ["22.7625", "487.925"] {
        let q = format!("tip flap acceleration PSD maximum, kr = {kr}");
        let tip = pinned(&v, &q, 25.0);
        assert!((tip - 25.0).abs() <= 0.25, "kr {kr}: tip PSD peak {tip} Hz");
    }
    // The stiff support's mid-span PSD has twin peaks at 25.5 and 29.5 Hz, within 2 % of each
    // other at both supports (EXPERIMENTS.md, Figs. 20-25); at kr = 487.9 the 29.5 Hz one is
    // the higher, so its maximum is not the paper's ~25 Hz, but a peak there is.
    let stiff = pinned(
        &v,
        "mid-span flap acceleration PSD maximum, kr = 487.925",
        29.5,
    );
    assert_eq!(stiff, 29.5);
    let (h, rows) = read_csv(&out.join("sweep_psd.csv"));
    let freq = column(&h, &rows, "frequency_hz");
    for kr in ["22.7625", "487.925"] {
        let psd = column(
            &h,
            &rows,
            &format!("midspan_flap_accel_psd_kr{kr}_mps2_sq_per_hz"),
        );
        let top = psd.iter().cloned().fold(0.0, f64::max);
        for twin in [25.5, 29.5] {
            let i = freq.iter().position(|x| *x == twin).expect("bin");
            assert!(
                psd[i] > psd[i - 1] && psd[i] > psd[i + 1],
                "kr {kr}: no mid-span PSD peak at {twin} Hz"
            );
            assert!(
                psd[i] >= 0.98 * top,
                "kr {kr}: {twin} Hz peak {} of {top}",
                psd[i]
            );
        }
    }
    // One-sided bins of a 1024-point (4 s) segment: 0 .. 128 Hz in 0.25 Hz steps.
    assert_eq!(rows.len(), 513);
    assert_eq!(h.len(), 2 + 2 * gustrig_study::CHANNELS.len());
    let (_, t) = read_csv(&out.join("sweep_time.csv"));
    assert_eq!(t.len(), 1024);
}

/// Fig. 26: the root RMS falls with kr (the stiffest support excepted, see EXPERIMENTS.md)
/// while mid-span and tip stay nearly constant.
#[test]
fn rms_vs_kr_trends() {
    let out = scratch("study-rms-kr");
    let v = study(
        "rms-vs-kr",
        &out,
        &["--settle-periods", "1", "--record-periods", "2"],
    );
    let (h, rows) = read_csv(&out.join("rms_vs_kr.csv"));
    let root = column(&h, &rows, "root_displacement_rms_per_period_m");
    assert_eq!(root.len(), 5);
    assert!(root[..4].windows(2).all(|w| w[1] < w[0]), "{root:?}");
    assert!(root[0] > root[4], "{root:?}");
    // "Almost constant": under 2 % spread over Table 2.
    let mid = pinned(&v, "mid-span flap acceleration RMS vs kr", 0.003492439553);
    let tip = pinned(&v, "tip flap acceleration RMS vs kr", 0.001798595542);
    assert!(mid < 0.02 && tip < 0.02, "{mid} {tip}");
}

fn files_of(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").path())
        .collect();
    v.sort();
    v
}

fn shard_and_merge_equals_full(kind: &str, tag: &str, args: &[&str], n: usize) {
    let root = scratch(tag);
    let full = root.join("full");
    study(kind, &full, args);
    let mut shard_dirs = Vec::new();
    for i in 0..n {
        let d = root.join(format!("shard{i}"));
        let spec = format!("{i}/{n}");
        let mut a = vec![
            "study",
            kind,
            "--rig",
            RIG,
            "--out",
            s(&d),
            "--shard",
            &spec,
        ];
        a.extend_from_slice(args);
        let o = gustrig(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let sum = read_json(&d.join("summary.json"));
        assert_eq!(sum["shard"]["index"], i);
        assert_eq!(
            sum["study_id"],
            read_json(&full.join("summary.json"))["study_id"]
        );
        shard_dirs.push(d);
    }
    let merged = root.join("merged");
    let mut a = vec!["study", "merge"];
    // Shards in reverse order: the merge must not depend on it.
    for d in shard_dirs.iter().rev() {
        a.push(s(d));
    }
    a.extend_from_slice(&["--out", s(&merged)]);
    let o = gustrig(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let names = |d: &Path| -> Vec<String> {
        files_of(d)
            .iter()
            .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
            .collect()
    };
    assert_eq!(names(&full), names(&merged));
    for (a, b) in files_of(&full).iter().zip(files_of(&merged)) {
        assert!(
            std::fs::read(a).expect("full file") == std::fs::read(&b).expect("merged file"),
            "{} differs after the merge",
            b.display()
        );
    }
}

/// Harmonic cases (two variants per frequency, interleaved over three shards) and sweep cases
/// (arrays of numbers): the merge reproduces the unsharded run byte for byte.
#[test]
fn sharded_and_merged_equals_unsharded() {
    shard_and_merge_equals_full(
        "nonlinearity",
        "study-shard-nl",
        &[
            "--frequency-list-hz",
            "5,10,15,20,25",
            "--settle-s",
            "1",
            "--record-s",
            "1",
        ],
        3,
    );
    shard_and_merge_equals_full(
        "sweep-psd",
        "study-shard-sweep",
        &["--settle-periods", "0", "--record-periods", "1"],
        2,
    );
}

fn fails_with(args: &[&str], code: i32, needle: &str) {
    let o = gustrig(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: stderr lacks `{needle}`: {err}"
    );
}

#[test]
fn merge_rejects_missing_duplicate_and_foreign_shards() {
    let root = scratch("study-merge-bad");
    let base = [
        "--frequency-list-hz",
        "5,10,15",
        "--settle-s",
        "0.5",
        "--record-s",
        "0.5",
    ];
    let run = |dir: &str, shard: &str, extra: &[&str]| -> PathBuf {
        let d = root.join(dir);
        let mut a = vec![
            "study",
            "harmonic-frf",
            "--rig",
            RIG,
            "--out",
            s(&d),
            "--shard",
            shard,
        ];
        a.extend_from_slice(&base);
        a.extend_from_slice(extra);
        let o = gustrig(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        d
    };
    let s0 = run("s0", "0/2", &[]);
    let s1 = run("s1", "1/2", &[]);
    let other = run("other", "1/2", &["--u-mps", "20"]);
    let out = root.join("out");
    fails_with(
        &["study", "merge", s(&s0), "--out", s(&out)],
        2,
        "cases missing (case 1)",
    );
    // A shard that never ran is a gap the merge names, in the form a job array takes.
    fails_with(
        &[
            "study",
            "merge",
            s(&s0),
            s(&root.join("never-ran")),
            "--out",
            s(&out),
        ],
        2,
        "missing shards of 2: 1 (resubmit them: sbatch --array=1 array.sbatch)",
    );
    fails_with(
        &["study", "merge", s(&s0), s(&s1), s(&s1), "--out", s(&out)],
        2,
        "is in both",
    );
    fails_with(
        &["study", "merge", s(&s0), s(&other), "--out", s(&out)],
        2,
        "a shard of another study",
    );
    fails_with(
        &["study", "merge", s(&s0), s(&s1), "--out", s(&s0)],
        2,
        "--out",
    );
    fails_with(
        &["study", "merge", s(&root.join("nowhere")), "--out", s(&out)],
        2,
        "cases.json",
    );
    // A damaged case file is refused, naming the file.
    let bad = root.join("bad");
    std::fs::create_dir_all(&bad).expect("dir");
    std::fs::write(bad.join("cases.json"), "{\"format\": 1}").expect("write");
    fails_with(
        &["study", "merge", s(&bad), "--out", s(&out)],
        2,
        "cases.json",
    );
    // The good pair still merges.
    let o = gustrig(&["study", "merge", s(&s0), s(&s1), "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn bad_arguments_exit_2_naming_the_argument() {
    let out = scratch("study-bad-args");
    let o = s(&out);
    let frf = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["study", "harmonic-frf", "--rig", RIG, "--out", o]
            .iter()
            .map(|x| x.to_string())
            .collect();
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    let cases: Vec<(Vec<String>, &str)> = vec![
        (frf(&["--shard", "2/2"]), "--shard"),
        (frf(&["--shard", "0/0"]), "--shard"),
        (frf(&["--shard", "1"]), "--shard"),
        (frf(&["--shard", "a/b"]), "--shard"),
        (frf(&["--frequencies", "0"]), "--frequencies"),
        (frf(&["--f-min-hz", "10", "--f-max-hz", "5"]), "--f-max-hz"),
        (frf(&["--frequency-list-hz", "5,x"]), "--frequency-list-hz"),
        (
            frf(&["--frequency-list-hz", "5", "--frequencies", "3"]),
            "--frequencies",
        ),
        (frf(&["--settle-s", "-1"]), "--settle-s"),
        (frf(&["--record-s", "0"]), "--record-s"),
        (frf(&["--u-mps", "NaN"]), "--u-mps"),
        (frf(&["--theta0-deg", "45"]), "--theta0-deg"),
        (frf(&["--kr", "-3"]), "--kr"),
        (frf(&["--support", "no-such-support"]), "support"),
        (frf(&["--threads", "0"]), "--threads"),
        (
            vec![
                "study",
                "flutter-vs-kr",
                "--rig",
                RIG,
                "--out",
                o,
                "--kr-list",
                "abc",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            "--kr-list",
        ),
        (
            vec![
                "study",
                "static-vs-kr",
                "--rig",
                RIG,
                "--out",
                o,
                "--kr-list",
                "-5",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            "--kr-list",
        ),
        (
            vec![
                "study",
                "static-vs-kr",
                "--rig",
                RIG,
                "--out",
                o,
                "--theta0-list-deg",
                "1,50",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            "--theta0-list-deg",
        ),
        (
            vec![
                "study",
                "gust-distribution",
                "--rig",
                RIG,
                "--out",
                o,
                "--gust-sigmas",
                "0.1,0.2",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            "--gust-sigmas",
        ),
        (
            vec![
                "study",
                "sweep-psd",
                "--rig",
                RIG,
                "--out",
                o,
                "--record-periods",
                "0",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            "--record-periods",
        ),
        (
            vec![
                "study",
                "rms-vs-kr",
                "--rig",
                "no-such-rig.toml",
                "--out",
                o,
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            "no-such-rig.toml",
        ),
        (
            vec!["study", "no-such-kind", "--rig", RIG, "--out", o]
                .into_iter()
                .map(String::from)
                .collect(),
            "no-such-kind",
        ),
    ];
    for (args, needle) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        fails_with(&a, 2, needle);
    }
}

/// `bench study` runs the full default harmonic FRF and reports its timings (never asserted:
/// the machine is shared) and its size.
#[test]
fn bench_study_reports_the_default_frf() {
    let o = gustrig(&["bench", "study", "--rig", RIG, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert_eq!(v["cases"], 40);
    assert_eq!(v["model_time_s"].as_f64(), Some(560.0));
    assert_eq!(v["rk4_steps"].as_f64(), Some(560.0 * 2048.0));
    for k in ["compute_wall_s", "outputs_wall_s", "total_wall_s"] {
        assert!(v[k].as_f64().is_some_and(|t| t > 0.0), "{k}: {}", v[k]);
    }
}

/// `--shard auto` takes the shard from a Slurm job array's (or a Kubernetes Indexed Job's)
/// environment: the same cases as the explicit `--shard I/N`; without it, a clear error.
#[test]
fn shard_auto_reads_the_scheduler_environment() {
    let root = scratch("study-shard-auto");
    let args = [
        "--frequency-list-hz",
        "5,10,15",
        "--settle-s",
        "1",
        "--record-s",
        "1",
    ];
    let run = |dir: &Path, shard: &str, env: &[(&str, &str)]| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_gustrig"));
        cmd.args([
            "study",
            "nonlinearity",
            "--rig",
            RIG,
            "--out",
            s(dir),
            "--shard",
            shard,
        ])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"));
        for k in [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_COUNT",
            "SLURM_ARRAY_TASK_MIN",
            "SLURM_ARRAY_TASK_MAX",
            "JOB_COMPLETION_INDEX",
            "JOB_COMPLETIONS",
        ] {
            cmd.env_remove(k);
        }
        for (k, v) in env {
            cmd.env(k, v);
        }
        cmd.output().expect("run gustrig")
    };
    let explicit = root.join("explicit");
    let o = run(&explicit, "1/2", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (tag, env) in [
        (
            "slurm",
            &[
                ("SLURM_ARRAY_TASK_ID", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ][..],
        ),
        (
            "k8s",
            &[("JOB_COMPLETION_INDEX", "1"), ("JOB_COMPLETIONS", "2")][..],
        ),
    ] {
        let d = root.join(tag);
        let o = run(&d, "auto", env);
        assert!(
            o.status.success(),
            "{tag}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(
            std::fs::read(d.join("cases.json")).expect("cases"),
            std::fs::read(explicit.join("cases.json")).expect("cases"),
            "{tag}: the same shard as --shard 1/2"
        );
    }
    let o = run(&root.join("none"), "auto", &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no scheduler shard in the environment"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `--emit slurm`: the array script run as Slurm runs it (bash, `SLURM_ARRAY_TASK_ID` set) for
/// each index, a retried task skipping its complete output, a merge before the last shard
/// naming the index to resubmit, and the merge job's output equal to the unsharded run.
/// (CI also submits these scripts to a real single-node Slurm: `tools/slurm_campaign_check.sh`.)
#[test]
fn emitted_slurm_scripts_run_the_campaign_and_retry_idempotently() {
    let root = scratch("study-emit");
    let args = [
        "--frequency-list-hz",
        "5,10,15",
        "--settle-s",
        "0.5",
        "--record-s",
        "0.5",
    ];
    let full = root.join("full");
    study("nonlinearity", &full, &args);
    let camp = root.join("campaign");
    let mut a = vec![
        "study",
        "nonlinearity",
        "--rig",
        RIG,
        "--emit",
        "slurm",
        "--shards",
        "3",
        "--threads",
        "1",
        "--out",
        s(&camp),
    ];
    a.extend_from_slice(&args);
    let o = gustrig(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(said.contains("submit with: bash"), "{said}");
    let slurm = camp.join("slurm");
    let task = |i: usize| {
        std::process::Command::new("bash")
            .arg(slurm.join("array.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .output()
            .expect("bash")
    };
    let bash = |script: &str| {
        std::process::Command::new("bash")
            .arg(slurm.join(script))
            .output()
            .expect("bash")
    };
    for i in 0..2 {
        let o = task(i);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // The merge job before shard 2 has run: it names the index to resubmit.
    let o = bash("merge.sbatch");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("sbatch --array=2 array.sbatch"), "{err}");
    // A retry of a finished shard skips it; the missing one runs.
    let o = task(1);
    assert!(o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("already complete"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let o = task(2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bash("merge.sbatch");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let merged = camp.join("merged");
    for f in files_of(&full) {
        let name = f.file_name().expect("name");
        assert!(
            std::fs::read(&f).expect("full") == std::fs::read(merged.join(name)).expect("merged"),
            "{} differs",
            name.to_string_lossy()
        );
    }
    // --emit needs --shards, and not --shard.
    let mut bad = a.clone();
    bad.retain(|x| *x != "--shards" && *x != "3");
    fails_with(&bad, 2, "--shards");
}
