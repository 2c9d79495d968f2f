//! What `gustrig config check` shows: the rig as the controller will use it, including the
//! derived numbers an operator would otherwise work out by hand to sanity-check a file.

use std::fmt::Write as _;

use serde::Serialize;

use crate::schema::RigConfig;
use crate::validate::LOOP_RATE_HZ;

/// Numbers implied by the file, not written in it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Derived {
    pub cg_ahead_of_ea_m: f64,
    pub wing_mass_kg: f64,
    /// Socket + wing + tip body: what the root spring carries in the rigid mode.
    pub suspended_mass_kg: f64,
    /// Gravity tension at the root of the hanging wing, g (mL + M).
    pub root_tension_n: f64,
    pub default_support: String,
    pub default_kr_n_per_m: Option<f64>,
    pub supports: Vec<SupportCheck>,
    pub output_sample_period_s: f64,
    pub output_rate_hz: f64,
    pub loop_period_ns: u64,
    /// Highest gust frequency the generator can make (frequency_ratio x max_speed_rev_per_s).
    pub max_gust_frequency_hz: f64,
}

/// A support row against the M_eff (2 pi f)^2 rule it was validated with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupportCheck {
    pub name: String,
    pub kr_n_per_m: f64,
    pub kr_from_frequency_n_per_m: f64,
    pub relative_deviation: f64,
}

/// The `--json` form: the file's content plus the derived values.
#[derive(Debug, Clone, Serialize)]
pub struct Resolved<'a> {
    pub file: &'a str,
    pub config: &'a RigConfig,
    pub derived: Derived,
}

impl RigConfig {
    pub fn derived(&self) -> Derived {
        let w = &self.wing;
        let wing_mass_kg = w.mass_per_length_kg_per_m * w.span_m;
        let tip = self.tip_body.mass_kg;
        let m_eff = self.root.kr_check_mass_kg;
        let supports = self
            .root
            .support
            .iter()
            .map(|s| {
                let omega = 2.0 * std::f64::consts::PI * s.omega_r1_hz;
                let k = m_eff * omega * omega;
                SupportCheck {
                    name: s.name.clone(),
                    kr_n_per_m: s.kr_n_per_m,
                    kr_from_frequency_n_per_m: k,
                    relative_deviation: (s.kr_n_per_m - k) / k,
                }
            })
            .collect();
        let default_kr_n_per_m = self
            .root
            .support
            .iter()
            .find(|s| s.name == self.root.default_support)
            .map(|s| s.kr_n_per_m);
        let output_sample_period_s =
            self.integration.dt_s * f64::from(self.integration.output_decimation);
        Derived {
            cg_ahead_of_ea_m: w.cg_ahead_of_ea_m(),
            wing_mass_kg,
            suspended_mass_kg: self.root.socket_mass_kg + wing_mass_kg + tip,
            root_tension_n: self.structure.gravity_mps2 * (wing_mass_kg + tip),
            default_support: self.root.default_support.clone(),
            default_kr_n_per_m,
            supports,
            output_sample_period_s,
            output_rate_hz: 1.0 / output_sample_period_s,
            loop_period_ns: 1_000_000_000 / u64::from(LOOP_RATE_HZ),
            max_gust_frequency_hz: self.gust_generator.frequency_ratio
                * self.gust_generator.max_speed_rev_per_s,
        }
    }

