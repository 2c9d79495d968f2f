//! From the file's vocabulary (degrees, chord fractions, named supports) to the model's
//! parameter structs (radians, offsets in metres, one kr).

use std::convert::Infallible;
use std::fmt;
use std::str::FromStr;

use gustrig_model::ModelParams;
use gustrig_model::gust::CalibrationCurve;
use gustrig_model::params as mp;
use serde::Serialize;

use crate::error::{ConfigError, Issue};
use crate::schema::{self, RigConfig, Support};
use crate::validate::{KR_RANGE_N_PER_M, quoted};

/// Which root support to build the model for.
#[derive(Debug, Clone, PartialEq)]
pub enum SupportSelect {
    /// `root.default_support`.
    Default,
    /// A `[[root.support]]` entry by name.
    Named(String),
    /// A spring not in the table (N/m), e.g. for a stiffness sweep.
    Kr(f64),
}

/// `default`, a number (`22.7`, or `kr=22.7`) for a custom kr in N/m, or else a support name.
impl FromStr for SupportSelect {
    type Err = Infallible;

    fn from_str(s: &str) -> Result<Self, Infallible> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("default") {
            return Ok(SupportSelect::Default);
        }
        let number = s.strip_prefix("kr=").unwrap_or(s);
        Ok(match number.trim().parse::<f64>() {
            Ok(kr) => SupportSelect::Kr(kr),
            Err(_) => SupportSelect::Named(s.to_owned()),
        })
    }
}

impl fmt::Display for SupportSelect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SupportSelect::Default => f.write_str("default"),
            SupportSelect::Named(n) => f.write_str(n),
            SupportSelect::Kr(kr) => write!(f, "kr={kr}"),
        }
    }
}

/// The support a selection resolved to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SupportRef<'a> {
    Table(&'a Support),
    Custom { kr_n_per_m: f64 },
}

impl SupportRef<'_> {
    pub fn kr_n_per_m(&self) -> f64 {
        match self {
            SupportRef::Table(s) => s.kr_n_per_m,
            SupportRef::Custom { kr_n_per_m } => *kr_n_per_m,
        }
    }

    /// The table name, `None` for a custom kr.
    pub fn name(&self) -> Option<&str> {
        match self {
            SupportRef::Table(s) => Some(&s.name),
            SupportRef::Custom { .. } => None,
        }
    }
}

