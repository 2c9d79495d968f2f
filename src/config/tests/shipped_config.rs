//! The shipped rig file must load and reproduce the model crate's reference parameters.

use std::path::{Path, PathBuf};

use gustrig_config::{ConfigError, RigConfig, SupportRef, SupportSelect};
use gustrig_model::ModelParams;

fn rig_config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../rig-config")
}

fn shipped() -> RigConfig {
    RigConfig::load(&rig_config_dir().join("duke-hale.toml")).expect("shipped config loads")
}

#[test]
fn default_support_maps_to_the_model_reference_rig() {
    let cfg = shipped();
    let got = cfg
        .model_params(&SupportSelect::Default)
        .expect("model params");
    let mut want = ModelParams::duke_hale();
    // (0.5 - 0.49) * c and 0.01 * c differ in the last bit; everything else must be exact.
    assert!((got.wing.cg_ahead_of_ea_m - want.wing.cg_ahead_of_ea_m).abs() < 1e-15);
    want.wing.cg_ahead_of_ea_m = got.wing.cg_ahead_of_ea_m;
    assert_eq!(got, want);
    assert_eq!(got.root.kr_n_per_m, 22.7625);
    assert_eq!(got.dt_s, 1.0 / 2048.0);
    assert_eq!(got.aero.strips, 10);
}

#[test]
fn every_support_resolves_by_name_and_custom_kr_is_range_checked() {
    let cfg = shipped();
    let expected = [22.7625, 40.019, 77.4417, 209.968, 487.925];
    assert_eq!(cfg.root.support.len(), expected.len());
    for (s, kr) in cfg.root.support.iter().zip(expected) {
        let p = cfg
            .model_params(&SupportSelect::Named(s.name.clone()))
            .expect("named support");
        assert_eq!(p.root.kr_n_per_m, kr);
    }
    let custom = cfg.support(&SupportSelect::Kr(100.0)).expect("custom kr");
    assert_eq!(custom, SupportRef::Custom { kr_n_per_m: 100.0 });
    assert_eq!(custom.name(), None);

    let e = cfg
        .support(&SupportSelect::Named("l-99cm".into()))
        .expect_err("unknown support");
    let msg = e.to_string();
    assert!(msg.contains("support = \"l-99cm\""), "{msg}");
    assert!(msg.contains("l-29.7cm"), "{msg}");
    let e = cfg
        .support(&SupportSelect::Kr(-3.0))
        .expect_err("negative kr");
    assert!(e.to_string().contains("support = -3: expected"), "{e}");
    assert!(cfg.support(&SupportSelect::Kr(f64::NAN)).is_err());
}

#[test]
fn support_select_parses_from_cli_text() {
    let p = |s: &str| s.parse::<SupportSelect>().expect("infallible");
    assert_eq!(p("default"), SupportSelect::Default);
    assert_eq!(p("22.7"), SupportSelect::Kr(22.7));
    assert_eq!(p("kr=40"), SupportSelect::Kr(40.0));
    assert_eq!(p("l-9.7cm"), SupportSelect::Named("l-9.7cm".into()));
    assert_eq!(
        p(&SupportSelect::Kr(40.0).to_string()),
        SupportSelect::Kr(40.0)
    );
}

#[test]
fn truth_plant_applies_its_factors() {
    let cfg = shipped();
    let model = cfg.model_params(&SupportSelect::Default).expect("model");
    let truth = cfg.truth_params(&SupportSelect::Default).expect("truth");
    assert!((truth.wing.gj_n_m2 - 0.97 * model.wing.gj_n_m2).abs() < 1e-12);
    assert_eq!(truth.wing.ei_flap_n_m2, model.wing.ei_flap_n_m2);
    assert_eq!(truth.root.kr_n_per_m, model.root.kr_n_per_m);
    assert!(cfg.truth.second_bibeam_mode);
    assert_eq!(
        model.root.second_mode, None,
        "the predictor, like the paper, has none"
    );
    let m2 = truth
        .root
        .second_mode
        .expect("truth carries the second bi-beam mode");
    // Spec 3.6: 27.35 Hz for ideal-beam EI fitted to 1.708 Hz; here fitted to the measured
    // 1.6874 Hz, so 1.2 % lower. Modal mass at the socket ~7.3 kg (FE).
    assert!(
        (m2.frequency_hz - 27.35 * 1.6874 / 1.708).abs() < 0.3,
        "{m2:?}"
    );
    assert!((m2.modal_mass_kg - 7.3).abs() < 0.3, "{m2:?}");
    // Shorter leaves: a higher second mode, at every support; a custom kr takes the nearest.
    let f2 = |s: &str| {
        cfg.second_bibeam_mode(&s.parse().expect("infallible"))
            .expect("second mode")
            .frequency_hz
    };
    let table: Vec<f64> = cfg.root.support.iter().map(|s| f2(&s.name)).collect();
    assert!(table.windows(2).all(|w| w[1] > w[0]), "{table:?}");
    assert_eq!(f2("480"), table[table.len() - 1]);

    let mut louder = cfg.clone();
    louder.truth.gust_amplitude_scale = 1.5;
    let (a, _) = louder.truth_gust_calibration().amplitudes_rad(18.5, 12.5);
    assert!((a - 1.5 * 1.26f64.to_radians()).abs() < 1e-12);
}

