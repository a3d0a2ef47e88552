//! One module per subcommand: each holds its clap `Args` and a `run` function.

pub mod beats;
pub mod bench;
pub mod bus;
mod control_arg;
pub mod data;
pub mod devices;
pub mod eval;
pub mod features;
pub mod generate;
pub mod live;
mod model_arg;
pub mod pose;
pub mod quantize;
pub mod replay;
pub mod retarget;
pub mod rig;
mod rig_arg;
mod safety_report;
pub mod sim_bus;
pub mod train;

/// Exit code: the run ended early (a servo, bus or generation fault).
pub const EXIT_FAULT: u8 = 3;
/// Exit code: interrupted by Ctrl-C / SIGTERM (the shell convention, 128 + SIGINT).
pub const EXIT_INTERRUPTED: u8 = 130;

/// An error that asks for a specific exit code (others exit with 1).
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct Exit {
    /// The process exit code.
    pub code: u8,
    /// The one-line message.
    pub message: String,
}

impl Exit {
    /// An error exiting with `code`.
    pub fn new(code: u8, message: String) -> Self {
        Self { code, message }
    }
}
pub mod train_retrieval;
