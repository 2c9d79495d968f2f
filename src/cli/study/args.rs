//! Command-line arguments of `gustrig study` and their conversion into a spec. Every
//! rejection names the flag and what it expects; defaults are the paper's conditions.

use std::path::PathBuf;

use anyhow::anyhow;
use clap::{Args, Subcommand};
use gustrig_config::{KR_RANGE_N_PER_M, RigConfig, SupportSelect};
use gustrig_model::ModelParams;

use crate::exit::{Failure, bad_input};
use crate::rig_args::{DampingArg, check_range};
use crate::simulate::OUTPUT_RATE_HZ;
use gustrig_study::record::{Shard, parse_shard};
use gustrig_study::spec::{
    Distribution, FlutterSweep, Harmonic, KrGrid, NormalShape, StaticSweep, Study, Sweep,
};

#[derive(Debug, Subcommand)]
pub enum StudyCommand {
    /// Natural frequencies vs root support stiffness, aerodynamics off (paper Fig. 4).
    FrequenciesVsKr {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        grid: KrGridArgs,
    },
    /// Static root displacement vs kr for several root pitch angles (paper Fig. 5).
    StaticVsKr {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        grid: KrGridArgs,
        /// Airspeed in m/s.
        #[arg(long = "u-mps", default_value_t = 18.5, allow_negative_numbers = true)]
        u_mps: f64,
        #[command(flatten)]
        theta0: Theta0List,
    },
    /// Flutter speed and frequency vs kr for several root pitch angles (paper Fig. 6).
    FlutterVsKr {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        grid: KrGridArgs,
        #[command(flatten)]
        theta0: Theta0List,
        #[arg(
            long = "u-min-mps",
            default_value_t = 5.0,
            allow_negative_numbers = true
        )]
        u_min_mps: f64,
        #[arg(
            long = "u-max-mps",
            default_value_t = 89.3,
            allow_negative_numbers = true
        )]
        u_max_mps: f64,
        /// Speed step of the sweep before bisection.
        #[arg(long = "du-mps", default_value_t = 1.0, allow_negative_numbers = true)]
        du_mps: f64,
    },
    /// RMS vs harmonic gust frequency per channel, amplitudes from the calibration
    /// (paper Figs. 8, 10, 13, 15, 17, 18).
    HarmonicFrf {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        harmonic: HarmonicArgs,
    },
    /// The harmonic response with the nonlinear and with a linear structure (paper Fig. 12).
    Nonlinearity {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        harmonic: HarmonicArgs,
    },
    /// The harmonic response for normal spanwise gusts centred along the span, against a
    /// uniform gust (paper Figs. 27-30).
    GustDistribution {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        harmonic: HarmonicArgs,
        /// Gust centres m (span fractions).
        #[arg(
            long = "gust-centers",
            value_delimiter = ',',
            num_args = 1..,
            default_values_t = [0.25, 0.5, 0.75],
            allow_negative_numbers = true
        )]
        gust_centers: Vec<f64>,
        /// Widths sigma (span fractions), one per centre or one for all. The paper's values
        /// keep the spanwise integral of the gust equal to the uniform one's.
        #[arg(
            long = "gust-sigmas",
            value_delimiter = ',',
            num_args = 1..,
            default_values_t = [0.09963, 0.10021, 0.09963],
            allow_negative_numbers = true
        )]
        gust_sigmas: Vec<f64>,
    },
    /// Time histories and PSDs of repeated frequency sweeps per support (paper Figs. 19-25).
    SweepPsd {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        sweep: SweepArgs,
    },
    /// RMS over one sweep period vs root support stiffness (paper Fig. 26).
    RmsVsKr {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        sweep: SweepArgs,
    },
    /// Join the output directories of `--shard` runs into the full study's outputs.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Rig description (TOML), e.g. rig-config/duke-hale.toml.
    #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
    pub rig: PathBuf,
    /// Structural damping model (default: the rig file's).
    #[arg(long, value_enum)]
    pub damping: Option<DampingArg>,
    /// Output directory (created if missing): CSV, PNG, SVG, summary.json, cases.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Run only shard I of N (cases with index % N == I, I from 0); a shard writes cases.json
    /// and summary.json, and `gustrig study merge` makes the figures from all shards.
    /// `auto`: the shard from the scheduler (SLURM_ARRAY_TASK_ID and _COUNT, or a Kubernetes
    /// Indexed Job's JOB_COMPLETION_INDEX with JOB_COMPLETIONS).
    #[arg(long, value_name = "I/N|auto", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Worker threads (default: one per core; with --emit, the CPUs each task asks for).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Write the campaign as scheduler jobs under --out instead of running it: a Slurm job
    /// array with a merge job afterok on it (`submit.sh`), or a Kubernetes Indexed Job.
    #[arg(long, value_enum, requires = "shards", conflicts_with = "shard")]
    pub emit: Option<EmitArg>,
    /// Array tasks the campaign is split into (with --emit).
    #[arg(long, value_name = "N", requires = "emit")]
    pub shards: Option<usize>,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Output directories of the shards (each with its cases.json).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Where the merged study's outputs go.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct KrGridArgs {
    /// Root support stiffnesses in N/m, comma-separated [default: the rig's supports plus
    /// --kr-points log-spaced between the softest and the stiffest].
    #[arg(
        long = "kr-list",
        value_name = "N_PER_M",
        value_delimiter = ',',
        num_args = 1..,
        allow_negative_numbers = true
    )]
    pub kr_list: Vec<f64>,
    /// Log-spaced stiffnesses added to the rig's supports when --kr-list is not given.
    #[arg(long = "kr-points", value_name = "N", default_value_t = 12)]
    pub kr_points: usize,
}