    /// Serialize this for a machine-readable dump.
    pub fn resolved(&self) -> Resolved<'_> {
        Resolved {
            file: &self.file,
            config: self,
            derived: self.derived(),
        }
    }

    /// A human-readable account of every section with derived values.
    pub fn resolved_summary(&self) -> String {
        let d = self.derived();
        let mut o = String::new();
        // Writing to a String cannot fail; the Results are ignored deliberately.
        let mut line = |s: String| {
            let _ = writeln!(o, "{s}");
        };
        let r = &self.rig;
        line(format!(
            "rig {:?} (schema {}) from {}",
            r.name, r.schema_version, self.file
        ));
        line(format!("  {}", r.description));

        let w = &self.wing;
        line("wing".into());
        line(format!(
            "  span {} m, chord {} m, {} kg/m (wing mass {:.4} kg)",
            w.span_m, w.chord_m, w.mass_per_length_kg_per_m, d.wing_mass_kg
        ));
        line(format!(
            "  pitch inertia {} kg m, elastic axis {} c, cg {} c -> cg ahead of EA {:.6} m",
            w.pitch_inertia_kg_m,
            w.elastic_axis_chord_fraction,
            w.cg_chord_fraction,
            d.cg_ahead_of_ea_m
        ));
        line(format!(
            "  EI flap {} N m^2, EI lag {} N m^2, GJ {} N m^2",
            w.ei_flap_n_m2, w.ei_lag_n_m2, w.gj_n_m2
        ));
        line(format!(
            "  damping ratios flap {} lag {} torsion {}",
            w.damping_ratio_flap, w.damping_ratio_lag, w.damping_ratio_torsion
        ));

        let t = &self.tip_body;
        line("tip body".into());
        line(format!(
            "  mass {} kg, I_x {} I_y {} I_z {} kg m^2, radius {} m, length {} m (ends {} m)",
            t.mass_kg,
            t.inertia_x_kg_m2,
            t.inertia_y_kg_m2,
            t.inertia_z_kg_m2,
            t.radius_m,
            t.length_m,
            t.end_length_m
        ));
        line(format!(
            "  inertia assignment {:?}, Munk moment {}",
            t.inertia_assignment,
            on_off(t.munk_moment)
        ));

        let root = &self.root;
        line("root".into());
        line(format!(
            "  socket mass {} kg; suspended mass {:.4} kg; root tension {:.3} N",
            root.socket_mass_kg, d.suspended_mass_kg, d.root_tension_n
        ));
        line(format!(
            "  kr check: M_eff {} kg, tolerance {} %",
            root.kr_check_mass_kg,
            root.kr_check_tolerance * 100.0
        ));
        line(format!(
            "  {:<12} {:>10} {:>10} {:>12} {:>14} {:>8}",
            "support", "l (m)", "f_r1 (Hz)", "kr (N/m)", "M_eff w^2", "dev %"
        ));
        for (s, chk) in root.support.iter().zip(&d.supports) {
            let mark = if s.name == root.default_support {
                " (default)"
            } else {
                ""
            };
            line(format!(
                "  {:<12} {:>10} {:>10} {:>12} {:>14.4} {:>8.3}{mark}",
                s.name,
                s.bibeam_length_m,
                s.omega_r1_hz,
                s.kr_n_per_m,
                chk.kr_from_frequency_n_per_m,
                chk.relative_deviation * 100.0
            ));
        }

        let s = &self.structure;
        line("structure".into());
        line(format!(
            "  modes flap {} lag {} torsion {}, {} quadrature points",
            s.flap_modes, s.lag_modes, s.torsion_modes, s.quadrature_points
        ));
        line(format!(
            "  damping model {:?}, gravity {} m/s^2, nonlinear {}",
            s.damping_model,
            s.gravity_mps2,
            on_off(s.nonlinear)
        ));

        let a = &self.aero;
        let p = &a.polar;
        line("aero".into());
        line(format!(
            "  {}, rho {} kg/m^3, {} strips, lift tilt {}, lag velocity in airspeed {}",
            on_off(a.enabled),
            a.air_density_kg_per_m3,
            a.strips,
            on_off(a.lift_tilt),
            on_off(a.lag_velocity_in_airspeed)
        ));
        let sets: Vec<&str> = a.onera_sets.keys().map(String::as_str).collect();
        line(format!(
            "  ONERA set {:?} (defined: {})",
            a.onera_set,
            sets.join(", ")
        ));
        if let Some(o) = a.onera_sets.get(&a.onera_set) {
            line(format!(
                "    a0 {} s_L {} k_vL {} lambda_L {} alpha_L {} sigma_L {}",
                o.lift_slope_per_rad, o.s_l, o.k_vl, o.lambda_l, o.alpha_l, o.sigma_l
            ));
            line(format!(
                "    sigma'_M {} sigma_M {} s_M {}",
                o.sigma_m_prime, o.sigma_m, o.s_m
            ));
            for (n, l) in [
                ("lift", &o.stall_lift),
                ("moment", &o.stall_moment),
                ("drag", &o.stall_drag),
            ] {
                line(format!(
                    "    stall {n:<6} a0 {} a2 {} r0 {} r2 {} e2 {}",
                    l.a0, l.a2, l.r0, l.r2, l.e2
                ));
            }
        }
        line(format!(
            "  polar: stall {} deg (width {} deg), lift drop {}, cd0 {}, cd growth {} /rad^2, cm0 {}, cm growth {} /rad^2",
            p.stall_angle_deg,
            p.stall_width_deg,
            p.lift_drop,
            p.cd0,
            p.cd_stall_growth_per_rad2,
            p.cm0,
            p.cm_stall_growth_per_rad2
        ));

        let i = &self.integration;
        line("integration".into());
        line(format!(
            "  RK4 dt {} s x {} = output every {} s ({} Hz)",
            i.dt_s, i.output_decimation, d.output_sample_period_s, d.output_rate_hz
        ));

        let g = &self.gust_generator;
        line("gust generator".into());
        line(format!(
            "  {} gust cycles per revolution, max {} rev/s -> {} Hz, convection delay {} s",
            g.frequency_ratio, g.max_speed_rev_per_s, d.max_gust_frequency_hz, g.convection_delay_s
        ));
        for c in &g.calibration {
            let f_lo = c.frequency_hz.first().copied().unwrap_or(f64::NAN);
            let f_hi = c.frequency_hz.last().copied().unwrap_or(f64::NAN);
            let a1_max = c.a1_deg.iter().copied().fold(0.0, f64::max);
            let a2_max = c.a2_deg.iter().copied().fold(0.0, f64::max);
            line(format!(
                "  at {} m/s: {} points {}..{} Hz, a1 up to {} deg, a2 up to {} deg",
                c.airspeed_mps,
                c.frequency_hz.len(),
                f_lo,
                f_hi,
                a1_max,
                a2_max
            ));
        }

        line("sensors".into());
        line(format!(
            "  {:<20} {:<14} {:>7} {:>8} {:>12} {:>10} {:>7} {:>9}",
            "channel", "kind", "station", "chord m", "full scale", "noise", "fs Hz", "filter Hz"
        ));
        for ch in &self.sensors.channel {
            line(format!(
                "  {:<20} {:<14} {:>7} {:>8} {:>12} {:>10} {:>7} {:>9}  [{}] scale {} offset {}",
                ch.name,
                ch.kind.as_str(),
                ch.station,
                ch.chord_offset_m,
                ch.full_scale,
                ch.noise_rms,
                ch.sample_rate_hz,
                ch.anti_alias_hz,
                ch.unit.as_str(),
                ch.scale,
                ch.offset
            ));
        }

        let tu = &self.tunnel;
        line("tunnel".into());
        line(format!(
            "  test section {} x {} m, {} m long; max {} m/s, tolerance {} m/s, turbulence {} %",
            tu.test_section_width_m,
            tu.test_section_height_m,
            tu.test_section_length_m,
            tu.max_airspeed_mps,
            tu.airspeed_tolerance_mps,
            tu.turbulence_intensity * 100.0
        ));

        let sf = &self.safety;
        line("safety".into());
        line(format!(
            "  tip accel <= {} m/s^2, root displacement <= {} m, RSC <= {} rev/s, flutter margin {}",
            sf.max_tip_accel_mps2,
            sf.max_root_displacement_m,
            sf.max_rsc_speed_rev_per_s,
            sf.flutter_margin
        ));
        line(format!(
            "  stale after {} periods, heartbeat timeout {} ms, drive ack timeout {} ms, {} overruns, min free disk {} bytes",
            sf.stale_sample_periods,
            sf.heartbeat_timeout_ms,
            sf.drive_ack_timeout_ms,
            sf.max_consecutive_overruns,
            sf.min_free_disk_bytes
        ));

        let rt = &self.realtime;
        line("realtime".into());
        let prio = if rt.sched_fifo_priority == 0 {
            "off".to_owned()
        } else {
            rt.sched_fifo_priority.to_string()
        };
        line(format!(
            "  loop {} Hz (period {} ns), SCHED_FIFO {prio}, lock memory {}, CPUs {:?}",
            rt.loop_rate_hz,
            d.loop_period_ns,
            on_off(rt.lock_memory),
            rt.cpu_affinity
        ));

        let tr = &self.truth;
        line("truth plant (virtual rig)".into());
        line(format!(
            "  GJ x {}, EI flap x {}, damping x {}, gust amplitude x {}, second bi-beam mode {}",
            tr.gj_scale,
            tr.ei_flap_scale,
            tr.damping_scale,
            tr.gust_amplitude_scale,
            on_off(tr.second_bibeam_mode)
        ));
        o
    }
}

fn on_off(b: bool) -> &'static str {
    if b { "on" } else { "off" }
}
