//! Physical and numerical parameters of the model, in SI units (names carry the unit).
//! Defaults reproduce the paper's Table 1/Table 2 rig with the spec's §0.1 choices.

use serde::Serialize;

use crate::error::ModelError;

/// The wing beam (paper Table 1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WingParams {
    pub span_m: f64,
    pub chord_m: f64,
    pub mass_per_length_kg_per_m: f64,
    /// Pitch mass moment of inertia per unit span about the elastic axis (kg m^2 / m).
    pub pitch_inertia_kg_m: f64,
    /// Centre of gravity ahead of the elastic axis (positive toward the leading edge).
    pub cg_ahead_of_ea_m: f64,
    pub ei_flap_n_m2: f64,
    pub ei_lag_n_m2: f64,
    pub gj_n_m2: f64,
    pub damping_ratio_flap: f64,
    pub damping_ratio_lag: f64,
    pub damping_ratio_torsion: f64,
}

/// Which tip rotary inertia sits on which slope (spec §3.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InertiaAssignment {
    /// I_y on the flap slope, I_z0 on the lag slope (the physics of a chordwise body).
    Physical,
    /// As printed in the paper's A_vij / A_wij (swapped).
    Printed,
}

/// Tip slender body (paper Table 1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TipBodyParams {
    pub mass_kg: f64,
    /// I_x0: about the span axis (pitch).
    pub inertia_x_kg_m2: f64,
    /// I_y: about the body's own (chordwise) axis.
    pub inertia_y_kg_m2: f64,
    /// I_z0: about the flap-normal axis.
    pub inertia_z_kg_m2: f64,
    pub radius_m: f64,
    /// Overall length, nose to tail.
    pub length_m: f64,
    /// Each paraboloidal end's length, inside `length_m` (0: a flat-ended cylinder).
    pub end_length_m: f64,
    pub inertia_assignment: InertiaAssignment,
    /// Munk moment of linear slender-body theory (spec §4.6).
    pub munk_moment: bool,
}

/// Flexible root support reduced to a spring-mass (paper component B, first mode), and
/// optionally the bi-beam's second mode beside it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RootParams {
    pub kr_n_per_m: f64,
    pub socket_mass_kg: f64,
    pub second_mode: Option<BibeamSecondMode>,
}

/// The bi-beam + socket's second mode (see `bibeam`): one more generalized coordinate r2, the
/// socket displacement being the wing root's w(0) = r1 + r2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BibeamSecondMode {
    /// With the socket alone (no wing): the paper's omega_r2.
    pub frequency_hz: f64,
    /// Normalised to unit socket displacement.
    pub modal_mass_kg: f64,
    pub damping_ratio: f64,
}

/// Number of modes of each family (paper: 4 flap incl. rigid translation, 1 lag, 1 torsion).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BasisParams {
    pub flap_modes: usize,
    pub lag_modes: usize,
    pub torsion_modes: usize,
    pub quadrature_points: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DampingModel {
    /// 2 xi omega_i m_i on the bare-beam modal diagonal, as printed (rigid mode undamped).
    Paper,
    /// xi on the coupled in-vacuo modes of the hanging wing (spec §3.7).
    Coupled,
}

/// One ONERA stall-coefficient law: a = a0 + a2 dC^2, r = (r0 + r2 dC^2)^2, e = e2 dC^2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StallLaw {
    pub a0: f64,
    pub a2: f64,
    pub r0: f64,
    pub r2: f64,
    pub e2: f64,
}

/// ONERA coefficients (spec §4.3): attached part and the three stall laws.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OneraCoefficients {
    pub lift_slope_per_rad: f64,
    pub s_l: f64,
    pub k_vl: f64,
    pub lambda_l: f64,
    pub alpha_l: f64,
    pub sigma_l: f64,
    pub sigma_m_prime: f64,
    pub sigma_m: f64,
    pub s_m: f64,
    pub stall_lift: StallLaw,
    pub stall_moment: StallLaw,
    pub stall_drag: StallLaw,
}

impl OneraCoefficients {
    /// Theodorsen-consistent attached set (spec 4.3a) with stall set "A" (4.3b).
    pub fn set_a() -> Self {
        use std::f64::consts::PI;
        Self {
            lift_slope_per_rad: 2.0 * PI,
            s_l: PI,
            k_vl: PI / 2.0,
            lambda_l: 0.17,
            alpha_l: 0.53,
            sigma_l: 2.0 * PI,
            sigma_m_prime: -PI / 4.0,
            sigma_m: -PI / 4.0,
            s_m: -3.0 * PI / 16.0,
            stall_lift: StallLaw {
                a0: 0.30,
                a2: 0.20,
                r0: 0.18,
                r2: 0.18,
                e2: -1.50,
            },
            stall_drag: StallLaw {
                a0: 0.25,
                a2: 0.0,
                r0: 0.22,
                r2: 0.20,
                e2: -1.15,
            },
            stall_moment: StallLaw {
                a0: 0.25,
                a2: 0.05,
                r0: 0.22,
                r2: 0.20,
                e2: 1.425,
            },
        }
    }
}

