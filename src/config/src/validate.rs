//! Value and cross-field rules. Ranges are deliberately tight "plausible for a wind-tunnel
//! model" bounds, not just "positive": their main job is to catch unit mistakes (a span in cm,
//! a stiffness in N/mm) that would otherwise load and silently predict nonsense. Every issue
//! is collected, so one run shows everything that needs fixing.

use std::collections::BTreeSet;
use std::fmt::Display;

use crate::error::{ConfigError, Issue};
use crate::schema::{
    Calibration, OneraSet, RigConfig, SensorChannel, SensorKind, StallLaw, Support,
};

/// The CAN protocol, SYNC and sample timestamps are all built on this rate.
pub const LOOP_RATE_HZ: u32 = 256;
/// The only schema this crate reads.
pub const SCHEMA_VERSION: u32 = 1;
/// Channels the model mapping and the safety supervisor need, with their kinds.
pub const REQUIRED_CHANNELS: [(&str, SensorKind); 4] = [
    ("root_displacement", SensorKind::Displacement),
    ("midspan_flap_accel", SensorKind::Accelerometer),
    ("tip_flap_accel", SensorKind::Accelerometer),
    ("body_flap_accel", SensorKind::Accelerometer),
];
/// Plausible range of a root spring (N/m): below it is a wing on a string, above it a clamp.
pub const KR_RANGE_N_PER_M: (f64, f64) = (0.1, 1.0e5);

#[derive(Default)]
pub(crate) struct Checker {
    pub(crate) issues: Vec<Issue>,
}

impl Checker {
    pub(crate) fn push(
        &mut self,
        key: impl Into<String>,
        value: impl Display,
        expected: impl Into<String>,
    ) {
        self.issues.push(Issue {
            key: key.into(),
            value: value.to_string(),
            expected: expected.into(),
        });
    }

    /// Closed interval; NaN and infinities always fail. Returns whether the value passed so
    /// dependent checks can be skipped instead of piling derived complaints on one mistake.
    pub(crate) fn range(&mut self, key: &str, v: f64, lo: f64, hi: f64, what: &str) -> bool {
        let ok = v.is_finite() && v >= lo && v <= hi;
        if !ok {
            self.push(key, v, format!("{what} in [{lo}, {hi}]"));
        }
        ok
    }

    /// (0, hi]: for quantities where zero would be degenerate.
    pub(crate) fn positive(&mut self, key: &str, v: f64, hi: f64, what: &str) -> bool {
        let ok = v.is_finite() && v > 0.0 && v <= hi;
        if !ok {
            self.push(key, v, format!("{what} in (0, {hi}]"));
        }
        ok
    }

    fn finite(&mut self, key: &str, v: f64) -> bool {
        let ok = v.is_finite();
        if !ok {
            self.push(key, v, "a finite number");
        }
        ok
    }

    fn count(&mut self, key: &str, v: u64, lo: u64, hi: u64, what: &str) -> bool {
        let ok = v >= lo && v <= hi;
        if !ok {
            self.push(key, v, format!("{what} in {lo}..={hi}"));
        }
        ok
    }

    fn name(&mut self, key: &str, v: &str) -> bool {
        let ok = !v.trim().is_empty() && !v.chars().any(char::is_control);
        if !ok {
            self.push(
                key,
                quoted(v),
                "a non-empty name without control characters",
            );
        }
        ok
    }

    fn finish(self, file: &str) -> Result<(), ConfigError> {
        if self.issues.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid {
                file: file.to_owned(),
                issues: self.issues,
            })
        }
    }
}

pub(crate) fn quoted(s: &str) -> String {
    format!("{s:?}")
}

