//! The control page in a real browser (headless Chromium through WebDriver) against
//! `mathdance replay --ui` on the simulated bus: the page loads, the 3D view draws, the
//! beat flashes with the beats, the updates come at ≥ 20 Hz, an accent change reaches
//! the show, E-STOP cuts torque within 100 ms; a wrong or missing token and a foreign
//! origin are refused; the set list waits for a track and a start.
//!
//! If Chromium cannot start these tests fail, saying so (they never skip).

use fantoccini::Locator;
use mathdance_e2e::browser::{summary, Chrome, Show, CANVAS_INK_JS};
use mathdance_e2e::mathdance;
use std::io::{Read, Write};
use std::time::Duration;

fn block_on<F: std::future::Future>(f: F) -> F::Output {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("tokio runtime")
        .block_on(f)
}

async fn chrome() -> Chrome {
    match Chrome::start(1280, 860).await {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    }
}

async fn press(c: &Chrome, keys: &str) {
    let body = c.client.find(Locator::Css("body")).await.expect("body");
    body.send_keys(keys).await.expect("keys");
}

#[test]
fn the_page_shows_the_show_flashes_the_beat_and_its_estop_cuts_torque_within_100_ms() {
    block_on(async {
        let c = chrome().await;
        let mut show = Show::start(&["--no-audio", "--duration", "25"]);
        c.client.goto(&show.url).await.expect("load the page");
        c.wait_for(
            "return window.mdStats.state === 'dancing'",
            Duration::from_secs(60),
            "the page to show the rig dancing",
        )
        .await;
        // The 3D view draws: a good part of the canvas is not background.
        c.wait_for(
            &format!("return (function(){{ {CANVAS_INK_JS} }})() > 0.01"),
            Duration::from_secs(5),
            "the canvas to show the dancer and the rig",
        )
        .await;
        // The beat flashes with the beats: over 3 s at the track's tempo.
        let tempo: f64 = c
            .js("return Number(document.getElementById('tempo').textContent)")
            .await
            .as_f64()
            .expect("tempo");
        assert!((60.0..200.0).contains(&tempo), "tempo {tempo}");
        let f0 = c
            .js("return window.mdStats.flashes")
            .await
            .as_u64()
            .unwrap_or(0);
        tokio::time::sleep(Duration::from_secs(3)).await;
        let times: Vec<f64> =
            serde_json::from_value(c.js("return window.mdStats.flashTimes.slice(-12)").await)
                .expect("flash times");
        let flashes = c
            .js("return window.mdStats.flashes")
            .await
            .as_u64()
            .unwrap_or(0)
            - f0;
        let expect = 3.0 * tempo / 60.0;
        assert!(
            (flashes as f64 - expect).abs() <= 1.5,
            "{flashes} flashes in 3 s at {tempo} BPM (expected ≈ {expect:.1})"
        );
        let mut gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
        gaps.sort_by(f64::total_cmp);
        let median_ms = gaps[gaps.len() / 2];
        let period_ms = 60_000.0 / tempo;
        assert!(
            (median_ms - period_ms).abs() < 0.2 * period_ms,
            "median flash interval {median_ms:.0} ms, beat period {period_ms:.0} ms"
        );
        // At least 20 updates a second.
        let rate = c
            .js("return window.mdStats.rate")
            .await
            .as_f64()
            .unwrap_or(0.0);
        assert!(rate >= 20.0, "{rate} updates/s");
        // Accent 0 and energy 0.9 from the keyboard: the show reports them back.
        press(&c, "0]").await;
        press(&c, "[").await;
        c.wait_for(
            "return document.getElementById('accent').dataset.value === '0' && document.getElementById('energy-value').textContent === '0.90'",
            Duration::from_secs(2),
            "the show to take accent 0 and energy 0.9",
        )
        .await;
        // E-STOP, clicked: torque off within 100 ms of the click, from the telemetry (the
        // click's transit to the server plus the loop's request → torque-off write, both
        // in summary.json); the page then shows it (how soon depends on the browser's own
        // load: software WebGL on a busy box; reported, bounded loosely).
        let seen_ms = c.click_estop().await.expect("click to torque off");
        assert!(
            seen_ms < 100.0,
            "click to torque off on the page: {seen_ms:.1} ms"
        );
        let state = c.js("return window.mdStats.state").await;
        assert_eq!(state, "e-stopped");
        let (code, text) = show.wait(Duration::from_secs(20));
        assert_eq!(code, Some(3), "{text}");
        let s = summary(show.dir.path());
        assert_eq!(s["end_reason"], "estop", "{s}");
        assert_eq!(s["torque_off"], true, "{s}");
        let write_ms = s["estop_latency_ms"].as_f64().expect("latency");
        let transit_ms = s["control"]["ui"]["estop_transit_ms"]
            .as_f64()
            .expect("transit");
        assert!(
            write_ms + transit_ms < 100.0,
            "click to torque-off write: {transit_ms:.1} + {write_ms:.1} ms (the page saw it after {seen_ms:.1} ms)"
        );
        assert_eq!(s["control"]["accent"], 0, "{s}");
        assert!(
            (s["control"]["energy"].as_f64().unwrap_or(0.0) - 0.9).abs() < 1e-6,
            "{s}"
        );
        assert!(
            s["control"]["ui"]["applied"].as_u64().unwrap_or(0) >= 4,
            "{s}"
        );
        c.quit().await;
    });
}

