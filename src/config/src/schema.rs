//! The file format: one struct per TOML section. Every struct denies unknown fields so a typo
//! (`span_mm`) is an error rather than a silently ignored key that leaves a default in force.
//! Key names carry their unit; the structs hold exactly what the file says (degrees stay
//! degrees) and `resolve` converts to the model's SI/radian parameters.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// A whole rig description, as loaded and validated from one TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    pub rig: RigInfo,
    pub wing: Wing,
    pub tip_body: TipBody,
    pub root: Root,
    pub structure: Structure,
    pub aero: Aero,
    pub integration: Integration,
    pub gust_generator: GustGenerator,
    pub sensors: Sensors,
    pub tunnel: Tunnel,
    pub safety: Safety,
    pub realtime: Realtime,
    pub truth: Truth,
    /// Where the text came from, for error messages; not part of the file format.
    #[serde(skip)]
    pub(crate) file: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigInfo {
    pub name: String,
    pub description: String,
    pub schema_version: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wing {
    pub span_m: f64,
    pub chord_m: f64,
    pub mass_per_length_kg_per_m: f64,
    /// Per unit span, about the elastic axis (kg m^2 / m).
    pub pitch_inertia_kg_m: f64,
    /// Measured from the leading edge.
    pub elastic_axis_chord_fraction: f64,
    /// Measured from the leading edge.
    pub cg_chord_fraction: f64,
    pub ei_flap_n_m2: f64,
    pub ei_lag_n_m2: f64,
    pub gj_n_m2: f64,
    pub damping_ratio_flap: f64,
    pub damping_ratio_lag: f64,
    pub damping_ratio_torsion: f64,
}

impl Wing {
    /// Positive toward the leading edge, the model's sign convention.
    pub fn cg_ahead_of_ea_m(&self) -> f64 {
        (self.elastic_axis_chord_fraction - self.cg_chord_fraction) * self.chord_m
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InertiaAssignment {
    Physical,
    Printed,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipBody {
    pub mass_kg: f64,
    pub inertia_x_kg_m2: f64,
    pub inertia_y_kg_m2: f64,
    pub inertia_z_kg_m2: f64,
    pub radius_m: f64,
    /// Overall length, nose to tail.
    pub length_m: f64,
    /// Length of each paraboloidal end (fore- and aft-body), part of `length_m`. Absent in
    /// rig files from before it was read: 0, a flat-ended cylinder, so their sessions still
    /// replay bit for bit.
    #[serde(default)]
    pub end_length_m: f64,
    pub inertia_assignment: InertiaAssignment,
    pub munk_moment: bool,
}

fn default_kr_check_mass_kg() -> f64 {
    0.2025
}

fn default_kr_check_tolerance() -> f64 {
    0.01
}

/// Two aluminium leaves of 4.445 cm x 0.5 mm (paper Table 1).
fn default_bibeam_mass_per_length() -> f64 {
    2.0 * 2700.0 * 0.04445 * 0.0005
}

fn default_bibeam_damping_ratio() -> f64 {
    0.02
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Root {
    pub socket_mass_kg: f64,
    /// Effective mass with which each support's kr must match its measured frequency.
    #[serde(default = "default_kr_check_mass_kg")]
    pub kr_check_mass_kg: f64,
    /// Relative tolerance of that check.
    #[serde(default = "default_kr_check_tolerance")]
    pub kr_check_tolerance: f64,
    /// Both leaves together; with Mr and each support's length and measured first frequency
    /// it fixes the bi-beam's second mode (used where `truth.second_bibeam_mode` is on).
    #[serde(default = "default_bibeam_mass_per_length")]
    pub bibeam_mass_per_length_kg_per_m: f64,
    /// Modal damping ratio of that second mode.
    #[serde(default = "default_bibeam_damping_ratio")]
    pub bibeam_damping_ratio: f64,
    pub default_support: String,
    pub support: Vec<Support>,
}

/// One bi-beam clamping position (paper Table 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Support {
    pub name: String,
    pub bibeam_length_m: f64,
    pub omega_r1_hz: f64,
    pub kr_n_per_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DampingModel {
    Paper,
    Coupled,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Structure {
    pub flap_modes: usize,
    pub lag_modes: usize,
    pub torsion_modes: usize,
    pub quadrature_points: usize,
    pub damping_model: DampingModel,
    pub gravity_mps2: f64,
    pub nonlinear: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aero {
    pub enabled: bool,
    pub air_density_kg_per_m3: f64,
    pub strips: usize,
    pub lift_tilt: bool,
    pub lag_velocity_in_airspeed: bool,
    /// Key into `onera_sets`.
    pub onera_set: String,
    pub onera_sets: BTreeMap<String, OneraSet>,
    pub polar: Polar,
}

/// ONERA coefficients, field for field the model's `OneraCoefficients`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OneraSet {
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

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StallLaw {
    pub a0: f64,
    pub a2: f64,
    pub r0: f64,
    pub r2: f64,
    pub e2: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Polar {
    pub stall_angle_deg: f64,
    pub stall_width_deg: f64,
    pub lift_drop: f64,
    pub cd0: f64,
    pub cd_stall_growth_per_rad2: f64,
    pub cm0: f64,
    pub cm_stall_growth_per_rad2: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Integration {
    pub dt_s: f64,
    pub output_decimation: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustGenerator {
    /// Gust frequency divided by the cylinder's rotation rate.
    pub frequency_ratio: f64,
    pub convection_delay_s: f64,
    pub max_speed_rev_per_s: f64,
    pub calibration: Vec<Calibration>,
}

/// Measured gust harmonics against gust frequency at one tunnel speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub airspeed_mps: f64,
    pub frequency_hz: Vec<f64>,
    pub a1_deg: Vec<f64>,
    pub a2_deg: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    pub channel: Vec<SensorChannel>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    Displacement,
    Accelerometer,
    GustProbe,
}

impl SensorKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SensorKind::Displacement => "displacement",
            SensorKind::Accelerometer => "accelerometer",
            SensorKind::GustProbe => "gust_probe",
        }
    }

    /// The one unit a channel of this kind reports in.
    pub fn unit(self) -> SensorUnit {
        match self {
            SensorKind::Displacement => SensorUnit::Metre,
            SensorKind::Accelerometer => SensorUnit::MetrePerSecond2,
            SensorKind::GustProbe => SensorUnit::Radian,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SensorUnit {
    #[serde(rename = "m")]
    Metre,
    #[serde(rename = "m/s^2")]
    MetrePerSecond2,
    #[serde(rename = "rad")]
    Radian,
}

impl SensorUnit {
    pub fn as_str(self) -> &'static str {
        match self {
            SensorUnit::Metre => "m",
            SensorUnit::MetrePerSecond2 => "m/s^2",
            SensorUnit::Radian => "rad",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorChannel {
    pub name: String,
    pub kind: SensorKind,
    /// Span fraction, root = 0, tip = 1.
    pub station: f64,
    /// Ahead of the elastic axis.
    pub chord_offset_m: f64,
    /// In `unit`.
    pub full_scale: f64,
    pub unit: SensorUnit,
    /// In `unit`.
    pub noise_rms: f64,
    /// Calibrated value = scale * raw + offset.
    pub scale: f64,
    pub offset: f64,
    pub sample_rate_hz: u32,
    pub anti_alias_hz: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tunnel {
    pub test_section_width_m: f64,
    pub test_section_height_m: f64,
    pub test_section_length_m: f64,
    pub max_airspeed_mps: f64,
    pub airspeed_tolerance_mps: f64,
    /// Fraction of the mean speed.
    pub turbulence_intensity: f64,
    /// Who sets the tunnel speed: `setpoint` (the controller sends TUNNEL_SETPOINT, the
    /// default) or `operator` (the plan pauses at each airspeed change for the operator).
    #[serde(default)]
    pub speed_control: SpeedControl,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedControl {
    #[default]
    Setpoint,
    Operator,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    pub max_tip_accel_mps2: f64,
    pub max_root_displacement_m: f64,
    pub max_rsc_speed_rev_per_s: f64,
    /// Planned airspeed times this must stay below the predicted flutter speed.
    pub flutter_margin: f64,
    pub stale_sample_periods: u32,
    pub heartbeat_timeout_ms: u32,
    pub drive_ack_timeout_ms: u32,
    pub max_consecutive_overruns: u32,
    pub min_free_disk_bytes: u64,
    /// After a trip the drive must report standstill within this, or the controller
    /// escalates to EMERGENCY_STOP. Default 2 s: the quick-stop ramp from full speed is 0.9 s.
    #[serde(default = "default_stop_timeout_ms")]
    pub stop_timeout_ms: u32,
    /// Below this reported speed the cylinder counts as stopped (encoder dither is ~0.002).
    #[serde(default = "default_stopped_speed")]
    pub stopped_speed_rev_per_s: f64,
    /// Live flutter clearance: the next step times this must stay below the lower bound of
    /// the flutter speed estimated from the measurements. Default 1.05: the bound is already
    /// the 97.7 % one-sided confidence bound, and measured on the virtual rig 1.15 on it
    /// stopped clearances at 61-78 % of the flutter speed (EXPERIMENTS.md).
    #[serde(default = "default_clearance_margin")]
    pub clearance_margin: f64,
    /// A clearance step whose measured damping ratio (any mode of the pair) is below this
    /// trips the run.
    #[serde(default = "default_min_damping_ratio")]
    pub min_damping_ratio: f64,
    /// When the measured and the model's flutter speeds differ by more than this factor
    /// (larger over smaller), the clearance holds for the operator instead of stepping.
    #[serde(default = "default_clearance_disagreement")]
    pub clearance_disagreement_factor: f64,
}

fn default_clearance_margin() -> f64 {
    1.05
}

fn default_min_damping_ratio() -> f64 {
    0.005
}

fn default_clearance_disagreement() -> f64 {
    1.3
}

fn default_stop_timeout_ms() -> u32 {
    2000
}

fn default_stopped_speed() -> f64 {
    0.05
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Realtime {
    /// 0 = do not request SCHED_FIFO.
    pub sched_fifo_priority: u32,
    pub lock_memory: bool,
    pub cpu_affinity: Vec<u32>,
    pub loop_rate_hz: u32,
}

/// The virtual rig's truth plant, as factors on the predictor's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Truth {
    pub gj_scale: f64,
    pub ei_flap_scale: f64,
    pub damping_scale: f64,
    /// Only a request: the model may not implement a second bi-beam mode.
    pub second_bibeam_mode: bool,
    pub gust_amplitude_scale: f64,
}
