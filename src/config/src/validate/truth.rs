//! `[truth]`: the simulated plant's deviations from the model.

use super::Checker;
use crate::schema::RigConfig;

impl RigConfig {
    pub(super) fn check_truth(&self, c: &mut Checker) {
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
