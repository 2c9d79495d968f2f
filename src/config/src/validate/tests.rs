use super::*;

const SHIPPED: &str = include_str!("../../../../rig-config/duke-hale.toml");

fn with(old: &str, new: &str) -> Result<RigConfig, ConfigError> {
    assert!(SHIPPED.contains(old), "{old}");
    RigConfig::from_toml_str(&SHIPPED.replacen(old, new, 1), "t.toml")
}

fn keys(r: Result<RigConfig, ConfigError>) -> Vec<String> {
    match r {
        Err(ConfigError::Invalid { issues, .. }) => issues.into_iter().map(|i| i.key).collect(),
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn all_issues_are_reported_at_once() {
    let text = SHIPPED
        .replacen("span_m = 0.4572", "span_m = -0.4572", 1)
        .replacen("strips = 10", "strips = 0", 1)
        .replacen("loop_rate_hz = 256", "loop_rate_hz = 255", 1);
    let e = RigConfig::from_toml_str(&text, "t.toml").expect_err("three mistakes");
    assert_eq!(e.issues().len(), 3, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("t.toml: wing.span_m = -0.4572: expected a span in metres"),
        "{msg}"
    );
    assert!(msg.contains("t.toml: aero.strips = 0: expected"), "{msg}");
    assert!(
        msg.contains("t.toml: realtime.loop_rate_hz = 255: expected 256"),
        "{msg}"
    );
}

#[test]
fn kr_check_uses_the_table_mass_and_tolerance() {
    // Row 4 of Table 2 is 0.4 % off: it passes at 1 % and is flagged at 0.3 %.
    with("kr_check_tolerance = 0.01", "kr_check_tolerance = 0.01").expect("1 %");
    let k = keys(with(
        "kr_check_tolerance = 0.01",
        "kr_check_tolerance = 0.003",
    ));
    assert_eq!(k, ["root.support[3].kr_n_per_m"]);
    // Checking against the socket mass Mr instead of M_eff still passes at 1 %.
    with("kr_check_mass_kg = 0.2025", "kr_check_mass_kg = 0.2027").expect("Mr");
}

#[test]
fn output_period_must_be_the_loop_period() {
    with("dt_s = 0.00048828125", "dt_s = 0.0004883").expect_err("rounded dt");
    let ok = SHIPPED
        .replacen("dt_s = 0.00048828125", "dt_s = 0.000244140625", 1)
        .replacen("output_decimation = 8", "output_decimation = 16", 1);
    RigConfig::from_toml_str(&ok, "t.toml").expect("1/4096 s x 16");
}

#[test]
fn chord_must_be_shorter_than_span_and_fit_the_tunnel() {
    assert_eq!(
        keys(with("chord_m = 0.0508", "chord_m = 0.5")),
        ["wing.chord_m"]
    );
    assert_eq!(
        keys(with("span_m = 0.4572", "span_m = 1.2")),
        ["wing.span_m"]
    );
}

#[test]
fn required_channels_must_exist_with_their_kind() {
    let k = keys(with("name = \"midspan_flap_accel\"", "name = \"midspan\""));
    assert_eq!(k, ["sensors.channel"]);
    let text = SHIPPED.replacen(
        "name = \"root_displacement\"\nkind = \"displacement\"",
        "name = \"root_displacement\"\nkind = \"accelerometer\"",
        1,
    );
    let k = keys(RigConfig::from_toml_str(&text, "t.toml"));
    assert!(k.contains(&"sensors.channel[0].kind".to_owned()), "{k:?}");
    assert!(k.contains(&"sensors.channel[0].unit".to_owned()), "{k:?}");
}

#[test]
fn rsc_limits_are_consistent() {
    let k = keys(with(
        "max_rsc_speed_rev_per_s = 22.0",
        "max_rsc_speed_rev_per_s = 30.0",
    ));
    assert_eq!(k, ["safety.max_rsc_speed_rev_per_s"]);
    // 19 rev/s x 2 = 38 Hz cannot reach the calibrated 40 Hz.
    let k = keys(with(
        "max_speed_rev_per_s = 25.0",
        "max_speed_rev_per_s = 19.0",
    ));
    assert!(
        k.contains(&"gust_generator.calibration[0].frequency_hz[16]".to_owned()),
        "{k:?}"
    );
    assert!(
        k.contains(&"safety.max_rsc_speed_rev_per_s".to_owned()),
        "{k:?}"
    );
}

#[test]
fn realtime_knobs_are_bounded() {
    assert_eq!(
        keys(with(
            "sched_fifo_priority = 80",
            "sched_fifo_priority = 100"
        )),
        ["realtime.sched_fifo_priority"]
    );
    assert_eq!(
        keys(with("cpu_affinity = [1]", "cpu_affinity = [1, 1]")),
        ["realtime.cpu_affinity[1]"]
    );
    with("sched_fifo_priority = 80", "sched_fifo_priority = 0").expect("0 = off");
}
