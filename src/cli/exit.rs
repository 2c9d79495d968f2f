//! Exit codes: 0 success, 1 runtime failure, 2 bad input (arguments, config, files),
//! 3 an interlock or partial result. Errors print as one line plus their causes.

use std::fmt;

#[derive(Debug)]
pub enum Failure {
    BadInput(anyhow::Error),
    Runtime(anyhow::Error),
    /// An interlock stopped the plan (or a pre-arm check refused it): exit 3.
    Interlock(anyhow::Error),
}

impl Failure {
    pub fn report(&self) -> i32 {
        let (code, e) = match self {
            Failure::BadInput(e) => (2, e),
            Failure::Runtime(e) => (1, e),
            Failure::Interlock(e) => (3, e),
        };
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        code
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::BadInput(e) | Failure::Runtime(e) | Failure::Interlock(e) => write!(f, "{e}"),
        }
    }
}

pub type CmdResult = Result<(), Failure>;

/// Marks an error as the user's input being wrong (exit 2).
pub fn bad_input<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::BadInput(e.into())
}

/// Marks an error as a failure while running (exit 1).
pub fn runtime<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::Runtime(e.into())
}

/// Model errors split by cause: bad parameters are input errors, divergence is a runtime one.
pub fn model_error(e: gustrig_model::ModelError) -> Failure {
    use gustrig_model::ModelError as M;
    match e {
        M::Parameter { .. } | M::UnstableTimeStep { .. } | M::Gust(_) | M::SingularMass => {
            bad_input(e)
        }
        M::Diverged { .. } | M::NoEquilibrium { .. } => runtime(e),
    }
}
