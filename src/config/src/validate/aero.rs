//! `[aero]`: air, strips, the ONERA coefficient sets and the static polar.

use super::{Checker, quoted};
use crate::schema::{OneraSet, RigConfig, StallLaw};

impl RigConfig {
    pub(super) fn check_aero(&self, c: &mut Checker) {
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