impl RigConfig {
    /// Re-runs every rule; `load` and `from_toml_str` already did, this is for configs that
    /// were modified in code.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut c = Checker::default();
        self.check_rig(&mut c);
        self.check_wing(&mut c);
        self.check_tip_body(&mut c);
        self.check_root(&mut c);
        self.check_structure(&mut c);
        self.check_aero(&mut c);
        self.check_integration(&mut c);
        self.check_gust_generator(&mut c);
        self.check_sensors(&mut c);
        self.check_tunnel(&mut c);
        self.check_safety(&mut c);
        self.check_realtime(&mut c);
        self.check_truth(&mut c);
        c.finish(&self.file)
    }

    fn check_rig(&self, c: &mut Checker) {
        c.name("rig.name", &self.rig.name);
        if self.rig.schema_version != SCHEMA_VERSION {
            c.push(
                "rig.schema_version",
                self.rig.schema_version,
                format!("{SCHEMA_VERSION} (the only version this build reads)"),
            );
        }
    }

    fn check_wing(&self, c: &mut Checker) {
        let w = &self.wing;
        let span_ok = c.range("wing.span_m", w.span_m, 0.05, 5.0, "a span in metres");
        let chord_ok = c.range("wing.chord_m", w.chord_m, 0.005, 1.0, "a chord in metres");
        if span_ok && chord_ok && w.chord_m >= w.span_m {
            c.push(
                "wing.chord_m",
                w.chord_m,
                format!("a chord shorter than the span ({} m)", w.span_m),
            );
        }
        c.range(
            "wing.mass_per_length_kg_per_m",
            w.mass_per_length_kg_per_m,
            1e-3,
            100.0,
            "a mass per length in kg/m",
        );
        c.range(
            "wing.pitch_inertia_kg_m",
            w.pitch_inertia_kg_m,
            1e-10,
            1.0,
            "a pitch inertia per span in kg m",
        );
        for (key, v) in [
            (
                "wing.elastic_axis_chord_fraction",
                w.elastic_axis_chord_fraction,
            ),
            ("wing.cg_chord_fraction", w.cg_chord_fraction),
        ] {
            c.range(key, v, 0.0, 1.0, "a chord fraction from the leading edge");
        }
        for (key, v) in [
            ("wing.ei_flap_n_m2", w.ei_flap_n_m2),
            ("wing.ei_lag_n_m2", w.ei_lag_n_m2),
            ("wing.gj_n_m2", w.gj_n_m2),
        ] {
            c.range(key, v, 1e-4, 1e7, "a positive rigidity in N m^2");
        }
        for (key, v) in [
            ("wing.damping_ratio_flap", w.damping_ratio_flap),
            ("wing.damping_ratio_lag", w.damping_ratio_lag),
            ("wing.damping_ratio_torsion", w.damping_ratio_torsion),
        ] {
            c.range(
                key,
                v,
                0.0,
                1.0,
                "a damping ratio (fraction of critical, not %)",
            );
        }
    }

    fn check_tip_body(&self, c: &mut Checker) {
        let t = &self.tip_body;
        c.range("tip_body.mass_kg", t.mass_kg, 0.0, 10.0, "a mass in kg");
        for (key, v) in [
            ("tip_body.inertia_x_kg_m2", t.inertia_x_kg_m2),
            ("tip_body.inertia_y_kg_m2", t.inertia_y_kg_m2),
            ("tip_body.inertia_z_kg_m2", t.inertia_z_kg_m2),
        ] {
            c.range(key, v, 0.0, 1.0, "an inertia in kg m^2");
        }
        c.range(
            "tip_body.radius_m",
            t.radius_m,
            0.0,
            0.5,
            "a radius in metres",
        );
        c.range(
            "tip_body.length_m",
            t.length_m,
            0.0,
            2.0,
            "a length in metres",
        );
        // Two ends inside the overall length.
        c.range(
            "tip_body.end_length_m",
            t.end_length_m,
            0.0,
            t.length_m / 2.0,
            "a length in metres, at most half of tip_body.length_m",
        );
    }

    fn check_root(&self, c: &mut Checker) {
        let r = &self.root;
        c.range(
            "root.socket_mass_kg",
            r.socket_mass_kg,
            1e-3,
            100.0,
            "a mass in kg",
        );
        let mass_ok = c.range(
            "root.kr_check_mass_kg",
            r.kr_check_mass_kg,
            1e-3,
            100.0,
            "a mass in kg",
        );
        c.range(
            "root.bibeam_mass_per_length_kg_per_m",
            r.bibeam_mass_per_length_kg_per_m,
            1e-4,
            100.0,
            "a mass per length in kg/m",
        );
        c.range(
            "root.bibeam_damping_ratio",
            r.bibeam_damping_ratio,
            0.0,
            0.5,
            "a damping ratio",
        );
        let tol_ok = c.positive(
            "root.kr_check_tolerance",
            r.kr_check_tolerance,
            0.5,
            "a relative tolerance",
        );
        if r.support.is_empty() {
            c.push("root.support", "[]", "at least one [[root.support]] entry");
        }
        let mut names = BTreeSet::new();
        for (i, s) in r.support.iter().enumerate() {
            let key = |field: &str| format!("root.support[{i}].{field}");
            if c.name(&key("name"), &s.name) && !names.insert(s.name.as_str()) {
                c.push(
                    key("name"),
                    quoted(&s.name),
                    "a support name used only once",
                );
            }
            c.positive(
                &key("bibeam_length_m"),
                s.bibeam_length_m,
                2.0,
                "a length in metres",
            );
            let f_ok = c.positive(
                &key("omega_r1_hz"),
                s.omega_r1_hz,
                1000.0,
                "a frequency in Hz",
            );
            let (lo, hi) = KR_RANGE_N_PER_M;
            let kr_ok = c.range(
                &key("kr_n_per_m"),
                s.kr_n_per_m,
                lo,
                hi,
                "a stiffness in N/m",
            );
            if f_ok && kr_ok && mass_ok && tol_ok {
                check_kr_against_frequency(
                    c,
                    &key("kr_n_per_m"),
                    s,
                    r.kr_check_mass_kg,
                    r.kr_check_tolerance,
                );
            }
        }
        if !r.support.iter().any(|s| s.name == r.default_support) {
            c.push(
                "root.default_support",
                quoted(&r.default_support),
                format!(
                    "the name of a [[root.support]] entry: {}",
                    self.support_names()
                ),
            );
        }
    }

    pub(crate) fn support_names(&self) -> String {
        let names: Vec<&str> = self.root.support.iter().map(|s| s.name.as_str()).collect();
        if names.is_empty() {
            "(none defined)".to_owned()
        } else {
            names.join(", ")
        }
    }

    fn check_structure(&self, c: &mut Checker) {
        let s = &self.structure;
        for (key, v) in [
            ("structure.flap_modes", s.flap_modes),
            ("structure.lag_modes", s.lag_modes),
            ("structure.torsion_modes", s.torsion_modes),
        ] {
            c.count(key, v as u64, 1, 16, "a mode count");
        }
        c.count(
            "structure.quadrature_points",
            s.quadrature_points as u64,
            16,
            512,
            "a quadrature point count",
        );
        c.range(
            "structure.gravity_mps2",
            s.gravity_mps2,
            0.0,
            20.0,
            "an acceleration in m/s^2 (0 = off)",
        );
    }

    fn check_aero(&self, c: &mut Checker) {
        let a = &self.aero;
        c.range(
            "aero.air_density_kg_per_m3",
            a.air_density_kg_per_m3,
            0.05,
            5.0,
            "an air density in kg/m^3",
        );
        c.count("aero.strips", a.strips as u64, 1, 200, "a strip count");
        if !a.onera_sets.contains_key(&a.onera_set) {
            let known: Vec<&str> = a.onera_sets.keys().map(String::as_str).collect();
            c.push(
                "aero.onera_set",
                quoted(&a.onera_set),
                format!(
                    "the name of an [aero.onera_sets.NAME] table: {}",
                    if known.is_empty() {
                        "(none defined)".to_owned()
                    } else {
                        known.join(", ")
                    }
                ),
            );
        }
        for (name, set) in &a.onera_sets {
            check_onera(c, &format!("aero.onera_sets.{name}"), set);
        }
        let p = &a.polar;
        c.range(
            "aero.polar.stall_angle_deg",
            p.stall_angle_deg,
            1.0,
            34.0,
            "a stall angle in degrees",
        );
        c.positive(
            "aero.polar.stall_width_deg",
            p.stall_width_deg,
            20.0,
            "a stall width in degrees",
        );
        c.range(
            "aero.polar.lift_drop",
            p.lift_drop,
            0.0,
            1.0,
            "a fraction of the linear lift",
        );
        c.range("aero.polar.cd0", p.cd0, 0.0, 0.5, "a drag coefficient");
        c.range(
            "aero.polar.cd_stall_growth_per_rad2",
            p.cd_stall_growth_per_rad2,
            0.0,
            100.0,
            "a drag growth per rad^2",
        );
        c.range("aero.polar.cm0", p.cm0, -0.5, 0.5, "a moment coefficient");
        c.range(
            "aero.polar.cm_stall_growth_per_rad2",
            p.cm_stall_growth_per_rad2,
            -100.0,
            100.0,
            "a moment growth per rad^2",
        );
    }

    fn check_integration(&self, c: &mut Checker) {
        let i = &self.integration;
        let dt_ok = c.range(
            "integration.dt_s",
            i.dt_s,
            1e-6,
            0.01,
            "a time step in seconds",
        );
        let dec_ok = c.count(
            "integration.output_decimation",
            u64::from(i.output_decimation),
            1,
            4096,
            "a step count",
        );
        let period = 1.0 / f64::from(LOOP_RATE_HZ);
        let product = i.dt_s * f64::from(i.output_decimation);
        if dt_ok && dec_ok && (product - period).abs() > 1e-12 {
            c.push(
                "integration.output_decimation",
                i.output_decimation,
                format!(
                    "dt_s * output_decimation = 1/{LOOP_RATE_HZ} s exactly (the output sample \
                     period), got {} * {} = {product} s",
                    i.dt_s, i.output_decimation
                ),
            );
        }
    }

    fn check_gust_generator(&self, c: &mut Checker) {
        let g = &self.gust_generator;
        let ratio_ok = c.positive(
            "gust_generator.frequency_ratio",
            g.frequency_ratio,
            16.0,
            "gust cycles per cylinder revolution",
        );
        c.range(
            "gust_generator.convection_delay_s",
            g.convection_delay_s,
            0.0,
            1.0,
            "a delay in seconds",
        );
        let speed_ok = c.positive(
            "gust_generator.max_speed_rev_per_s",
            g.max_speed_rev_per_s,
            200.0,
            "a rotation rate in rev/s",
        );
        let max_gust_hz =
            (ratio_ok && speed_ok).then_some(g.frequency_ratio * g.max_speed_rev_per_s);
        if g.calibration.is_empty() {
            c.push(
                "gust_generator.calibration",
                "[]",
                "at least one [[gust_generator.calibration]] curve",
            );
        }
        let mut previous: Option<f64> = None;
        for (i, cal) in g.calibration.iter().enumerate() {
            let key = format!("gust_generator.calibration[{i}]");
            let u_key = format!("{key}.airspeed_mps");
            if c.positive(
                &u_key,
                cal.airspeed_mps,
                self.tunnel.max_airspeed_mps.max(0.0),
                "an airspeed in m/s up to tunnel.max_airspeed_mps",
            ) {
                if let Some(p) = previous
                    && cal.airspeed_mps <= p
                {
                    c.push(
                        u_key,
                        cal.airspeed_mps,
                        format!("curves sorted by strictly increasing airspeed (previous: {p})"),
                    );
                }
                previous = Some(cal.airspeed_mps);
            }
            check_calibration(c, &key, cal, max_gust_hz);
        }
    }

    fn check_sensors(&self, c: &mut Checker) {
        let channels = &self.sensors.channel;
        let mut names = BTreeSet::new();
        for (i, ch) in channels.iter().enumerate() {
            let key = format!("sensors.channel[{i}]");
            if c.name(&format!("{key}.name"), &ch.name) && !names.insert(ch.name.as_str()) {
                c.push(
                    format!("{key}.name"),
                    quoted(&ch.name),
                    "a channel name used only once",
                );
            }
            check_channel(c, &key, ch);
        }
        for (name, kind) in REQUIRED_CHANNELS {
            match self.channel(name) {
                None => c.push(
                    "sensors.channel",
                    format!("(no channel named {name:?})"),
                    format!(
                        "a [[sensors.channel]] named {name:?} of kind {:?}",
                        kind.as_str()
                    ),
                ),
                Some(ch) if ch.kind != kind => {
                    let i = channels.iter().position(|x| x.name == name).unwrap_or(0);
                    c.push(
                        format!("sensors.channel[{i}].kind"),
                        quoted(ch.kind.as_str()),
                        format!("{:?} for the channel {name:?}", kind.as_str()),
                    );
                }
                Some(_) => {}
            }
        }
    }

    /// The first channel with that name.
    pub fn channel(&self, name: &str) -> Option<&SensorChannel> {
        self.sensors.channel.iter().find(|ch| ch.name == name)
    }

    fn check_tunnel(&self, c: &mut Checker) {
        let t = &self.tunnel;
        for (key, v) in [
            ("tunnel.test_section_width_m", t.test_section_width_m),
            ("tunnel.test_section_height_m", t.test_section_height_m),
            ("tunnel.test_section_length_m", t.test_section_length_m),
        ] {
            c.range(key, v, 0.05, 20.0, "a test-section dimension in metres");
        }
        c.positive(
            "tunnel.max_airspeed_mps",
            t.max_airspeed_mps,
            340.0,
            "an airspeed in m/s",
        );
        c.positive(
            "tunnel.airspeed_tolerance_mps",
            t.airspeed_tolerance_mps,
            5.0,
            "a speed tolerance in m/s",
        );
        c.range(
            "tunnel.turbulence_intensity",
            t.turbulence_intensity,
            0.0,
            0.2,
            "a fraction of the mean speed (not %)",
        );
        let span = self.wing.span_m;
        let height = t.test_section_height_m.max(t.test_section_width_m);
        if span.is_finite() && height.is_finite() && span >= height && span <= 5.0 {
            c.push(
                "wing.span_m",
                span,
                format!("a span that fits the test section ({height} m)"),
            );
        }
    }

    fn check_safety(&self, c: &mut Checker) {
        let s = &self.safety;
        if c.positive(
            "safety.max_tip_accel_mps2",
            s.max_tip_accel_mps2,
            1e4,
            "an acceleration in m/s^2",
        ) {
            for name in ["tip_flap_accel", "tip_lag_accel"] {
                self.below_full_scale(c, "safety.max_tip_accel_mps2", s.max_tip_accel_mps2, name);
            }
        }
        if c.positive(
            "safety.max_root_displacement_m",
            s.max_root_displacement_m,
            1.0,
            "a displacement in metres",
        ) {
            self.below_full_scale(
                c,
                "safety.max_root_displacement_m",
                s.max_root_displacement_m,
                "root_displacement",
            );
        }
        if c.positive(
            "safety.max_rsc_speed_rev_per_s",
            s.max_rsc_speed_rev_per_s,
            200.0,
            "a rotation rate in rev/s",
        ) {
            let motor = self.gust_generator.max_speed_rev_per_s;
            if motor.is_finite() && s.max_rsc_speed_rev_per_s > motor {
                c.push(
                    "safety.max_rsc_speed_rev_per_s",
                    s.max_rsc_speed_rev_per_s,
                    format!("a limit no higher than gust_generator.max_speed_rev_per_s ({motor})"),
                );
            }
        }
        c.range(
            "safety.flutter_margin",
            s.flutter_margin,
            1.0,
            3.0,
            "a speed margin factor (>= 1)",
        );
        c.count(
            "safety.stale_sample_periods",
            u64::from(s.stale_sample_periods),
            1,
            256,
            "a number of loop periods",
        );
        c.count(
            "safety.heartbeat_timeout_ms",
            u64::from(s.heartbeat_timeout_ms),
            1,
            10_000,
            "a timeout in ms",
        );
        c.count(
            "safety.drive_ack_timeout_ms",
            u64::from(s.drive_ack_timeout_ms),
            1,
            10_000,
            "a timeout in ms",
        );
        c.count(
            "safety.stop_timeout_ms",
            u64::from(s.stop_timeout_ms),
            1,
            60_000,
            "a timeout in ms",
        );
        c.range(
            "safety.stopped_speed_rev_per_s",
            s.stopped_speed_rev_per_s,
            0.003,
            2.0,
            "a standstill threshold in rev/s above the encoder's dither",
        );
        c.range(
            "safety.clearance_margin",
            s.clearance_margin,
            1.0,
            3.0,
            "a speed margin factor (>= 1) on the measured flutter estimate's lower bound",
        );
        c.range(
            "safety.min_damping_ratio",
            s.min_damping_ratio,
            0.0,
            0.2,
            "a damping ratio in [0, 0.2]",
        );
        c.range(
            "safety.clearance_disagreement_factor",
            s.clearance_disagreement_factor,
            1.0,
            10.0,
            "a factor (>= 1) between the measured and the model's flutter speeds",
        );
        c.count(
            "safety.max_consecutive_overruns",
            u64::from(s.max_consecutive_overruns),
            1,
            256,
            "a number of loop periods",
        );
    }

    /// A limit at or above full scale could never trip: the sensor saturates first.
    fn below_full_scale(&self, c: &mut Checker, key: &str, limit: f64, channel: &str) {
        if let Some(ch) = self.channel(channel)
            && ch.full_scale.is_finite()
            && limit >= ch.full_scale
        {
            c.push(
                key,
                limit,
                format!(
                    "a limit below the full scale of sensor {channel:?} ({} {})",
                    ch.full_scale,
                    ch.unit.as_str()
                ),
            );
        }
    }

    fn check_realtime(&self, c: &mut Checker) {
        let r = &self.realtime;
        c.count(
            "realtime.sched_fifo_priority",
            u64::from(r.sched_fifo_priority),
            0,
            99,
            "a SCHED_FIFO priority (0 = off)",
        );
        let mut seen = BTreeSet::new();
        for (i, &cpu) in r.cpu_affinity.iter().enumerate() {
            let key = format!("realtime.cpu_affinity[{i}]");
            if c.count(&key, u64::from(cpu), 0, 1023, "a CPU index") && !seen.insert(cpu) {
                c.push(key, cpu, "each CPU listed once");
            }
        }
        if r.loop_rate_hz != LOOP_RATE_HZ {
            c.push(
                "realtime.loop_rate_hz",
                r.loop_rate_hz,
                format!("{LOOP_RATE_HZ} (the CAN protocol and sample clock are built on it)"),
            );
        }
    }

    fn check_truth(&self, c: &mut Checker) {
        let t = &self.truth;
        c.range("truth.gj_scale", t.gj_scale, 0.5, 2.0, "a stiffness factor");
        c.range(
            "truth.ei_flap_scale",
            t.ei_flap_scale,
            0.5,
            2.0,
            "a stiffness factor",
        );
        if c.range(
            "truth.damping_scale",
            t.damping_scale,
            0.0,
            4.0,
            "a damping factor",
        ) {
            let w = &self.wing;
            let max_ratio = w
                .damping_ratio_flap
                .max(w.damping_ratio_lag)
                .max(w.damping_ratio_torsion);
            // An out-of-range ratio is already reported under [wing]; blaming the factor too
            // would point at the wrong line.
            if (0.0..=1.0).contains(&max_ratio) && max_ratio * t.damping_scale > 1.0 {
                c.push(
                    "truth.damping_scale",
                    t.damping_scale,
                    format!("a factor keeping every damping ratio <= 1 (largest: {max_ratio})"),
                );
            }
        }
        c.range(
            "truth.gust_amplitude_scale",
            t.gust_amplitude_scale,
            0.0,
            2.0,
            "an amplitude factor",
        );
    }
}

