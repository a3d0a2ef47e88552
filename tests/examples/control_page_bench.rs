//! Bench of the control page (not a test: it measures, it asserts nothing):
//!
//! 1. E-stop latency, click → torque-off write on the bus, over `RUNS` (default 20)
//!    paced `replay --ui` shows on the simulated bus: the page's click is a real
//!    WebDriver click on E-STOP in headless Chromium; the figure is the click's transit
//!    to the server (page wall clock → server wall clock, same machine) plus the output
//!    loop's request → end of the torque-off write (`summary.json`). Also: click → the
//!    page seeing torque off, and the page's update rate before the click.
//! 2. CPU cost of `--ui`: process CPU time (user + sys, bash `time`) of the same paced
//!    20 s replay without `--ui`, with `--ui` and no page, and with a page connected.
//! 3. Screenshots of the page, desktop (1280 × 860) and phone-sized (390 × 844), into
//!    `docs/control-page.png` and `docs/control-page-phone.png`.
//!
//! Run: `docs/bench/control-page.sh` (builds, then `cargo run --release -p mathdance-e2e
//! --example control_page_bench`). Environment: `RUNS`, `SKIP_CPU=1`, `SKIP_SHOTS=1`.

use mathdance_e2e::browser::{summary, Chrome, Show};
use mathdance_e2e::{mathdance_bin, repo_root};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((s.len() as f64 - 1.0) * q).round() as usize;
    s[k.min(s.len() - 1)]
}

fn describe(name: &str, v: &[f64]) {
    println!(
        "{name}: n {}  median {:.2}  p99 {:.2}  max {:.2}  min {:.2}",
        v.len(),
        quantile(v, 0.5),
        quantile(v, 0.99),
        quantile(v, 1.0),
        quantile(v, 0.0)
    );
}

async fn estop_runs(c: &Chrome, runs: usize, shots: bool) {
    let (mut total, mut transit, mut write, mut seen, mut rate) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for run in 0..runs {
        let mut show = Show::start(&["--no-audio", "--duration", "30"]);
        c.client.goto(&show.url).await.expect("page");
        c.wait_for(
            "return window.mdStats.state === 'dancing' && window.mdStats.rate > 0",
            Duration::from_secs(60),
            "dancing",
        )
        .await;
        tokio::time::sleep(Duration::from_millis(2500)).await;
        rate.push(
            c.js("return window.mdStats.rate")
                .await
                .as_f64()
                .unwrap_or(0.0),
        );
        if shots && run == 0 {
            let root = repo_root().join("docs");
            let png = c.client.screenshot().await.expect("screenshot");
            std::fs::write(root.join("control-page.png"), png).expect("write png");
            c.client.set_window_size(390, 844).await.expect("resize");
            tokio::time::sleep(Duration::from_millis(600)).await;
            let png = c.client.screenshot().await.expect("screenshot");
            std::fs::write(root.join("control-page-phone.png"), png).expect("write png");
            c.client.set_window_size(1280, 860).await.expect("resize");
            tokio::time::sleep(Duration::from_millis(300)).await;
        }
        let s_ms = c.click_estop().await.unwrap_or(f64::NAN);
        let (code, text) = show.wait(Duration::from_secs(20));
        assert_eq!(code, Some(3), "{text}");
        let s = summary(show.dir.path());
        let w = s["estop_latency_ms"].as_f64().unwrap_or(f64::NAN);
        let t = s["control"]["ui"]["estop_transit_ms"]
            .as_f64()
            .unwrap_or(f64::NAN);
        println!("run {run:2}: click→write {:.2} ms (transit {t:.2} + loop {w:.2}), click→page sees torque off {s_ms:.1} ms, torque_off {}", t + w, s["torque_off"]);
        total.push(t + w);
        transit.push(t);
        write.push(w);
        seen.push(s_ms);
    }
    describe("e-stop click → torque-off write, ms", &total);
    describe("  of which page → server transit, ms", &transit);
    describe(
        "  of which request → end of torque-off write (loop), ms",
        &write,
    );
    describe("e-stop click → page shows torque off, ms", &seen);
    describe("page updates a second", &rate);
}

/// CPU seconds (user + sys) of one paced replay; with `page`, a browser shows it.
async fn cpu_run(c: Option<&Chrome>, ui: bool) -> f64 {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut args = vec![
        "replay".to_string(),
        "--bus".into(),
        "sim".into(),
        "--no-audio".into(),
        "--no-preview".into(),
        "--duration".into(),
        "20".into(),
        "--out-dir".into(),
        dir.path().display().to_string(),
    ];
    if ui {
        args.push("--ui=127.0.0.1:0".into());
    }
    let mut child = Command::new("bash")
        .arg("-c")
        .arg("TIMEFORMAT='cpu %U %S'; time \"$@\"")
        .arg("bash")
        .arg(mathdance_bin())
        .args(&args)
        .current_dir(repo_root())
        .env("RAYON_NUM_THREADS", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bash");
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut cpu = f64::NAN;
    let t0 = Instant::now();
    while let Ok(line) = rx.recv_timeout(Duration::from_secs(90)) {
        if let (Some(c), Some(url)) = (c, line.strip_prefix("control page on ")) {
            c.client.goto(url.trim()).await.expect("page");
        }
        if let Some(rest) = line.strip_prefix("cpu ") {
            cpu = rest
                .split_whitespace()
                .filter_map(|x| x.parse::<f64>().ok())
                .sum();
        }
        if t0.elapsed() > Duration::from_secs(120) {
            break;
        }
    }
    let _ = child.wait();
    if let Some(c) = c {
        let _ = c.client.goto("about:blank").await;
    }
    cpu
}

fn main() {
    let runs: usize = std::env::var("RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async {
        let c = match Chrome::start(1280, 860).await {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        };
        println!(
            "machine: {} cores; RAYON_NUM_THREADS=1; paced replay (--no-audio, sim bus, default model)",
            std::thread::available_parallelism().map_or(0, |n| n.get())
        );
        estop_runs(&c, runs, std::env::var("SKIP_SHOTS").is_err()).await;
        if std::env::var("SKIP_CPU").is_err() {
            for round in 0..2 {
                let none = cpu_run(None, false).await;
                let ui = cpu_run(None, true).await;
                let page = cpu_run(Some(&c), true).await;
                println!(
                    "cpu round {round}: 20 s paced replay: no --ui {none:.2} s, --ui without a page {ui:.2} s, --ui with a page {page:.2} s"
                );
            }
        }
        c.quit().await;
    });
}