#[test]
fn calibration_passes_through_the_published_point() {
    let cal = shipped().gust_calibration();
    cal.validate().expect("model accepts the calibration");
    let (a1, a2) = cal.amplitudes_rad(18.5, 12.5);
    assert!((a1 - 1.26f64.to_radians()).abs() < 1e-15, "{a1}");
    assert!((a2 - 0.2f64.to_radians()).abs() < 1e-15, "{a2}");
    assert_eq!(cal.amplitudes_rad(18.5, 0.0), (0.0, 0.0));
    assert_eq!(cal.amplitudes_rad(25.0, 0.0), (0.0, 0.0));
    // Same reduced frequency, same gust angle: 25 m/s at 12.5 * 25 / 18.5 Hz ~ 18.5 m/s at 12.5.
    let (a1_fast, _) = cal.amplitudes_rad(25.0, 12.5);
    assert!(a1_fast < a1, "a faster tunnel lowers the reduced frequency");
}

#[test]
fn edited_configs_are_revalidated_before_mapping() {
    let mut cfg = shipped();
    cfg.wing.span_m = 45.72;
    let e = cfg
        .model_params(&SupportSelect::Default)
        .expect_err("edited span");
    assert!(
        e.to_string().contains("wing.span_m = 45.72: expected"),
        "{e}"
    );
    let mut cfg = shipped();
    cfg.truth.damping_scale = 3.9;
    cfg.wing.damping_ratio_torsion = 0.3;
    match cfg.validate() {
        Err(ConfigError::Invalid { issues, .. }) => {
            assert!(
                issues.iter().any(|i| i.key == "truth.damping_scale"),
                "{issues:?}"
            );
        }
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

#[test]
fn summary_and_json_cover_every_section() {
    let cfg = shipped();
    let text = cfg.resolved_summary();
    for needle in [
        "duke-hale",
        "cg ahead of EA 0.000508 m",
        "l-29.7cm",
        "22.7625",
        "(default)",
        "ONERA set \"A\"",
        "256 Hz",
        "tip_lag_accel",
        "flutter margin 1.2",
        "GJ x 0.97",
    ] {
        assert!(text.contains(needle), "summary lacks {needle:?}:\n{text}");
    }
    let json = serde_json::to_value(cfg.resolved()).expect("json");
    assert_eq!(json["config"]["root"]["support"][0]["kr_n_per_m"], 22.7625);
    assert_eq!(json["derived"]["default_kr_n_per_m"], 22.7625);
    assert_eq!(json["derived"]["loop_period_ns"], 3_906_250);
}

#[test]
fn serialized_config_reloads_to_the_same_value() {
    let cfg = shipped();
    let text = toml::to_string(&cfg).expect("serialize");
    let again = RigConfig::from_toml_str(&text, "round-trip").expect("reload");
    assert_eq!(again.wing, cfg.wing);
    assert_eq!(again.root, cfg.root);
    assert_eq!(again.aero, cfg.aero);
    assert_eq!(again.sensors, cfg.sensors);
    assert_eq!(again.gust_generator, cfg.gust_generator);
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = RigConfig::load(Path::new("rig-config/no-such-rig.toml")).expect_err("missing");
    assert!(matches!(e, ConfigError::Io { .. }));
    assert!(
        e.to_string()
            .starts_with("rig-config/no-such-rig.toml: cannot read"),
        "{e}"
    );
}