fn check_kr_against_frequency(c: &mut Checker, key: &str, s: &Support, mass: f64, tol: f64) {
    let omega = 2.0 * std::f64::consts::PI * s.omega_r1_hz;
    let expected = mass * omega * omega;
    if ((s.kr_n_per_m - expected) / expected).abs() > tol {
        c.push(
            key,
            s.kr_n_per_m,
            format!(
                "kr consistent with omega_r1_hz = {} Hz: M_eff (2 pi f)^2 = {expected:.4} N/m \
                 within {} % (M_eff = root.kr_check_mass_kg = {mass} kg)",
                s.omega_r1_hz,
                tol * 100.0
            ),
        );
    }
}

fn check_onera(c: &mut Checker, key: &str, o: &OneraSet) {
    c.positive(
        &format!("{key}.lift_slope_per_rad"),
        o.lift_slope_per_rad,
        20.0,
        "a lift slope per rad",
    );
    c.positive(
        &format!("{key}.lambda_l"),
        o.lambda_l,
        10.0,
        "a circulation lag pole",
    );
    c.range(
        &format!("{key}.alpha_l"),
        o.alpha_l,
        0.0,
        1.0,
        "a high-frequency circulation fraction",
    );
    for (field, v) in [
        ("s_l", o.s_l),
        ("k_vl", o.k_vl),
        ("sigma_l", o.sigma_l),
        ("sigma_m_prime", o.sigma_m_prime),
        ("sigma_m", o.sigma_m),
        ("s_m", o.s_m),
    ] {
        c.finite(&format!("{key}.{field}"), v);
    }
    for (field, law) in [
        ("stall_lift", &o.stall_lift),
        ("stall_moment", &o.stall_moment),
        ("stall_drag", &o.stall_drag),
    ] {
        check_stall_law(c, &format!("{key}.{field}"), law);
    }
}

