//! Every integration test of this crate, linked into one test binary (one link instead
//! of one per file; see ARCHITECTURE.md, "Rules that hold").

mod audio_playback;
mod bus_physics;
mod bus_pty;
mod bus_pwm;
mod bus_sim;
mod output_common;
mod output_control;
mod output_limits;
mod output_loop;
mod output_simbus;
mod show_balance;
