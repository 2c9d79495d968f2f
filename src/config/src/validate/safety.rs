//! `[tunnel]`, `[safety]` and `[realtime]`.

use std::collections::BTreeSet;

use super::{Checker, LOOP_RATE_HZ};
use crate::schema::RigConfig;

impl RigConfig {
    pub(super) fn check_tunnel(&self, c: &mut Checker) {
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

    pub(super) fn check_safety(&self, c: &mut Checker) {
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

    pub(super) fn check_realtime(&self, c: &mut Checker) {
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
}