#[derive(Debug, Args)]
pub struct Theta0List {
    /// Root pitch angles in degrees, comma-separated.
    #[arg(
        long = "theta0-list-deg",
        value_name = "DEG",
        value_delimiter = ',',
        num_args = 1..,
        default_values_t = [0.0, 1.0, 2.0],
        allow_negative_numbers = true
    )]
    pub theta0_list_deg: Vec<f64>,
}

#[derive(Debug, Args)]
pub struct HarmonicArgs {
    /// Root support stiffness in N/m (overrides --support).
    #[arg(
        long = "kr",
        value_name = "N_PER_M",
        conflicts_with = "support",
        allow_negative_numbers = true
    )]
    pub kr_n_per_m: Option<f64>,
    /// Named support from the rig file (default: the rig's default support).
    #[arg(long, value_name = "NAME")]
    pub support: Option<String>,
    /// Airspeed in m/s.
    #[arg(long = "u-mps", default_value_t = 18.5, allow_negative_numbers = true)]
    pub u_mps: f64,
    /// Root pitch angle in degrees.
    #[arg(
        long = "theta0-deg",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub theta0_deg: f64,
    /// Number of gust frequencies, evenly spaced from --f-min-hz to --f-max-hz.
    #[arg(long = "frequencies", value_name = "N", default_value_t = 40)]
    pub frequencies: usize,
    #[arg(
        long = "f-min-hz",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub f_min_hz: f64,
    #[arg(
        long = "f-max-hz",
        default_value_t = 40.0,
        allow_negative_numbers = true
    )]
    pub f_max_hz: f64,
    /// Explicit gust frequencies in Hz, comma-separated (instead of the even grid).
    #[arg(
        long = "frequency-list-hz",
        value_name = "HZ",
        value_delimiter = ',',
        num_args = 1..,
        allow_negative_numbers = true,
        conflicts_with_all = ["frequencies", "f_min_hz", "f_max_hz"]
    )]
    pub frequency_list_hz: Vec<f64>,
    /// Time marched before the record (the paper: steady state after about 10 s).
    #[arg(
        long = "settle-s",
        default_value_t = 10.0,
        allow_negative_numbers = true
    )]
    pub settle_s: f64,
    /// Record length for the RMS (the paper: 1024 samples at 256 Hz).
    #[arg(
        long = "record-s",
        default_value_t = 4.0,
        allow_negative_numbers = true
    )]
    pub record_s: f64,
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Root support stiffnesses in N/m, comma-separated [default: sweep-psd the rig's
    /// softest and stiffest supports, rms-vs-kr all of them].
    #[arg(
        long = "kr-list",
        value_name = "N_PER_M",
        value_delimiter = ',',
        num_args = 1..,
        allow_negative_numbers = true
    )]
    pub kr_list: Vec<f64>,
    /// Airspeed in m/s (the paper's sweep tests: 25).
    #[arg(long = "u-mps", default_value_t = 25.0, allow_negative_numbers = true)]
    pub u_mps: f64,
    #[arg(
        long = "theta0-deg",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub theta0_deg: f64,
    #[arg(long = "f1-hz", default_value_t = 0.0, allow_negative_numbers = true)]
    pub f1_hz: f64,
    #[arg(long = "f2-hz", default_value_t = 40.0, allow_negative_numbers = true)]
    pub f2_hz: f64,
    /// Sweep period; the envelope is fitted to the calibration at --u-mps.
    #[arg(
        long = "period-s",
        default_value_t = 4.0,
        allow_negative_numbers = true
    )]
    pub period_s: f64,
    /// Sweep periods marched before recording.
    #[arg(long = "settle-periods", default_value_t = 2)]
    pub settle_periods: usize,
    /// Sweep periods recorded and averaged (the paper: 10).
    #[arg(long = "record-periods", default_value_t = 10)]
    pub record_periods: usize,
}

