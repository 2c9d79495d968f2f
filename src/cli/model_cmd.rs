//! `modes`, `static` and `flutter`: the model's analyses from the command line. With `--json`
//! each prints one JSON object whose field names carry their units.

use clap::Args;
use gustrig_model::{Flow, GustInput, Model, flutter_sweep, natural_modes, static_equilibrium};
use serde_json::json;

use crate::exit::{CmdResult, model_error};
use crate::rig_args::{RigArgs, check_range};

#[derive(Debug, Args)]
pub struct ModesArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn modes(a: ModesArgs) -> CmdResult {
    let (_, p) = a.rig.load()?;
    let kr = p.root.kr_n_per_m;
    let modes = natural_modes(&p).map_err(model_error)?;
    if a.json {
        let list: Vec<_> = modes
            .iter()
            .map(|m| {
                json!({
                    "frequency_hz": m.frequency_hz,
                    "kind": m.kind.as_str(),
                    "energy_fraction_flap": m.energy_fractions[0],
                    "energy_fraction_lag": m.energy_fractions[1],
                    "energy_fraction_torsion": m.energy_fractions[2],
                })
            })
            .collect();
        println!("{}", json!({ "kr_n_per_m": kr, "modes": list }));
    } else {
        println!("natural frequencies, aerodynamics off, kr = {kr} N/m");
        println!(
            "{:>4}  {:>12}  {:<8}  flap/lag/torsion energy",
            "#", "freq_hz", "kind"
        );
        for (i, m) in modes.iter().enumerate() {
            println!(
                "{:>4}  {:>12.4}  {:<8}  {:.2}/{:.2}/{:.2}",
                i + 1,
                m.frequency_hz,
                m.kind.as_str(),
                m.energy_fractions[0],
                m.energy_fractions[1],
                m.energy_fractions[2]
            );
        }
    }
    Ok(())
}

#[derive(Debug, Args)]
pub struct StaticArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// Airspeed in m/s.
    #[arg(long = "u-mps", value_name = "U")]
    pub u_mps: f64,
    /// Root pitch angle in degrees.
    #[arg(
        long = "theta0-deg",
        value_name = "T",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub theta0_deg: f64,
    #[arg(long)]
    pub json: bool,
}

pub fn statics(a: StaticArgs) -> CmdResult {
    let (_, p) = a.rig.load()?;
    let u = check_range("--u-mps", a.u_mps, 0.0, 200.0, "an airspeed in m/s")?;
    let th = check_range(
        "--theta0-deg",
        a.theta0_deg,
        -20.0,
        20.0,
        "a root pitch in degrees",
    )?;
    let flow = Flow {
        airspeed_mps: u,
        theta0_rad: th.to_radians(),
    };
    let m = Model::new(p, flow, GustInput::none()).map_err(model_error)?;
    let sol = static_equilibrium(&m).map_err(model_error)?;
    let o = sol.outputs;
    if a.json {
        println!(
            "{}",
            json!({
                "root_displacement_m": o.root_displacement_m,
                "tip_twist_rad": o.tip_twist_rad,
                "tip_flap_m": o.tip_flap_m,
                "tip_lag_m": o.tip_lag_m,
                "newton_iterations": sol.newton_iterations,
                "used_time_marching": sol.used_time_marching,
            })
        );
    } else {
        println!("static equilibrium at U = {u} m/s, theta0 = {th} deg");
        println!("  root_displacement_m  {:.6e}", o.root_displacement_m);
        println!("  tip_twist_rad        {:.6e}", o.tip_twist_rad);
        println!("  tip_flap_m           {:.6e}", o.tip_flap_m);
        println!("  tip_lag_m            {:.6e}", o.tip_lag_m);
    }
    Ok(())
}

#[derive(Debug, Args)]
pub struct FlutterArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    #[arg(
        long = "theta0-deg",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub theta0_deg: f64,
    #[arg(long = "u-min-mps", default_value_t = 5.0)]
    pub u_min_mps: f64,
    #[arg(long = "u-max-mps", default_value_t = 89.3)]
    pub u_max_mps: f64,
    /// Speed step of the sweep before bisection.
    #[arg(long = "du-mps", default_value_t = 1.0)]
    pub du_mps: f64,
    /// Analyse the virtual rig's truth plant (the rig file's [truth] factors and modes)
    /// instead of the predictor's model: the flutter speed a clearance on the virtual rig
    /// should find.
    #[arg(long)]
    pub truth: bool,
    #[arg(long)]
    pub json: bool,
}

pub fn flutter(a: FlutterArgs) -> CmdResult {
    let (_, p) = if a.truth {
        a.rig.load_truth()?
    } else {
        a.rig.load()?
    };
    let th = check_range(
        "--theta0-deg",
        a.theta0_deg,
        -20.0,
        20.0,
        "a root pitch in degrees",
    )?;
    let lo = check_range("--u-min-mps", a.u_min_mps, 0.0, 200.0, "an airspeed in m/s")?;
    let hi = check_range(
        "--u-max-mps",
        a.u_max_mps,
        lo + 1e-6,
        200.0,
        "an airspeed above --u-min-mps",
    )?;
    let du = check_range("--du-mps", a.du_mps, 0.01, 50.0, "a speed step in m/s")?;
    let r = flutter_sweep(&p, th.to_radians(), lo, hi, du).map_err(model_error)?;
    if a.json {
        let sweep: Vec<_> = r
            .sweep
            .iter()
            .map(|pt| {
                json!({
                    "airspeed_mps": pt.airspeed_mps,
                    "roots": pt.roots.iter().map(|x| json!({
                        "frequency_hz": x.frequency_hz,
                        "damping_ratio": x.damping_ratio,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        println!(
            "{}",
            json!({
                "flutter_speed_mps": r.flutter_speed_mps,
                "flutter_frequency_hz": r.flutter_frequency_hz,
                "flutter_mode_kind": r.flutter_mode_kind.map(|k| k.as_str()),
                "flutter_mode_energy_fractions": r.flutter_mode_energy_fractions,
                "divergence_speed_mps": r.divergence_speed_mps,
                "first_instability": match (r.flutter_speed_mps, r.divergence_speed_mps) {
                    (Some(f), Some(d)) if d < f => Some("divergence"),
                    (Some(_), _) => Some("flutter"),
                    (None, Some(_)) => Some("divergence"),
                    (None, None) => None,
                },
                "sweep": sweep,
            })
        );
    } else {
        match (r.flutter_speed_mps, r.flutter_frequency_hz) {
            (Some(u), Some(f)) => {
                println!("flutter at U = {u:.2} m/s, f = {f:.2} Hz");
                if let Some(e) = r.flutter_mode_energy_fractions {
                    println!(
                        "  unstable mode energy: flap {:.2}, lag {:.2}, torsion {:.2}",
                        e[0], e[1], e[2]
                    );
                }
            }
            _ => println!("no flutter between {lo} and {hi} m/s"),
        }
        if let Some(d) = r.divergence_speed_mps {
            let first = match r.flutter_speed_mps {
                Some(u) if d < u => ", before flutter: the first instability",
                None => ": the first instability",
                _ => "",
            };
            println!("static divergence at U = {d:.2} m/s{first}");
        }
        if let Some(last) = r.sweep.last() {
            println!("tracked roots at U = {:.1} m/s:", last.airspeed_mps);
            for x in &last.roots {
                println!(
                    "  {:8.3} Hz  damping ratio {:+.4}",
                    x.frequency_hz, x.damping_ratio
                );
            }
        }
    }
    Ok(())
}
