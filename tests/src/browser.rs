//! A real browser for the control page's tests and bench: headless Chromium driven
//! through chromedriver (WebDriver, `fantoccini`), and a `mathdance replay --ui` show on
//! the simulated bus to point it at.
//!
//! Nothing here skips: if Chromium or chromedriver cannot start, [`Chrome::start`]
//! returns an error that says so and what to install, and the tests fail with it.

use fantoccini::{Client, ClientBuilder};
use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

/// A chromedriver process and one headless Chromium session on it.
pub struct Chrome {
    driver: Child,
    /// The WebDriver session.
    pub client: Client,
}

fn free_port() -> std::io::Result<u16> {
    Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

fn find(names: &[&str]) -> Option<PathBuf> {
    names.iter().map(PathBuf::from).find(|p| p.exists())
}

impl Chrome {
    /// Starts chromedriver and a headless Chromium (`width` × `height` window).
    pub async fn start(width: u32, height: u32) -> Result<Chrome, String> {
        let install =
            "install the Debian packages `chromium` and `chromium-driver` (.ci/setup does)";
        let driver_bin = find(&["/usr/bin/chromedriver", "/usr/lib/chromium/chromedriver"])
            .ok_or_else(|| format!("Chromium cannot start: no chromedriver found; {install}"))?;
        let chrome_bin = find(&["/usr/bin/chromium", "/usr/lib/chromium/chromium"])
            .ok_or_else(|| format!("Chromium cannot start: no chromium found; {install}"))?;
        let port = free_port().map_err(|e| format!("no free port for chromedriver: {e}"))?;
        let mut driver = Command::new(&driver_bin)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| {
                format!(
                    "Chromium cannot start: {}: {e}; {install}",
                    driver_bin.display()
                )
            })?;
        let mut caps = serde_json::Map::new();
        caps.insert(
            "goog:chromeOptions".into(),
            serde_json::json!({
                "binary": chrome_bin,
                "args": ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                         "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                         "--disable-background-timer-throttling",
                         format!("--window-size={width},{height}")],
            }),
        );
        let url = format!("http://127.0.0.1:{port}");
        let deadline = Instant::now() + Duration::from_secs(20);
        let client = loop {
            match ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
                .capabilities(caps.clone())
                .connect(&url)
                .await
            {
                Ok(c) => break c,
                Err(e) if Instant::now() < deadline => {
                    if let Ok(Some(status)) = driver.try_wait() {
                        return Err(format!(
                            "Chromium cannot start: chromedriver exited ({status}); {install}"
                        ));
                    }
                    let _ = e;
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Err(e) => {
                    let _ = driver.kill();
                    return Err(format!(
                        "Chromium cannot start (WebDriver session on {url}): {e}; {install}"
                    ));
                }
            }
        };
        Ok(Chrome { driver, client })
    }

    /// Runs `js` (a function body; `return` a value) in the page.
    pub async fn js(&self, js: &str) -> serde_json::Value {
        match self.client.execute(js, vec![]).await {
            Ok(v) => v,
            Err(e) => panic!("script failed: {e}\n{js}"),
        }
    }

    /// Polls `js` until it returns `true`, or panics after `timeout` with `what` (a
    /// script that throws, e.g. on a page still loading, counts as not yet).
    pub async fn wait_for(&self, js: &str, timeout: Duration, what: &str) {
        let t0 = Instant::now();
        let guarded = format!("try {{ {js} }} catch (e) {{ return false; }}");
        loop {
            if self.js(&guarded).await == serde_json::Value::Bool(true) {
                return;
            }
            if t0.elapsed() > timeout {
                let state = self.js("try { return JSON.stringify({conn: document.body.dataset.conn, state: window.mdStats && window.mdStats.state, msg: document.getElementById('message').textContent}); } catch (e) { return String(e); }").await;
                panic!("timed out after {timeout:?} waiting for {what}: {state}");
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Clicks the page's E-STOP button, waits (up to 2 s) until the page shows torque off,
    /// and returns the page's own click → torque-off-shown time, ms (`None` if the page
    /// did not report it).
    pub async fn click_estop(&self) -> Option<f64> {
        self.client
            .find(fantoccini::Locator::Css("#estop"))
            .await
            .expect("E-STOP button")
            .click()
            .await
            .expect("click");
        self.wait_for(
            "return window.mdStats.estopSeenMs !== null",
            Duration::from_secs(2),
            "the page to see torque off",
        )
        .await;
        self.js("return window.mdStats.estopSeenMs - window.mdStats.estopClickMs")
            .await
            .as_f64()
    }

    /// Ends the session and chromedriver.
    pub async fn quit(mut self) {
        let _ = self.client.clone().close().await;
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

impl Drop for Chrome {
    fn drop(&mut self) {
        let _ = self.driver.kill();
    }
}

/// The fraction of the canvas `#scene` that is not its background colour: the WebGL
/// canvas is copied onto a 2D canvas and its pixels read.
pub const CANVAS_INK_JS: &str = r#"
const c = document.getElementById('scene');
const w = c.width, h = c.height;
const o = document.createElement('canvas'); o.width = w; o.height = h;
const g = o.getContext('2d'); g.drawImage(c, 0, 0);
const d = g.getImageData(0, 0, w, h).data;
const bg = [d[0], d[1], d[2]];
let ink = 0;
for (let i = 0; i < d.length; i += 4) {
  if (Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]) > 60) ink++;
}
return ink / (w * h);
"#;

/// A `mathdance replay --ui` show on the simulated bus.
pub struct Show {
    child: Child,
    /// `http://127.0.0.1:PORT/`.
    pub url: String,
    /// The output folder.
    pub dir: tempfile::TempDir,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl Show {
    /// Starts `mathdance replay --bus sim --no-preview --ui=127.0.0.1:0 <args>` and waits
    /// for its "control page on" line.
    pub fn start(args: &[&str]) -> Show {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut child = crate::mathdance()
            .args(["replay", "--bus", "sim", "--no-preview", "--ui=127.0.0.1:0"])
            .args(args)
            .arg("--out-dir")
            .arg(dir.path())
            .env("RAYON_NUM_THREADS", "1")
            .stderr(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .expect("run mathdance");
        let stderr = child.stderr.take().expect("stderr");
        let (tx, lines) = std::sync::mpsc::channel::<String>();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut seen = Vec::new();
        let url = loop {
            let line = lines
                .recv_timeout(Duration::from_secs(60))
                .unwrap_or_else(|_| panic!("no control page line: {seen:?}"));
            seen.push(line.clone());
            if let Some(rest) = line.strip_prefix("control page on ") {
                break rest.trim().to_string();
            }
        };
        Show {
            child,
            url,
            dir,
            lines,
            seen,
        }
    }

    /// The page's address (the URL without a query).
    pub fn base(&self) -> &str {
        self.url.split('?').next().unwrap_or(&self.url)
    }

    /// Waits for the process to end (at most `timeout`); its exit code and stderr.
    pub fn wait(&mut self, timeout: Duration) -> (Option<i32>, String) {
        let t0 = Instant::now();
        let status = loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                break s;
            }
            if t0.elapsed() > timeout {
                let _ = self.child.kill();
                panic!("the show did not end within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        std::thread::sleep(Duration::from_millis(50));
        self.seen.extend(self.lines.try_iter());
        (status.code(), self.seen.join("\n"))
    }

    /// The process id (for CPU figures).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for Show {
    fn drop(&mut self) {
        let _ = self.child.kill();
    }
}

/// `summary.json` of a finished show.
pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}
