//! Helpers for the end-to-end tests in `tests/tests/`: locating the `mathdance` binary
//! and the repository's bundled configs.
//!
//! The binary lives in another package, so `CARGO_BIN_EXE_mathdance` is not available
//! here; it is found next to the test executable instead (`target/<profile>/mathdance`),
//! which `cargo test --workspace` builds before running any test.

use std::path::PathBuf;
use std::process::Command;

/// The repository root (the workspace directory), for bundled configs and data.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// Path of the `mathdance` binary of the same build profile as this test.
///
/// Panics with an explanation when it has not been built (tests only).
pub fn mathdance_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>/mathdance
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("test executable sits in target/<profile>/deps");
    let bin = profile_dir.join(format!("mathdance{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: run the suite with `cargo test --workspace` so the binary is built",
        bin.display()
    );
    bin
}

/// A `mathdance` command run from the repository root, as the README runs it.
pub fn mathdance() -> Command {
    let mut cmd = Command::new(mathdance_bin());
    cmd.current_dir(repo_root());
    cmd
}

pub mod telemetry;
