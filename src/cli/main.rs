//! `gustrig`: the one binary. Subcommands wire the libraries together; all error
//! classification into exit codes happens here.

mod bench;
mod calibrate;
mod campaign_table;
mod can_cmd;
mod clearance_cmd;
mod config_cmd;
mod exit;
mod foxglove_live;
mod gust_spec;
mod mcap_cmd;
mod model_cmd;
mod monitor;
mod outputs;
mod plan_cmd;
mod progress;
mod recover;
mod replay;
mod report;
mod report_curve;
mod rig_args;
mod run;
mod shell_cmd;
mod signals;
mod sim_rig;
mod simulate;
mod study;

use clap::{Parser, Subcommand};

/// Real-time gust-rig controller and aeroelastic predictor for the flexibly suspended HALE wing.
/// Every command's exit status, in `gustrig --help`.
const EXIT_CODES: &str = "Exit status: 0 done (a completed plan, re-armed trips listed); 1 runtime \
failure (I/O, a dead bus); 2 bad input (config, plan, session file or argument, named in the \
message); 3 interlock (the run tripped and ended) or a partial result.";

#[derive(Debug, Parser)]
#[command(
    name = "gustrig",
    version,
    about,
    long_about = None,
    propagate_version = true,
    after_help = EXIT_CODES
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// Validate and inspect rig configuration files.
    Config {
        #[command(subcommand)]
        command: config_cmd::ConfigCommand,
    },
    /// Natural frequencies of the wing on its support (aerodynamics off).
    Modes(model_cmd::ModesArgs),
    /// Nonlinear static aeroelastic equilibrium at an airspeed and root pitch.
    Static(model_cmd::StaticArgs),
    /// Flutter speed and frequency by a speed sweep with root tracking.
    Flutter(model_cmd::FlutterArgs),
    /// Time-march the model under a gust and write sensor histories at 256 Hz.
    Simulate(simulate::SimulateArgs),
    /// CAN logs: decode candump files, record from an interface.
    Can {
        #[command(subcommand)]
        command: can_cmd::CanCommand,
    },
    /// Test plans: check one against a rig before running it.
    Plan {
        #[command(subcommand)]
        command: plan_cmd::PlanCommand,
    },
    /// Run a test plan against a backend (default: the in-process virtual rig), logging to MCAP.
    Run(run::RunArgs),
    /// The virtual rig as its own real-time process on the iceoryx2 bus.
    SimRig(sim_rig::SimRigArgs),
    /// Live view of a real-clock run (another process), with pause, resume and abort.
    Monitor(monitor::MonitorArgs),
    /// Inspect session logs.
    Mcap {
        #[command(subcommand)]
        command: mcap_cmd::McapCommand,
    },
    /// Theory-vs-test figures and tables of a session (PNG, SVG, CSV, index.html).
    Report(report::ReportArgs),
    /// Re-run a logged session through the control step and predictor (bit-exact with --verify).
    Replay(replay::ReplayArgs),
    /// Salvage a session whose writer died into a finished MCAP.
    Recover(recover::RecoverArgs),
    /// Fit the rig's inputs to sessions (the gust generator's calibration).
    Calibrate {
        #[command(subcommand)]
        command: calibrate::CalibrateCommand,
    },
    /// The paper's computations with the model alone, in parallel, optionally sharded
    /// (CSV, PNG, SVG, summary.json).
    Study {
        #[command(subcommand)]
        command: study::StudyCommand,
    },
    /// Flutter clearance from a session's sweep steps: modes, flutter margin, predicted
    /// flutter speed with its lower bound, damping trend and the model's flutter speed.
    Clearance(clearance_cmd::ClearanceArgs),
    /// Performance benchmarks.
    Bench {
        #[command(subcommand)]
        command: bench::BenchCommand,
    },
    /// Shell completions on stdout (bash, zsh, fish, elvish, powershell).
    Completions(shell_cmd::CompletionsArgs),
    /// Man pages: gustrig.1 and one per subcommand.
    Man(shell_cmd::ManArgs),
}

/// A closed pipe (`gustrig mcap info FILE | head`) ends the process quietly, as it does for
/// every Unix filter, instead of making the next print panic on EPIPE.
#[cfg(unix)]
#[allow(unsafe_code)]
fn quiet_on_closed_pipe() {
    // SAFETY: restoring the default disposition of SIGPIPE, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn quiet_on_closed_pipe() {}

fn main() {
    quiet_on_closed_pipe();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // clap prints help/version to stdout with exit 0 and usage errors with exit 2.
            e.exit();
        }
    };
    gustrig_rig::can::ipc_bus::quiet_ipc_logs();
    let result = match cli.command {
        Command::Config { command } => config_cmd::run(command),
        Command::Modes(a) => model_cmd::modes(a),
        Command::Static(a) => model_cmd::statics(a),
        Command::Flutter(a) => model_cmd::flutter(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Study { command } => study::run(command),
        Command::Bench { command } => bench::run(command),
        Command::Can { command } => can_cmd::run(command),
        Command::Plan { command } => plan_cmd::run(command),
        Command::Run(a) => run::run(a),
        Command::Mcap { command } => mcap_cmd::run(command),
        Command::SimRig(a) => sim_rig::run(a),
        Command::Monitor(a) => monitor::run(a),
        Command::Report(a) => report::run(a),
        Command::Recover(a) => recover::run(a),
        Command::Calibrate { command } => calibrate::run(command),
        Command::Replay(a) => replay::run(a),
        Command::Clearance(a) => clearance_cmd::run(a),
        Command::Completions(a) => shell_cmd::completions(a),
        Command::Man(a) => shell_cmd::man(a),
    };
    if let Err(f) = result {
        std::process::exit(f.report());
    }
}