fn airspeed(flag: &str, v: f64) -> Result<f64, Failure> {
    check_range(flag, v, 0.0, 200.0, "an airspeed in m/s")
}

fn pitch(flag: &str, v: f64) -> Result<f64, Failure> {
    check_range(flag, v, -20.0, 20.0, "a root pitch in degrees")
}

fn kr_values(flag: &str, v: &[f64]) -> Result<Vec<f64>, Failure> {
    let (lo, hi) = KR_RANGE_N_PER_M;
    v.iter()
        .map(|&k| check_range(flag, k, lo, hi, "stiffnesses in N/m"))
        .collect()
}

fn support_kr(cfg: &RigConfig) -> Vec<f64> {
    let mut v: Vec<f64> = cfg.root.support.iter().map(|s| s.kr_n_per_m).collect();
    v.sort_by(f64::total_cmp);
    v
}

fn sorted_unique(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs());
    v
}

/// Even grid, both ends included.
fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    // Weighted ends rather than lo + i * step: decimal grids land on their decimal values
    // (0.5, not 0.49999999999999994) and the last point is exactly hi.
    let m = (n - 1) as f64;
    (0..n)
        .map(|i| (lo * (m - i as f64) + hi * i as f64) / m)
        .collect()
}

impl KrGridArgs {
    pub fn resolve(&self, cfg: &RigConfig) -> Result<Vec<f64>, Failure> {
        if !self.kr_list.is_empty() {
            return Ok(sorted_unique(kr_values("--kr-list", &self.kr_list)?));
        }
        if self.kr_points > 1000 {
            return Err(bad_input(anyhow!(
                "--kr-points {}: expected at most 1000 points",
                self.kr_points
            )));
        }
        let table = support_kr(cfg);
        let (Some(&lo), Some(&hi)) = (table.first(), table.last()) else {
            return Err(bad_input(anyhow!(
                "--rig: the rig has no [[root.support]] entries to build a kr grid from; give --kr-list"
            )));
        };
        // Grid points on top of a table support are dropped, so that the supports keep their
        // exact table values (exp(ln(kr)) is not kr to the last bit).
        let grid: Vec<f64> = if self.kr_points == 0 {
            vec![]
        } else {
            linspace(lo.ln(), hi.ln(), self.kr_points)
                .into_iter()
                .map(f64::exp)
                .filter(|g| table.iter().all(|t| (g - t).abs() > 1e-6 * t))
                .collect()
        };
        Ok(sorted_unique(table.into_iter().chain(grid).collect()))
    }
}

impl Theta0List {
    fn resolve(&self) -> Result<Vec<f64>, Failure> {
        let v: Vec<f64> = self
            .theta0_list_deg
            .iter()
            .map(|&t| pitch("--theta0-list-deg", t))
            .collect::<Result<_, _>>()?;
        Ok(sorted_unique(v))
    }
}

