//! Show control of the binary: `replay --osc` on the simulated bus, stopped by an OSC
//! e-stop once it dances; the access rules refused in one line.

use mathdance_e2e::mathdance;
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// An OSC string: the bytes, a NUL, padded to a multiple of 4.
fn osc_string(s: &str, out: &mut Vec<u8>) {
    out.extend_from_slice(s.as_bytes());
    out.push(0);
    while out.len() % 4 != 0 {
        out.push(0);
    }
}

/// An OSC message without arguments, encoded by hand (not by the crate under test).
fn osc_message(addr: &str) -> Vec<u8> {
    let mut m = Vec::new();
    osc_string(addr, &mut m);
    osc_string(",", &mut m);
    m
}

/// The string argument of a `/mathdance/state s` message, if `b` is one.
fn state_of(b: &[u8]) -> Option<String> {
    let addr = b"/mathdance/state\0\0\0\0,s\0\0";
    let rest = b.strip_prefix(&addr[..])?;
    let end = rest.iter().position(|&c| c == 0)?;
    Some(String::from_utf8_lossy(&rest[..end]).into_owned())
}

#[test]
fn an_osc_estop_stops_a_dancing_replay_with_torque_off_and_exit_3() {
    let dir = tempfile::tempdir().expect("tempdir");
    let states = UdpSocket::bind("127.0.0.1:0").expect("state receiver");
    states
        .set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let out_addr = states.local_addr().expect("addr");
    let mut child = mathdance()
        .args(["replay", "--bus", "sim", "--no-audio", "--no-preview"])
        .args(["--duration", "20", "--osc=127.0.0.1:0"])
        .arg(format!("--osc-out={out_addr}"))
        .arg("--out-dir")
        .arg(dir.path())
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("run mathdance");
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    // "OSC control on udp://127.0.0.1:PORT"
    let mut lines = Vec::new();
    let listen: SocketAddr = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("the OSC line on stderr");
        lines.push(line.clone());
        if let Some(a) = line.strip_prefix("OSC control on udp://") {
            break a.trim().parse().expect("an address");
        }
    };
    // Wait until the rig dances, then press E-STOP.
    let t0 = Instant::now();
    let mut buf = [0u8; 512];
    let mut seen = Vec::new();
    while !seen.iter().any(|s| s == "dancing") {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "never danced: {seen:?}"
        );
        if let Ok((n, _)) = states.recv_from(&mut buf) {
            if let Some(s) = state_of(&buf[..n]) {
                seen.push(s);
            }
        }
    }
    UdpSocket::bind("127.0.0.1:0")
        .expect("sender")
        .send_to(&osc_message("/mathdance/estop"), listen)
        .expect("send");
    let status = child.wait().expect("exit");
    reader.join().expect("reader");
    lines.extend(rx.try_iter());
    let text = lines.join("\n");
    assert_eq!(status.code(), Some(3), "{text}");
    assert!(text.contains("EMERGENCY STOP: torque off"), "{text}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("summary.json")).expect("summary.json"),
    )
    .expect("JSON");
    assert_eq!(summary["end_reason"], "estop", "{summary}");
    assert_eq!(summary["torque_off"], true, "{summary}");
    let ms = summary["estop_latency_ms"].as_f64().expect("latency");
    assert!(ms < 100.0, "{ms} ms");
    assert_eq!(summary["control"]["osc"]["applied"], 1, "{summary}");
    // The state went out last as "estop".
    let mut last = seen.last().cloned();
    while let Ok((n, _)) = states.recv_from(&mut buf) {
        if let Some(s) = state_of(&buf[..n]) {
            last = Some(s);
        }
    }
    assert_eq!(last.as_deref(), Some("estop"));
}

fn run_fail(args: &[&str]) -> (Option<i32>, String) {
    let o = mathdance().args(args).output().expect("run mathdance");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_non_loopback_osc_address_without_allowed_senders_is_refused_in_one_line() {
    for cmd in ["replay", "live"] {
        let (code, err) = run_fail(&[cmd, "--bus", "sim", "--osc=0.0.0.0:9000"]);
        assert_eq!(code, Some(1), "{cmd}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{cmd}: {err}");
        assert!(
            err.starts_with("mathdance: error: --osc 0.0.0.0:9000") && err.contains("--osc-allow"),
            "{cmd}: {err}"
        );
    }
    // --osc-out and --osc-allow need --osc: a usage error.
    let (code, _) = run_fail(&["replay", "--osc-out=127.0.0.1:9001"]);
    assert_eq!(code, Some(2));
}
