//! The appliance unit (`configs/systemd/mathdance-live.service`): systemd accepts it, and
//! it runs the binary the way the README installs it.

use mathdance_e2e::{mathdance_bin, repo_root};
use std::process::Command;

const UNIT: &str = "configs/systemd/mathdance-live.service";

fn unit_text() -> String {
    std::fs::read_to_string(repo_root().join(UNIT)).expect("read the unit file")
}

/// `systemd-analyze verify` on the unit, with its ExecStart pointed at this build's binary
/// (verify checks that the command exists and is executable). Returns (success, output).
fn verify(text: &str) -> (bool, String) {
    let dir = tempfile::tempdir().expect("temp dir");
    let unit = dir.path().join("mathdance-live.service");
    let text = text.replace(
        "/usr/local/bin/mathdance",
        &mathdance_bin().display().to_string(),
    );
    std::fs::write(&unit, text).expect("write unit");
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(&unit)
        .output()
        .expect("systemd-analyze (package systemd, installed by .ci/setup) must run");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success() && text.trim().is_empty(), text)
}

#[test]
fn the_unit_file_verifies() {
    let (ok, out) = verify(&unit_text());
    assert!(ok, "systemd-analyze verify {UNIT}:\n{out}");
}

#[test]
fn a_broken_unit_is_caught_by_the_same_check() {
    let broken = unit_text().replace("KillSignal=SIGTERM", "KillSignal=SIGNOPE");
    let (ok, out) = verify(&broken);
    assert!(!ok, "a bad signal name must not verify:\n{out}");
}

#[test]
fn the_unit_restarts_on_failure_and_stops_through_the_soft_stop() {
    let text = unit_text();
    for line in [
        "Restart=on-failure",
        // SIGTERM is the signal mathdance eases the rig to rest on (driver::signals).
        "KillSignal=SIGTERM",
        "WantedBy=multi-user.target",
    ] {
        assert!(
            text.lines().any(|l| l.trim() == line),
            "{UNIT} lacks {line}"
        );
    }
    let exec = text
        .lines()
        .find(|l| l.starts_with("ExecStart="))
        .expect("an ExecStart line");
    assert!(exec.contains(" live ") && exec.contains("--ui"), "{exec}");
}
