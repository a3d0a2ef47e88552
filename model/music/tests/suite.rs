//! Every integration test of this crate, linked into one test binary (one link instead
//! of one per file; see ARCHITECTURE.md, "Rules that hold").

mod audio_decode;
mod beats_levels;
mod beats_loops;
mod beats_online;
mod features_external;
mod features_stream;
