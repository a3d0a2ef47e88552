//! The library half of the `mathdance` binary: audio sources and playback, clocks, servo buses (protocols, the
//! simulated rig), the real-time output loop and signal handling, so they can be tested
//! and benchmarked on their own.
//! The command line (`main.rs`, `commands/`) wires them together.

pub mod audio;
pub mod beatlock;
pub mod bus;
pub mod clock;
pub mod live;
pub mod output;
pub mod preview;
pub mod show;
pub mod signals;
pub mod status;
