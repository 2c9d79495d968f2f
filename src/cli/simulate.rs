//! `gustrig simulate`: time-marches the model under a gust and writes every sensor channel at
//! 256 Hz (CSV), with the RMS of each channel over the final record.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, anyhow};
use clap::Args;
use gustrig_model::signal::rms;
use gustrig_model::{Flow, GustInput, Model, SpanDistribution};
use serde_json::json;

use crate::exit::{CmdResult, bad_input, model_error, runtime};
use crate::gust_spec;
use crate::rig_args::{RigArgs, check_range};

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    #[arg(long = "u-mps", value_name = "U")]
    pub u_mps: f64,
    #[arg(
        long = "theta0-deg",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub theta0_deg: f64,
    /// harmonic:f-hz=..,a1-deg=..,a2-deg=.. | sweep:f1-hz=..,f2-hz=..,period-s=..,amp-deg=.. |
    /// calibrated:f-hz=.. | none
    #[arg(long, value_name = "SPEC")]
    pub gust: String,
    /// Centre of a normal spanwise gust distribution (span fraction); uniform if absent.
    #[arg(long = "gust-center", requires = "gust_sigma")]
    pub gust_center: Option<f64>,
    #[arg(long = "gust-sigma")]
    pub gust_sigma: Option<f64>,
    #[arg(long = "duration-s", default_value_t = 14.0)]
    pub duration_s: f64,
    /// RMS window at the end of the run.
    #[arg(long = "record-s", default_value_t = 4.0)]
    pub record_s: f64,
    /// Switch off the flap–lag–torsion coupling (paper Fig. 12 comparison).
    #[arg(long = "linear-structure")]
    pub linear_structure: bool,
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub use gustrig_study::{CHANNELS, OUTPUT_RATE_HZ, channel_values};

pub fn run(a: SimulateArgs) -> CmdResult {
    let (cfg, mut p) = a.rig.load()?;
    let u = check_range("--u-mps", a.u_mps, 0.0, 200.0, "an airspeed in m/s")?;
    let th = check_range(
        "--theta0-deg",
        a.theta0_deg,
        -20.0,
        20.0,
        "a root pitch in degrees",
    )?;
    let dur = check_range(
        "--duration-s",
        a.duration_s,
        1.0 / OUTPUT_RATE_HZ,
        36_000.0,
        "a duration in s",
    )?;
    let rec = check_range(
        "--record-s",
        a.record_s,
        1.0 / OUTPUT_RATE_HZ,
        dur,
        "a record no longer than --duration-s",
    )?;
    if a.linear_structure {
        p.nonlinear_structure = false;
    }
    let signal = gust_spec::parse(&a.gust, &cfg.gust_calibration(), u).map_err(bad_input)?;
    let g = &cfg.gust_generator;
    gust_spec::check_frequencies(&signal, g.frequency_ratio * g.max_speed_rev_per_s, p.dt_s)
        .map_err(bad_input)?;
    let distribution = match (a.gust_center, a.gust_sigma) {
        (Some(c), Some(s)) => SpanDistribution::Normal {
            center: c,
            sigma: s,
        },
        _ => SpanDistribution::Uniform,
    };
    let gust = GustInput {
        signal,
        distribution,
        convection_delay_s: 0.0,
    };
    let flow = Flow {
        airspeed_mps: u,
        theta0_rad: th.to_radians(),
    };
    let decimation = (1.0 / (OUTPUT_RATE_HZ * p.dt_s)).round().max(1.0) as usize;
    let mut model = Model::new(p, flow, gust).map_err(model_error)?;
    let n_out = (dur * OUTPUT_RATE_HZ).round() as usize;
    let n_rec = ((rec * OUTPUT_RATE_HZ).round() as usize).min(n_out).max(1);
    let mut rows: Vec<(f64, [f64; CHANNELS.len()])> = Vec::with_capacity(n_out);
    for _ in 0..n_out {
        for _ in 0..decimation {
            model.step().map_err(model_error)?;
        }
        let o = model.outputs();
        rows.push((model.time_s(), channel_values(&o)));
    }
    if let Some(path) = &a.out {
        write_csv(path, &rows).map_err(runtime)?;
    }
    let tail = &rows[rows.len() - n_rec..];
    let mut rms_map = serde_json::Map::new();
    for (c, name) in CHANNELS.iter().enumerate() {
        let col: Vec<f64> = tail.iter().map(|r| r.1[c]).collect();
        let v = rms(&gustrig_model::signal::detrend_mean(&col));
        if !v.is_finite() {
            return Err(runtime(anyhow!("{name}: RMS is not finite")));
        }
        rms_map.insert((*name).to_string(), json!(v));
    }
    if a.json {
        println!(
            "{}",
            json!({ "airspeed_mps": u, "record_s": rec, "samples": rows.len(), "rms": rms_map })
        );
    } else {
        println!("RMS over the last {rec} s (about the record mean):");
        for (k, v) in &rms_map {
            println!("  {k:<26} {:.6e}", v.as_f64().unwrap_or(f64::NAN));
        }
        if let Some(path) = &a.out {
            println!("wrote {} samples to {}", rows.len(), path.display());
        }
    }
    Ok(())
}

fn write_csv(path: &std::path::Path, rows: &[(f64, [f64; CHANNELS.len()])]) -> anyhow::Result<()> {
    let f = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = std::io::BufWriter::new(f);
    write!(w, "time_s")?;
    for c in CHANNELS {
        write!(w, ",{c}")?;
    }
    writeln!(w)?;
    for (t, v) in rows {
        write!(w, "{t:.9}")?;
        for x in v {
            write!(w, ",{x:.9e}")?;
        }
        writeln!(w)?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