impl RigConfig {
    pub fn support(&self, select: &SupportSelect) -> Result<SupportRef<'_>, ConfigError> {
        let by_name = |name: &str| {
            self.root
                .support
                .iter()
                .find(|s| s.name == name)
                .map(SupportRef::Table)
                .ok_or_else(|| {
                    self.invalid(
                        "support",
                        quoted(name),
                        format!(
                            "one of the [[root.support]] names: {}",
                            self.support_names()
                        ),
                    )
                })
        };
        match select {
            SupportSelect::Default => by_name(&self.root.default_support),
            SupportSelect::Named(name) => by_name(name),
            SupportSelect::Kr(kr) => {
                let (lo, hi) = KR_RANGE_N_PER_M;
                if kr.is_finite() && *kr >= lo && *kr <= hi {
                    Ok(SupportRef::Custom { kr_n_per_m: *kr })
                } else {
                    Err(self.invalid("support", kr, format!("a kr in N/m in [{lo}, {hi}]")))
                }
            }
        }
    }

    /// The predictor's parameters for one support. Re-validates first because the fields are
    /// public and may have been edited since loading.
    pub fn model_params(&self, select: &SupportSelect) -> Result<ModelParams, ConfigError> {
        self.validate()?;
        let kr_n_per_m = self.support(select)?.kr_n_per_m();
        let onera = self.onera()?;
        let channel_field = |name: &str, f: fn(&schema::SensorChannel) -> f64| {
            self.channel(name).map(f).ok_or_else(|| {
                self.invalid(
                    "sensors.channel",
                    format!("(no channel named {name:?})"),
                    format!("a [[sensors.channel]] named {name:?}"),
                )
            })
        };
        let w = &self.wing;
        let t = &self.tip_body;
        let s = &self.structure;
        let a = &self.aero;
        let p = &a.polar;
        let params = ModelParams {
            wing: mp::WingParams {
                span_m: w.span_m,
                chord_m: w.chord_m,
                mass_per_length_kg_per_m: w.mass_per_length_kg_per_m,
                pitch_inertia_kg_m: w.pitch_inertia_kg_m,
                cg_ahead_of_ea_m: w.cg_ahead_of_ea_m(),
                ei_flap_n_m2: w.ei_flap_n_m2,
                ei_lag_n_m2: w.ei_lag_n_m2,
                gj_n_m2: w.gj_n_m2,
                damping_ratio_flap: w.damping_ratio_flap,
                damping_ratio_lag: w.damping_ratio_lag,
                damping_ratio_torsion: w.damping_ratio_torsion,
            },
            tip: mp::TipBodyParams {
                mass_kg: t.mass_kg,
                inertia_x_kg_m2: t.inertia_x_kg_m2,
                inertia_y_kg_m2: t.inertia_y_kg_m2,
                inertia_z_kg_m2: t.inertia_z_kg_m2,
                radius_m: t.radius_m,
                length_m: t.length_m,
                end_length_m: t.end_length_m,
                inertia_assignment: match t.inertia_assignment {
                    schema::InertiaAssignment::Physical => mp::InertiaAssignment::Physical,
                    schema::InertiaAssignment::Printed => mp::InertiaAssignment::Printed,
                },
                munk_moment: t.munk_moment,
            },
            root: mp::RootParams {
                kr_n_per_m,
                socket_mass_kg: self.root.socket_mass_kg,
                second_mode: None,
            },
            basis: mp::BasisParams {
                flap_modes: s.flap_modes,
                lag_modes: s.lag_modes,
                torsion_modes: s.torsion_modes,
                quadrature_points: s.quadrature_points,
            },
            damping: match s.damping_model {
                schema::DampingModel::Paper => mp::DampingModel::Paper,
                schema::DampingModel::Coupled => mp::DampingModel::Coupled,
            },
            gravity_mps2: s.gravity_mps2,
            nonlinear_structure: s.nonlinear,
            aero: mp::AeroParams {
                enabled: a.enabled,
                air_density_kg_per_m3: a.air_density_kg_per_m3,
                strips: a.strips,
                onera: onera_coefficients(onera),
                polar: mp::PolarParams {
                    stall_angle_rad: p.stall_angle_deg.to_radians(),
                    stall_width_rad: p.stall_width_deg.to_radians(),
                    lift_drop: p.lift_drop,
                    cd0: p.cd0,
                    cd_stall_growth_per_rad2: p.cd_stall_growth_per_rad2,
                    cm0: p.cm0,
                    cm_stall_growth_per_rad2: p.cm_stall_growth_per_rad2,
                },
                lift_tilt: a.lift_tilt,
                lag_velocity_in_airspeed: a.lag_velocity_in_airspeed,
            },
            sensors: mp::SensorStations {
                midspan_accel_station: channel_field("midspan_flap_accel", |c| c.station)?,
                tip_accel_station: channel_field("tip_flap_accel", |c| c.station)?,
                body_accel_offset_m: channel_field("body_flap_accel", |c| c.chord_offset_m)?,
            },
            dt_s: self.integration.dt_s,
        };
        self.model_checked(params)
    }

    /// The virtual rig's truth plant: `model_params` with the `[truth]` factors applied, and
    /// the bi-beam's second mode where `truth.second_bibeam_mode` is on.
    pub fn truth_params(&self, select: &SupportSelect) -> Result<ModelParams, ConfigError> {
        let mut p = self.model_params(select)?;
        let t = &self.truth;
        if t.second_bibeam_mode {
            p.root.second_mode = Some(self.second_bibeam_mode(select)?);
        }
        p.wing.gj_n_m2 *= t.gj_scale;
        p.wing.ei_flap_n_m2 *= t.ei_flap_scale;
        p.wing.damping_ratio_flap *= t.damping_scale;
        p.wing.damping_ratio_lag *= t.damping_scale;
        p.wing.damping_ratio_torsion *= t.damping_scale;
        self.model_checked(p)
    }

    /// The bi-beam + socket's second mode at a support. The leaves' bending stiffness is
    /// fitted so that the first mode has the support's measured frequency (spec §3.6: the real
    /// clamp is 20–45 % softer than ideal leaves, and by a length-dependent amount); stiffness
    /// scales every frequency alike, so this fixes the second. A custom kr has no bi-beam
    /// length: it takes the second mode of the table support nearest in ln kr.
    pub fn second_bibeam_mode(
        &self,
        select: &SupportSelect,
    ) -> Result<gustrig_model::params::BibeamSecondMode, ConfigError> {
        let support = match self.support(select)? {
            SupportRef::Table(s) => s,
            SupportRef::Custom { kr_n_per_m } => self
                .root
                .support
                .iter()
                .min_by(|a, b| {
                    let d = |s: &Support| (s.kr_n_per_m / kr_n_per_m).ln().abs();
                    d(a).total_cmp(&d(b))
                })
                .ok_or_else(|| {
                    self.invalid("root.support", "[]", "at least one [[root.support]] entry")
                })?,
        };
        let beam = gustrig_model::Bibeam {
            // Nominal two 69 GPa leaves; only the ratio to the fitted value matters.
            ei_n_m2: 0.067,
            mass_per_length_kg_per_m: self.root.bibeam_mass_per_length_kg_per_m,
            length_m: support.bibeam_length_m,
            socket_mass_kg: self.root.socket_mass_kg,
        };
        let modes = beam.modes(2).map_err(|e| {
            self.invalid(
                "root.bibeam_mass_per_length_kg_per_m",
                self.root.bibeam_mass_per_length_kg_per_m,
                format!("a bi-beam with two modes ({e})"),
            )
        })?;
        let ratio = support.omega_r1_hz / modes[0].frequency_hz;
        Ok(gustrig_model::params::BibeamSecondMode {
            frequency_hz: modes[1].frequency_hz * ratio,
            modal_mass_kg: modes[1].modal_mass_kg,
            damping_ratio: self.root.bibeam_damping_ratio,
        })
    }

    /// The generator calibration in radians, for the predictor.
    pub fn gust_calibration(&self) -> gustrig_model::GustCalibration {
        self.calibration_scaled(1.0)
    }

    /// The calibration the truth plant sees: amplitudes times `truth.gust_amplitude_scale`.
    pub fn truth_gust_calibration(&self) -> gustrig_model::GustCalibration {
        self.calibration_scaled(self.truth.gust_amplitude_scale)
    }

    /// Gust frequency for a cylinder rotation rate.
    pub fn gust_frequency_hz(&self, rotation_rev_per_s: f64) -> f64 {
        self.gust_generator.frequency_ratio * rotation_rev_per_s
    }

    /// Cylinder rotation rate for a gust frequency.
    pub fn rsc_speed_rev_per_s(&self, gust_frequency_hz: f64) -> f64 {
        gust_frequency_hz / self.gust_generator.frequency_ratio
    }

    fn calibration_scaled(&self, factor: f64) -> gustrig_model::GustCalibration {
        let rad = |v: &[f64]| v.iter().map(|d| d.to_radians() * factor).collect();
        gustrig_model::GustCalibration {
            curves: self
                .gust_generator
                .calibration
                .iter()
                .map(|c| CalibrationCurve {
                    airspeed_mps: c.airspeed_mps,
                    frequency_hz: c.frequency_hz.clone(),
                    a1_rad: rad(&c.a1_deg),
                    a2_rad: rad(&c.a2_deg),
                })
                .collect(),
        }
    }

    fn onera(&self) -> Result<&schema::OneraSet, ConfigError> {
        self.aero
            .onera_sets
            .get(&self.aero.onera_set)
            .ok_or_else(|| {
                self.invalid(
                    "aero.onera_set",
                    quoted(&self.aero.onera_set),
                    "the name of an [aero.onera_sets.NAME] table",
                )
            })
    }

    fn model_checked(&self, params: ModelParams) -> Result<ModelParams, ConfigError> {
        params.validate().map_err(|source| ConfigError::Model {
            file: self.file.clone(),
            source,
        })?;
        Ok(params)
    }

    fn invalid(
        &self,
        key: &str,
        value: impl fmt::Display,
        expected: impl Into<String>,
    ) -> ConfigError {
        ConfigError::invalid(
            &self.file,
            Issue {
                key: key.to_owned(),
                value: value.to_string(),
                expected: expected.into(),
            },
        )
    }
}

fn onera_coefficients(o: &schema::OneraSet) -> mp::OneraCoefficients {
    let law = |l: &schema::StallLaw| mp::StallLaw {
        a0: l.a0,
        a2: l.a2,
        r0: l.r0,
        r2: l.r2,
        e2: l.e2,
    };
    mp::OneraCoefficients {
        lift_slope_per_rad: o.lift_slope_per_rad,
        s_l: o.s_l,
        k_vl: o.k_vl,
        lambda_l: o.lambda_l,
        alpha_l: o.alpha_l,
        sigma_l: o.sigma_l,
        sigma_m_prime: o.sigma_m_prime,
        sigma_m: o.sigma_m,
        s_m: o.s_m,
        stall_lift: law(&o.stall_lift),
        stall_moment: law(&o.stall_moment),
        stall_drag: law(&o.stall_drag),
    }
}
