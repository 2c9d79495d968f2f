//! Arguments shared by every model subcommand: which rig file and which support setting.

use std::path::PathBuf;

use anyhow::anyhow;
use clap::{Args, ValueEnum};
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_model::{DampingModel, ModelParams};

use crate::exit::{Failure, bad_input};

/// The rig file, relative to the checkout, that commands use without `--rig`.
pub const DEFAULT_RIG: &str = "rig-config/duke-hale.toml";

/// The rig file a command uses without `--rig`: `$GUSTRIG_RIG`, else [`DEFAULT_RIG`] under the
/// current directory (a checkout), else the one installed with the program
/// (`../share/gustrig/` or beside it). When none exists, the current directory's path, so
/// the load error names the file that was looked for.
pub fn default_rig() -> PathBuf {
    if let Some(p) = std::env::var_os("GUSTRIG_RIG").filter(|v| !v.is_empty()) {
        return PathBuf::from(p);
    }
    let local = PathBuf::from(DEFAULT_RIG);
    if local.is_file() {
        return local;
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(PathBuf::from))
    {
        for c in [
            dir.join("../share/gustrig").join(DEFAULT_RIG),
            dir.join(DEFAULT_RIG),
        ] {
            if c.is_file() {
                return c;
            }
        }
    }
    local
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum DampingArg {
    Paper,
    Coupled,
}

#[derive(Debug, Args)]
pub struct RigArgs {
    /// Rig description (TOML). Without it: $GUSTRIG_RIG, else rig-config/duke-hale.toml in
    /// the current directory, else the one installed with the program.
    #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
    pub rig: PathBuf,
    /// Root support stiffness in N/m (overrides --support).
    #[arg(
        long = "kr",
        value_name = "N_PER_M",
        conflicts_with = "support",
        allow_negative_numbers = true
    )]
    pub kr_n_per_m: Option<f64>,
    /// Named support setting from the rig file (e.g. l-9.7cm).
    #[arg(long, value_name = "NAME")]
    pub support: Option<String>,
    /// Structural damping model (default: the rig file's).
    #[arg(long, value_enum)]
    pub damping: Option<DampingArg>,
}

impl RigArgs {
    pub fn load(&self) -> Result<(RigConfig, ModelParams), Failure> {
        self.load_as(false)
    }

    /// The virtual rig's truth plant at the selected support (`[truth]` applied).
    pub fn load_truth(&self) -> Result<(RigConfig, ModelParams), Failure> {
        self.load_as(true)
    }

    fn load_as(&self, truth: bool) -> Result<(RigConfig, ModelParams), Failure> {
        let cfg = RigConfig::load(&self.rig).map_err(bad_input)?;
        let sel = match (&self.kr_n_per_m, &self.support) {
            (Some(kr), _) => {
                if !(kr.is_finite() && *kr > 0.0) {
                    return Err(bad_input(anyhow!(
                        "--kr {kr}: expected a positive stiffness in N/m"
                    )));
                }
                SupportSelect::Kr(*kr)
            }
            (None, Some(name)) => SupportSelect::Named(name.clone()),
            (None, None) => SupportSelect::Default,
        };
        let mut p = if truth {
            cfg.truth_params(&sel)
        } else {
            cfg.model_params(&sel)
        }
        .map_err(bad_input)?;
        apply_damping(&mut p, self.damping);
        Ok((cfg, p))
    }
}

/// `--damping` overrides the rig file's structural damping model.
pub fn apply_damping(p: &mut ModelParams, d: Option<DampingArg>) {
    if let Some(d) = d {
        p.damping = match d {
            DampingArg::Paper => DampingModel::Paper,
            DampingArg::Coupled => DampingModel::Coupled,
        };
    }
}

/// Rejects NaN/inf/out-of-range CLI numbers with the flag's name.
pub fn check_range(flag: &str, v: f64, lo: f64, hi: f64, what: &str) -> Result<f64, Failure> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(bad_input(anyhow!(
            "{flag} {v}: expected {what} in [{lo}, {hi}]"
        )))
    }
}
