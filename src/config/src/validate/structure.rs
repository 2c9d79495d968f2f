//! `[rig]`, `[wing]`, `[tip_body]` and `[structure]`.

use super::{Checker, SCHEMA_VERSION};
use crate::schema::RigConfig;

impl RigConfig {
    pub(super) fn check_rig(&self, c: &mut Checker) {
        c.name("rig.name", &self.rig.name);
        if self.rig.schema_version != SCHEMA_VERSION {
            c.push(
                "rig.schema_version",
                self.rig.schema_version,
                format!("{SCHEMA_VERSION} (the only version this build reads)"),
            );
        }
    }

    pub(super) fn check_wing(&self, c: &mut Checker) {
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

    pub(super) fn check_tip_body(&self, c: &mut Checker) {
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

    pub(super) fn check_structure(&self, c: &mut Checker) {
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
}
