//! One module per subcommand: each holds its clap `Args` and a `run` function.

pub mod beats;
pub mod bench;
pub mod bus;
pub mod data;
pub mod devices;
pub mod eval;
pub mod features;
pub mod pose;
pub mod retarget;
pub mod rig;
mod rig_arg;
pub mod sim_bus;
pub mod train;
pub mod train_retrieval;