fn check_stall_law(c: &mut Checker, key: &str, l: &StallLaw) {
    for (field, v) in [
        ("a0", l.a0),
        ("a2", l.a2),
        ("r0", l.r0),
        ("r2", l.r2),
        ("e2", l.e2),
    ] {
        c.finite(&format!("{key}.{field}"), v);
    }
}

fn check_calibration(c: &mut Checker, key: &str, cal: &Calibration, max_gust_hz: Option<f64>) {
    let n = cal.frequency_hz.len();
    if n < 2 {
        c.push(
            format!("{key}.frequency_hz"),
            format!("({n} points)"),
            "at least 2 points",
        );
    }
    for (field, len) in [("a1_deg", cal.a1_deg.len()), ("a2_deg", cal.a2_deg.len())] {
        if len != n {
            c.push(
                format!("{key}.{field}"),
                format!("({len} values)"),
                format!("one value per frequency_hz entry ({n})"),
            );
        }
    }
    for (j, &f) in cal.frequency_hz.iter().enumerate() {
        let fkey = format!("{key}.frequency_hz[{j}]");
        if !c.range(&fkey, f, 0.0, 1000.0, "a frequency in Hz") {
            continue;
        }
        if j > 0 {
            let prev = cal.frequency_hz[j - 1];
            if f <= prev {
                c.push(
                    fkey,
                    f,
                    format!("frequencies strictly increasing (previous: {prev})"),
                );
                continue;
            }
        }
        if let Some(max) = max_gust_hz
            && f > max
        {
            c.push(
                fkey,
                f,
                format!(
                    "a frequency the generator can reach: at most frequency_ratio * \
                     max_speed_rev_per_s = {max} Hz"
                ),
            );
        }
    }
    for (field, values) in [("a1_deg", &cal.a1_deg), ("a2_deg", &cal.a2_deg)] {
        for (j, &a) in values.iter().enumerate() {
            c.range(
                &format!("{key}.{field}[{j}]"),
                a,
                0.0,
                20.0,
                "a gust amplitude in degrees",
            );
        }
    }
}