impl HarmonicArgs {
    /// The spec part; also returns which support the base parameters must be built for.
    pub fn resolve(&self, cfg: &RigConfig) -> Result<(Harmonic, SupportSelect), Failure> {
        let select = match (self.kr_n_per_m, &self.support) {
            (Some(kr), _) => {
                let (lo, hi) = KR_RANGE_N_PER_M;
                SupportSelect::Kr(check_range("--kr", kr, lo, hi, "a stiffness in N/m")?)
            }
            (None, Some(name)) => SupportSelect::Named(name.clone()),
            (None, None) => SupportSelect::Default,
        };
        let support = cfg.support(&select).map_err(bad_input)?;
        let frequencies_hz = if self.frequency_list_hz.is_empty() {
            if self.frequencies == 0 || self.frequencies > 10_000 {
                return Err(bad_input(anyhow!(
                    "--frequencies {}: expected a count in [1, 10000]",
                    self.frequencies
                )));
            }
            let lo = check_range(
                "--f-min-hz",
                self.f_min_hz,
                1e-3,
                100.0,
                "a gust frequency in Hz",
            )?;
            let hi = check_range(
                "--f-max-hz",
                self.f_max_hz,
                lo,
                100.0,
                "a gust frequency in Hz, not below --f-min-hz",
            )?;
            linspace(lo, hi, self.frequencies)
        } else {
            let v: Vec<f64> = self
                .frequency_list_hz
                .iter()
                .map(|&f| {
                    check_range(
                        "--frequency-list-hz",
                        f,
                        1e-3,
                        100.0,
                        "gust frequencies in Hz",
                    )
                })
                .collect::<Result<_, _>>()?;
            sorted_unique(v)
        };
        let settle_s = check_range(
            "--settle-s",
            self.settle_s,
            0.0,
            3600.0,
            "a settling time in s",
        )?;
        let record_s = check_range(
            "--record-s",
            self.record_s,
            2.0 / OUTPUT_RATE_HZ,
            3600.0,
            "a record length in s (at least two samples)",
        )?;
        Ok((
            Harmonic {
                support: support
                    .name()
                    .map_or_else(|| format!("kr={}", support.kr_n_per_m()), str::to_string),
                kr_n_per_m: support.kr_n_per_m(),
                airspeed_mps: airspeed("--u-mps", self.u_mps)?,
                theta0_deg: pitch("--theta0-deg", self.theta0_deg)?,
                frequencies_hz,
                settle_s,
                record_s,
            },
            select,
        ))
    }
}

impl SweepArgs {
    fn resolve(&self, cfg: &RigConfig, default_kr: Vec<f64>) -> Result<Sweep, Failure> {
        let kr_n_per_m = if self.kr_list.is_empty() {
            default_kr
        } else {
            sorted_unique(kr_values("--kr-list", &self.kr_list)?)
        };
        if kr_n_per_m.is_empty() {
            return Err(bad_input(anyhow!(
                "--rig: the rig has no [[root.support]] entries; give --kr-list"
            )));
        }
        let u = airspeed("--u-mps", self.u_mps)?;
        let f1 = check_range(
            "--f1-hz",
            self.f1_hz,
            0.0,
            100.0,
            "a sweep start frequency in Hz",
        )?;
        let f2 = check_range(
            "--f2-hz",
            self.f2_hz,
            0.0,
            100.0,
            "a sweep end frequency in Hz",
        )?;
        let period_s = check_range(
            "--period-s",
            self.period_s,
            8.0 / OUTPUT_RATE_HZ,
            600.0,
            "a sweep period in s",
        )?;
        if self.record_periods == 0 || self.record_periods > 1000 {
            return Err(bad_input(anyhow!(
                "--record-periods {}: expected a count in [1, 1000]",
                self.record_periods
            )));
        }
        if self.settle_periods > 1000 {
            return Err(bad_input(anyhow!(
                "--settle-periods {}: expected a count in [0, 1000]",
                self.settle_periods
            )));
        }
        Ok(Sweep {
            kr_n_per_m,
            airspeed_mps: u,
            theta0_deg: pitch("--theta0-deg", self.theta0_deg)?,
            f1_hz: f1,
            f2_hz: f2,
            period_s,
            envelope_rad: cfg
                .gust_calibration()
                .sweep_envelope_rad(u, f1, f2, period_s),
            settle_periods: self.settle_periods,
            record_periods: self.record_periods,
        })
    }
}

/// The rig, output and shard arguments of a study command (`None` for `merge`).
pub fn run_args(c: &StudyCommand) -> Option<&RunArgs> {
    match c {
        StudyCommand::FrequenciesVsKr { run, .. }
        | StudyCommand::StaticVsKr { run, .. }
        | StudyCommand::FlutterVsKr { run, .. }
        | StudyCommand::HarmonicFrf { run, .. }
        | StudyCommand::Nonlinearity { run, .. }
        | StudyCommand::GustDistribution { run, .. }
        | StudyCommand::SweepPsd { run, .. }
        | StudyCommand::RmsVsKr { run, .. } => Some(run),
        StudyCommand::Merge(_) => None,
    }
}

