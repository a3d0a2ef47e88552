//! SMPL skeleton, rotation maths, motion clips and SMPL → servo retargeting.
//!
//! This crate is the geometric half of mathdance: it knows the SMPL body (24 joints,
//! their parents and rest offsets), converts between the rotation representations
//! the model and the file formats use (6D, matrices, axis-angle, quaternions, Euler
//! angles, swing–twist), runs forward kinematics over whole clips, reads and writes
//! motion files (`.npy`, AMASS `.npz`, FineDance `.npy`, BVH), describes robot rigs
//! (TOML, URDF) and maps human motion onto a rig's servos within its limits.
//!
//! It never prints and never exits: every failure is a typed error carrying the file
//! and field it concerns, for the binary to show once.

pub mod balance;
pub mod body;
pub mod bvh;
pub mod collision;
pub mod dance_in;
pub mod error;
pub mod fk;
pub mod limits;
pub mod mapping;
pub mod motion;
pub mod motion_io;
pub mod rig;
pub mod rig_error;
pub mod rig_source;
mod rig_toml;
pub mod rotation;
pub mod safety;
pub mod skeleton;
pub mod stabilizer;
pub mod urdf;

pub use body::{Actuator, BodyLink, BodyModel, Capsule, Sole, Support};
pub use error::MotionError;
pub use fk::{forward_kinematics, forward_kinematics_motion, FkFrame};
pub use motion::{Motion, Pose, FPS, FRAME_DIMS};
pub use motion_io::{load_motion, read_npy, write_npy};
pub use rotation::EulerOrder;
pub use skeleton::{Joint, Skeleton, NUM_JOINTS};