/// Serves `html` once from another origin (a local port of its own); its URL.
fn foreign_page(html: &str) -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let url = format!("http://{}/", listener.local_addr().expect("addr"));
    let body = html.to_string();
    std::thread::spawn(move || {
        // The page, and a 404 for anything else (the favicon).
        for stream in listener.incoming().take(3) {
            let Ok(mut s) = stream else { continue };
            let mut buf = [0u8; 2048];
            let n = s.read(&mut buf).unwrap_or(0);
            let page = String::from_utf8_lossy(&buf[..n]).starts_with("GET / ");
            let (status, text) = if page {
                ("200 OK", body.as_str())
            } else {
                ("404 Not Found", "")
            };
            let _ = write!(
                s,
                "HTTP/1.1 {status}\r\nContent-Type: text/html\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{text}",
                text.len()
            );
        }
    });
    url
}

/// An upgrade request by hand, with this `Origin`; the HTTP status line.
fn raw_upgrade(base: &str, origin: &str, query: &str) -> String {
    let hostport = base.trim_start_matches("http://").trim_end_matches('/');
    let mut s = std::net::TcpStream::connect(hostport).expect("connect");
    write!(
        s,
        "GET /ws{query} HTTP/1.1\r\nHost: {hostport}\r\nOrigin: {origin}\r\nConnection: Upgrade\r\n\
         Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
    )
    .expect("write");
    let mut buf = [0u8; 256];
    let n = s.read(&mut buf).unwrap_or(0);
    String::from_utf8_lossy(&buf[..n])
        .lines()
        .next()
        .unwrap_or("")
        .to_string()
}

#[test]
fn a_wrong_or_missing_token_and_a_foreign_origin_are_refused_and_the_set_list_waits() {
    block_on(async {
        let c = chrome().await;
        let tracks = tempfile::tempdir().expect("tempdir");
        let a = mathdance_e2e::write_test_track(tracks.path(), 8.0);
        let b = tracks.path().join("second.wav");
        std::fs::copy(&a, &b).expect("copy");
        let (a, b) = (a.display().to_string(), b.display().to_string());
        let mut show = Show::start(&["--no-audio", "--ui-token", "s3cret", &a, &b]);
        let base = show.base().to_string();
        for url in [base.clone(), format!("{base}?token=wrong")] {
            c.client.goto(&url).await.expect("load the page");
            c.wait_for(
                "return document.body.dataset.conn === 'refused'",
                Duration::from_secs(5),
                "the page to be refused",
            )
            .await;
        }
        // A page on another origin (another local server's) cannot open the socket, even
        // with the token; nor can a request naming a foreign origin.
        let ws = format!("{}ws?token=s3cret", base.replace("http://", "ws://"));
        let foreign = foreign_page(&format!(
            "<script>window.r='pending';const w=new WebSocket('{ws}');w.onopen=()=>window.r='open';w.onclose=()=>{{if(window.r==='pending')window.r='refused'}};</script>"
        ));
        c.client.goto(&foreign).await.expect("foreign page");
        c.wait_for(
            "return window.r === 'refused'",
            Duration::from_secs(5),
            "the foreign page's socket to be refused",
        )
        .await;
        assert!(
            raw_upgrade(&base, "http://evil.example", "?token=s3cret").contains("403"),
            "foreign origin"
        );
        assert!(raw_upgrade(&base, &base[..base.len() - 1], "?token=nope").contains("401"));
        assert!(raw_upgrade(&base, &base[..base.len() - 1], "?token=s3cret").contains("101"));
        // With the token: the show waits for a track and a start.
        c.client
            .goto(&format!("{base}?token=s3cret"))
            .await
            .expect("load the page");
        c.wait_for(
            "return window.mdStats.state === 'ready'",
            Duration::from_secs(10),
            "the set list to wait",
        )
        .await;
        press(&c, "t").await;
        c.wait_for(
            "return document.getElementById('track').value === '1'",
            Duration::from_secs(2),
            "track 2 chosen",
        )
        .await;
        press(&c, "s").await;
        c.wait_for(
            "return window.mdStats.state === 'dancing'",
            Duration::from_secs(60),
            "the chosen track to be danced",
        )
        .await;
        press(&c, "x").await;
        let (code, text) = show.wait(Duration::from_secs(30));
        assert_eq!(code, Some(0), "{text}");
        let s = summary(show.dir.path());
        assert_eq!(s["end_reason"], "stopped", "{s}");
        assert!(
            s["track"]
                .as_str()
                .is_some_and(|t| t.ends_with("second.wav")),
            "{s}"
        );
        let ui = &s["control"]["ui"];
        assert!(ui["refused_token"].as_u64().unwrap_or(0) >= 3, "{s}");
        assert!(ui["refused_origin"].as_u64().unwrap_or(0) >= 2, "{s}");
        c.quit().await;
    });
}

#[test]
fn a_non_loopback_ui_without_a_token_is_refused_in_one_line() {
    for cmd in ["replay", "live"] {
        let o = mathdance()
            .args([cmd, "--bus", "sim", "--ui=0.0.0.0:7380"])
            .output()
            .expect("run mathdance");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{cmd}: {err}");
        assert!(
            err.starts_with("mathdance: error: --ui 0.0.0.0:7380") && err.contains("--ui-token"),
            "{cmd}: {err}"
        );
    }
    // Several tracks need the page to choose among them.
    let o = mathdance()
        .args(["replay", "--bus", "sim", "a.wav", "b.wav"])
        .output()
        .expect("run mathdance");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--ui"));
}
