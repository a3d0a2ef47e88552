//! Every integration test of this crate, linked into one test binary (one link instead
//! of one per file; see ARCHITECTURE.md, "Rules that hold").

mod audio_cli;
mod bus_cli;
mod cli_rig;
mod output_pose_cli;