/// Smooth analytic static polar of a symmetric section (see `aero::polar`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolarParams {
    pub stall_angle_rad: f64,
    pub stall_width_rad: f64,
    pub lift_drop: f64,
    pub cd0: f64,
    pub cd_stall_growth_per_rad2: f64,
    pub cm0: f64,
    pub cm_stall_growth_per_rad2: f64,
}

impl Default for PolarParams {
    fn default() -> Self {
        Self {
            stall_angle_rad: 9f64.to_radians(),
            stall_width_rad: 2f64.to_radians(),
            lift_drop: 0.35,
            cd0: 0.015,
            cd_stall_growth_per_rad2: 6.0,
            cm0: 0.0,
            cm_stall_growth_per_rad2: 1.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AeroParams {
    pub enabled: bool,
    pub air_density_kg_per_m3: f64,
    pub strips: usize,
    pub onera: OneraCoefficients,
    pub polar: PolarParams,
    /// Project lift through the inflow angle into the lag force (spec §4.1).
    pub lift_tilt: bool,
    /// Relative airspeed U + v_dot in the strip equations.
    pub lag_velocity_in_airspeed: bool,
}

/// Where the sensors sit (span fractions and chordwise offsets).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorStations {
    pub midspan_accel_station: f64,
    pub tip_accel_station: f64,
    /// Chordwise distance of the slender-body accelerometer ahead of the elastic axis.
    pub body_accel_offset_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelParams {
    pub wing: WingParams,
    pub tip: TipBodyParams,
    pub root: RootParams,
    pub basis: BasisParams,
    pub damping: DampingModel,
    /// 0 switches the hanging wing's gravity tension off.
    pub gravity_mps2: f64,
    pub nonlinear_structure: bool,
    pub aero: AeroParams,
    pub sensors: SensorStations,
    pub dt_s: f64,
}

impl ModelParams {
    /// The paper's rig at the softest support (kr = 22.7625 N/m), spec §0.1 defaults.
    pub fn duke_hale() -> Self {
        Self {
            wing: WingParams {
                span_m: 0.4572,
                chord_m: 0.0508,
                mass_per_length_kg_per_m: 0.2384,
                pitch_inertia_kg_m: 0.2056e-4,
                cg_ahead_of_ea_m: 0.01 * 0.0508,
                ei_flap_n_m2: 0.7466,
                ei_lag_n_m2: 20.57,
                gj_n_m2: 1.178,
                damping_ratio_flap: 0.02,
                damping_ratio_lag: 0.025,
                damping_ratio_torsion: 0.031,
            },
            tip: TipBodyParams {
                mass_kg: 0.038,
                inertia_x_kg_m2: 0.7956e-4,
                inertia_y_kg_m2: 0.3456e-6,
                inertia_z_kg_m2: 0.7956e-4,
                radius_m: 0.4762e-2,
                length_m: 0.1414,
                // 0.45 in fore- and aft-bodies (paper, model description).
                end_length_m: 0.01143,
                inertia_assignment: InertiaAssignment::Physical,
                munk_moment: true,
            },
            root: RootParams {
                kr_n_per_m: 22.7625,
                socket_mass_kg: 0.2027,
                second_mode: None,
            },
            basis: BasisParams {
                flap_modes: 4,
                lag_modes: 1,
                torsion_modes: 1,
                quadrature_points: 64,
            },
            damping: DampingModel::Paper,
            gravity_mps2: 9.81,
            nonlinear_structure: true,
            aero: AeroParams {
                enabled: true,
                air_density_kg_per_m3: 1.225,
                strips: 10,
                onera: OneraCoefficients::set_a(),
                polar: PolarParams::default(),
                lift_tilt: true,
                lag_velocity_in_airspeed: true,
            },
            sensors: SensorStations {
                midspan_accel_station: 0.5,
                tip_accel_station: 1.0,
                body_accel_offset_m: 0.0707,
            },
            dt_s: 1.0 / 2048.0,
        }
    }

    /// Rejects non-physical values, naming the parameter. Stability of dt is checked when the
    /// structure is assembled (it needs the frequencies).
    pub fn validate(&self) -> Result<(), ModelError> {
        let w = &self.wing;
        positive("wing.span_m", w.span_m)?;
        positive("wing.chord_m", w.chord_m)?;
        positive("wing.mass_per_length_kg_per_m", w.mass_per_length_kg_per_m)?;
        positive("wing.pitch_inertia_kg_m", w.pitch_inertia_kg_m)?;
        positive("wing.ei_flap_n_m2", w.ei_flap_n_m2)?;
        positive("wing.ei_lag_n_m2", w.ei_lag_n_m2)?;
        positive("wing.gj_n_m2", w.gj_n_m2)?;
        finite("wing.cg_ahead_of_ea_m", w.cg_ahead_of_ea_m)?;
        if w.cg_ahead_of_ea_m.abs() > w.chord_m {
            return Err(ModelError::param(
                "wing.cg_ahead_of_ea_m",
                w.cg_ahead_of_ea_m,
                "an offset smaller than the chord",
            ));
        }
        for (name, v) in [
            ("wing.damping_ratio_flap", w.damping_ratio_flap),
            ("wing.damping_ratio_lag", w.damping_ratio_lag),
            ("wing.damping_ratio_torsion", w.damping_ratio_torsion),
        ] {
            in_range(name, v, 0.0, 1.0)?;
        }
        let t = &self.tip;
        non_negative("tip_body.mass_kg", t.mass_kg)?;
        non_negative("tip_body.inertia_x_kg_m2", t.inertia_x_kg_m2)?;
        non_negative("tip_body.inertia_y_kg_m2", t.inertia_y_kg_m2)?;
        non_negative("tip_body.inertia_z_kg_m2", t.inertia_z_kg_m2)?;
        non_negative("tip_body.radius_m", t.radius_m)?;
        non_negative("tip_body.length_m", t.length_m)?;
        in_range(
            "tip_body.end_length_m",
            t.end_length_m,
            0.0,
            t.length_m / 2.0,
        )?;
        in_range("root.kr_n_per_m", self.root.kr_n_per_m, 0.0, 1.0e7)?;
        non_negative("root.socket_mass_kg", self.root.socket_mass_kg)?;
        if let Some(m2) = &self.root.second_mode {
            positive("root.second_mode.frequency_hz", m2.frequency_hz)?;
            positive("root.second_mode.modal_mass_kg", m2.modal_mass_kg)?;
            non_negative("root.second_mode.damping_ratio", m2.damping_ratio)?;
            if self.root.socket_mass_kg <= 0.0 {
                return Err(ModelError::param(
                    "root.socket_mass_kg",
                    self.root.socket_mass_kg,
                    "a positive socket mass when the bi-beam's second mode is on",
                ));
            }
        }
        let b = &self.basis;
        in_range("basis.flap_modes", b.flap_modes as f64, 1.0, 16.0)?;
        in_range("basis.lag_modes", b.lag_modes as f64, 1.0, 16.0)?;
        in_range("basis.torsion_modes", b.torsion_modes as f64, 1.0, 16.0)?;
        in_range(
            "basis.quadrature_points",
            b.quadrature_points as f64,
            16.0,
            512.0,
        )?;
        in_range("gravity_mps2", self.gravity_mps2, 0.0, 20.0)?;
        let a = &self.aero;
        in_range(
            "aero.air_density_kg_per_m3",
            a.air_density_kg_per_m3,
            0.0,
            10.0,
        )?;
        in_range("aero.strips", a.strips as f64, 1.0, 200.0)?;
        let p = &a.polar;
        in_range("aero.polar.stall_angle_rad", p.stall_angle_rad, 0.01, 0.6)?;
        positive("aero.polar.stall_width_rad", p.stall_width_rad)?;
        non_negative("aero.polar.cd0", p.cd0)?;
        positive("aero.onera.lambda_l", a.onera.lambda_l)?;
        positive("aero.onera.lift_slope_per_rad", a.onera.lift_slope_per_rad)?;
        let s = &self.sensors;
        in_range(
            "sensors.midspan_accel_station",
            s.midspan_accel_station,
            0.0,
            1.0,
        )?;
        in_range("sensors.tip_accel_station", s.tip_accel_station, 0.0, 1.0)?;
        finite("sensors.body_accel_offset_m", s.body_accel_offset_m)?;
        in_range("dt_s", self.dt_s, 1e-6, 0.01)?;
        Ok(())
    }
}

fn finite(name: &'static str, v: f64) -> Result<(), ModelError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ModelError::param(name, v, "a finite number"))
    }
}

fn positive(name: &'static str, v: f64) -> Result<(), ModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ModelError::param(name, v, "a positive number"))
    }
}

fn non_negative(name: &'static str, v: f64) -> Result<(), ModelError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ModelError::param(name, v, "a number >= 0"))
    }
}

fn in_range(name: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), ModelError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ModelError::Parameter {
            name,
            value: v,
            expected: format!("a value in [{lo}, {hi}]"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        ModelParams::duke_hale().validate().expect("defaults valid");
    }

    #[test]
    fn non_physical_values_are_named() {
        let mut p = ModelParams::duke_hale();
        p.wing.ei_flap_n_m2 = -1.0;
        let e = p.validate().expect_err("negative stiffness");
        assert!(e.to_string().contains("wing.ei_flap_n_m2"), "{e}");
        let mut p = ModelParams::duke_hale();
        p.wing.span_m = 0.0;
        assert!(
            p.validate()
                .expect_err("zero span")
                .to_string()
                .contains("span_m")
        );
        let mut p = ModelParams::duke_hale();
        p.root.kr_n_per_m = -5.0;
        assert!(
            p.validate()
                .expect_err("kr")
                .to_string()
                .contains("kr_n_per_m")
        );
        let mut p = ModelParams::duke_hale();
        p.tip.mass_kg = -0.1;
        assert!(
            p.validate()
                .expect_err("mass")
                .to_string()
                .contains("tip_body.mass_kg")
        );
    }
}
