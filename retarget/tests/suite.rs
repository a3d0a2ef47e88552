//! Every integration test of this crate, linked into one test binary (one link instead
//! of one per file; see ARCHITECTURE.md, "Rules that hold").

mod body_safety;
mod bvh_import;
mod bvh_parse;
mod bvh_retarget;
mod bvh_roundtrip;
mod bvh_support;
mod motion_io;
mod motion_io_fuzz;
mod retarget_bvh;
mod retarget_mapping;
mod rig_body;
mod rig_config;
mod rig_imu;
mod rig_limits_props;
mod rotation_props;
