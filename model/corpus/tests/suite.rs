//! Every integration test of this crate, linked into one test binary (one link instead
//! of one per file; see ARCHITECTURE.md, "Rules that hold").

mod accompany;
mod beats_synth;
mod dataset;
mod synth;