/// The study a command describes, and the support its base parameters are built for.
pub fn study(
    c: &StudyCommand,
    cfg: &RigConfig,
    base: &ModelParams,
) -> Result<(Study, SupportSelect), Failure> {
    let default = SupportSelect::Default;
    Ok(match c {
        StudyCommand::FrequenciesVsKr { grid, .. } => (
            Study::FrequenciesVsKr(KrGrid {
                kr_n_per_m: grid.resolve(cfg)?,
            }),
            default,
        ),
        StudyCommand::StaticVsKr {
            grid,
            u_mps,
            theta0,
            ..
        } => (
            Study::StaticVsKr(StaticSweep {
                airspeed_mps: airspeed("--u-mps", *u_mps)?,
                theta0_deg: theta0.resolve()?,
                kr_n_per_m: grid.resolve(cfg)?,
            }),
            default,
        ),
        StudyCommand::FlutterVsKr {
            grid,
            theta0,
            u_min_mps,
            u_max_mps,
            du_mps,
            ..
        } => {
            let lo = airspeed("--u-min-mps", *u_min_mps)?;
            let hi = check_range(
                "--u-max-mps",
                *u_max_mps,
                lo + 1e-6,
                200.0,
                "an airspeed in m/s above --u-min-mps",
            )?;
            (
                Study::FlutterVsKr(FlutterSweep {
                    theta0_deg: theta0.resolve()?,
                    kr_n_per_m: grid.resolve(cfg)?,
                    u_min_mps: lo,
                    u_max_mps: hi,
                    du_mps: check_range("--du-mps", *du_mps, 0.01, 50.0, "a speed step in m/s")?,
                }),
                default,
            )
        }
        StudyCommand::HarmonicFrf { harmonic, .. } => {
            let (h, sel) = harmonic.resolve(cfg)?;
            (Study::HarmonicFrf(h), sel)
        }
        StudyCommand::Nonlinearity { harmonic, .. } => {
            let (h, sel) = harmonic.resolve(cfg)?;
            (Study::Nonlinearity(h), sel)
        }
        StudyCommand::GustDistribution {
            harmonic,
            gust_centers,
            gust_sigmas,
            ..
        } => {
            let (h, sel) = harmonic.resolve(cfg)?;
            let sigma_for = |i: usize| match gust_sigmas.len() {
                1 => Ok(gust_sigmas[0]),
                n if n == gust_centers.len() => Ok(gust_sigmas[i]),
                n => Err(bad_input(anyhow!(
                    "--gust-sigmas: {n} values for {} --gust-centers; expected one per centre or one for all",
                    gust_centers.len()
                ))),
            };
            let shapes = gust_centers
                .iter()
                .enumerate()
                .map(|(i, &c)| {
                    Ok(NormalShape {
                        center: check_range("--gust-centers", c, 0.0, 1.0, "span fractions")?,
                        sigma: check_range(
                            "--gust-sigmas",
                            sigma_for(i)?,
                            1e-3,
                            10.0,
                            "span fractions",
                        )?,
                    })
                })
                .collect::<Result<Vec<_>, Failure>>()?;
            (
                Study::GustDistribution(Distribution {
                    harmonic: h,
                    shapes,
                    strips: base.aero.strips,
                }),
                sel,
            )
        }
        StudyCommand::SweepPsd { sweep, .. } => {
            let table = support_kr(cfg);
            let ends: Vec<f64> = table
                .first()
                .into_iter()
                .chain(table.last())
                .copied()
                .collect();
            (
                Study::SweepPsd(sweep.resolve(cfg, sorted_unique(ends))?),
                default,
            )
        }
        StudyCommand::RmsVsKr { sweep, .. } => (
            Study::RmsVsKr(sweep.resolve(cfg, support_kr(cfg))?),
            default,
        ),
        StudyCommand::Merge(_) => {
            return Err(bad_input(anyhow!("study merge has no study of its own")));
        }
    })
}

/// `--emit`'s values (the engine's `Emit` knows no command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EmitArg {
    Slurm,
    K8s,
}

impl From<EmitArg> for gustrig_study::emit::Emit {
    fn from(e: EmitArg) -> Self {
        match e {
            EmitArg::Slurm => Self::Slurm,
            EmitArg::K8s => Self::K8s,
        }
    }
}