fn check_channel(c: &mut Checker, key: &str, ch: &SensorChannel) {
    let k = |field: &str| format!("{key}.{field}");
    c.range(
        &k("station"),
        ch.station,
        0.0,
        1.0,
        "a span fraction (root 0, tip 1)",
    );
    c.range(
        &k("chord_offset_m"),
        ch.chord_offset_m,
        -1.0,
        1.0,
        "an offset in metres",
    );
    let expected_unit = ch.kind.unit();
    if ch.unit != expected_unit {
        c.push(
            k("unit"),
            quoted(ch.unit.as_str()),
            format!(
                "{:?} for kind {:?}",
                expected_unit.as_str(),
                ch.kind.as_str()
            ),
        );
    }
    let unit = ch.unit.as_str();
    let fs_ok = c.positive(
        &k("full_scale"),
        ch.full_scale,
        1e6,
        &format!("a full scale in {unit}"),
    );
    if c.range(
        &k("noise_rms"),
        ch.noise_rms,
        0.0,
        1e6,
        &format!("a noise level in {unit}"),
    ) && fs_ok
        && ch.noise_rms >= ch.full_scale
    {
        c.push(
            k("noise_rms"),
            ch.noise_rms,
            format!("noise below the full scale ({})", ch.full_scale),
        );
    }
    if c.finite(&k("scale"), ch.scale) && ch.scale == 0.0 {
        c.push(k("scale"), ch.scale, "a non-zero calibration scale");
    }
    c.finite(&k("offset"), ch.offset);
    if ch.sample_rate_hz != LOOP_RATE_HZ {
        c.push(
            k("sample_rate_hz"),
            ch.sample_rate_hz,
            format!("{LOOP_RATE_HZ}: channels are sampled on the loop's SYNC"),
        );
    }
    let nyquist = f64::from(ch.sample_rate_hz) / 2.0;
    c.positive(
        &k("anti_alias_hz"),
        ch.anti_alias_hz,
        nyquist.max(f64::MIN_POSITIVE),
        "a filter corner in Hz up to Nyquist",
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../../../rig-config/duke-hale.toml");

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
}
