//! `[root]` and its `[[root.support]]` entries.

use std::collections::BTreeSet;

use super::{Checker, KR_RANGE_N_PER_M, quoted};
use crate::schema::{RigConfig, Support};

impl RigConfig {
    pub(super) fn check_root(&self, c: &mut Checker) {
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
