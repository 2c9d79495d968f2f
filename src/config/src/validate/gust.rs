//! `[integration]` and `[gust_generator]` with its calibration curves.

use super::{Checker, LOOP_RATE_HZ};
use crate::schema::{Calibration, RigConfig};

impl RigConfig {
    pub(super) fn check_integration(&self, c: &mut Checker) {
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

    pub(super) fn check_gust_generator(&self, c: &mut Checker) {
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
