//! Every integration test of this crate, linked into one test binary (one link instead
//! of one per file; see ARCHITECTURE.md, "Rules that hold").

mod appliance;
mod control_page;
mod corpus_to_tokenizer;
mod generate;
mod live;
mod physics;
mod quick_start;
mod real_mocap;
mod replay;
mod show_control;
