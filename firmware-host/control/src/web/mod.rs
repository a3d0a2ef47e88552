//! The control page: an HTTP + WebSocket server (axum on a small tokio runtime) that the
//! binary serves itself, its files embedded at build time.
//!
//! - `GET /` and its three files ([`assets`]): the page. No token is needed to load it
//!   (it controls nothing by itself).
//! - `GET /ws?token=…`: the WebSocket. Out: a `hello` (names, topology, genres, tracks),
//!   then a `state` at [`UPDATE_HZ`] and at once on an e-stop, stop or phase change
//!   ([`snapshot`]). In: the controls ([`commands`]). Opened only for the page's own
//!   origin, and with the token when there is one ([`guard`]).
//!
//! **The e-stop never waits on this server.** A message is parsed and, if it is an
//! e-stop, [`ShowControl::estop`] is called before anything else — in the connection's
//! own reader task, which awaits nothing else. Building states (the forward kinematics,
//! the JSON) happens in one broadcaster task and is handed to each connection's writer
//! through a `watch` channel, so neither a slow page nor the snapshot work holds up a
//! reader. The output loop never waits on the server either: the server only copies
//! what the loop published with `try_lock` ([`driver::output::ShowView`]).

pub mod assets;
pub mod commands;
pub mod guard;
mod session;
pub mod snapshot;

use crate::cue::Cue;
use driver::output::{ShowControl, ShowView};
use guard::{PageRule, UiAccessError};
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The default address (`--ui` without a value).
pub const DEFAULT_LISTEN: SocketAddr = SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 7380);
/// States sent a second (the page's update rate; at least 20 Hz is asked for).
pub const UPDATE_HZ: f64 = 30.0;
/// How often the broadcaster looks for a change to send at once (e-stop, phase).
const POLL: Duration = Duration::from_millis(5);

/// Why the page could not start.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    /// The address and token break the access rules.
    #[error(transparent)]
    Access(#[from] UiAccessError),
    /// The socket could not be bound.
    #[error("--ui: cannot listen on {addr}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The socket error.
        #[source]
        source: std::io::Error,
    },
    /// The runtime could not be started.
    #[error("--ui: starting the web server's threads")]
    Runtime(#[source] std::io::Error),
}

/// Where the page listens and who may drive the rig from it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WebConfig {
    /// Listening address (`--ui`; default [`DEFAULT_LISTEN`]).
    pub listen: SocketAddr,
    /// The token every control needs (`--ui-token`); required beyond loopback.
    pub token: Option<String>,
}

/// What the pipeline says about itself, beside the control handle (tempo, confidence,
/// what it is doing), read by the page server at each update.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineInfo {
    /// The tempo danced to, BPM (`None`: none yet).
    pub tempo_bpm: Option<f64>,
    /// The beat tracker's confidence, 0..=1 (`None`: not tracked live).
    pub confidence: Option<f64>,
    /// While the loop follows the stream: `listening`, `dancing`, `idle` or `resting`.
    pub activity: &'static str,
    /// The balance margin, metres (`None` where no balance model provides one).
    pub balance_margin_m: Option<f64>,
}

/// Reads the pipeline's [`PipelineInfo`] (called on the web thread).
pub type InfoSource = Arc<dyn Fn() -> PipelineInfo + Send + Sync>;

/// What the page server has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WebCounts {
    /// WebSockets opened.
    pub connections: u64,
    /// Upgrades refused for the token.
    pub refused_token: u64,
    /// Upgrades refused for the origin or host.
    pub refused_origin: u64,
    /// Controls applied.
    pub applied: u64,
    /// Controls refused (bad value, unknown).
    pub rejected: u64,
    /// States built and sent to the connected pages.
    pub states: u64,
    /// The e-stop's transit from the page's click to the server, ms (page clock minus
    /// server clock, same machine), when a page sent one.
    pub estop_transit_ms: Option<f64>,
}

#[derive(Debug)]
struct Counters {
    connections: AtomicU64,
    refused_token: AtomicU64,
    refused_origin: AtomicU64,
    applied: AtomicU64,
    rejected: AtomicU64,
    states: AtomicU64,
    estop_transit_bits: AtomicU64,
    /// The loop tick of the latest state broadcast.
    sent_seq: AtomicU64,
    /// WebSockets open now.
    open: AtomicU64,
}

impl Counters {
    fn new() -> Self {
        Self {
            connections: AtomicU64::new(0),
            refused_token: AtomicU64::new(0),
            refused_origin: AtomicU64::new(0),
            applied: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            states: AtomicU64::new(0),
            estop_transit_bits: AtomicU64::new(f64::NAN.to_bits()),
            sent_seq: AtomicU64::new(0),
            open: AtomicU64::new(0),
        }
    }

    fn snapshot(&self) -> WebCounts {
        let l = |a: &AtomicU64| a.load(Ordering::Acquire);
        let transit = f64::from_bits(l(&self.estop_transit_bits));
        WebCounts {
            connections: l(&self.connections),
            refused_token: l(&self.refused_token),
            refused_origin: l(&self.refused_origin),
            applied: l(&self.applied),
            rejected: l(&self.rejected),
            states: l(&self.states),
            estop_transit_ms: transit.is_finite().then_some(transit),
        }
    }
}

/// Everything the server's tasks share.
pub(crate) struct App {
    control: ShowControl,
    view: ShowView,
    cue: Cue,
    rule: PageRule,
    hello: String,
    counters: Counters,
}

/// The running page server. Dropping it stops it.
pub struct WebServer {
    local: SocketAddr,
    app: Arc<App>,
    runtime: Option<tokio::runtime::Runtime>,
    shutdown: Option<tokio::sync::watch::Sender<bool>>,
}

impl std::fmt::Debug for WebServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WebServer")
            .field("local", &self.local)
            .finish_non_exhaustive()
    }
}

impl WebServer {
    /// Checks the access rules, binds, and serves the page for the show behind
    /// `control` (with its `view`, drawn for `rig`), the set list `cue` and `info`.
    pub fn start(
        cfg: WebConfig,
        control: ShowControl,
        view: ShowView,
        rig: &retarget::rig::Rig,
        cue: Cue,
        info: InfoSource,
    ) -> Result<Self, WebError> {
        let rule = PageRule::new(cfg.listen, cfg.token.clone())?;
        let bind_err = |source| WebError::Bind {
            addr: cfg.listen,
            source,
        };
        let std_listener = std::net::TcpListener::bind(cfg.listen).map_err(bind_err)?;
        std_listener.set_nonblocking(true).map_err(bind_err)?;
        let local = std_listener.local_addr().map_err(bind_err)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("mathdance-web")
            .enable_io()
            .enable_time()
            .build()
            .map_err(WebError::Runtime)?;
        let builder = snapshot::Builder::new(rig);
        let app = Arc::new(App {
            hello: builder.hello(&cue, rule.needs_token()),
            control,
            view,
            cue,
            rule,
            counters: Counters::new(),
        });
        let listener = {
            let _enter = runtime.enter();
            tokio::net::TcpListener::from_std(std_listener).map_err(bind_err)?
        };
        let (shutdown_tx, shutdown_rx) = tokio::sync::watch::channel(false);
        let (state_tx, state_rx) = tokio::sync::watch::channel(Arc::<str>::from(""));
        runtime.spawn(broadcast(
            app.clone(),
            builder,
            info,
            state_tx,
            shutdown_rx.clone(),
        ));
        let router = session::router(app.clone(), state_rx);
        let mut stop = shutdown_rx;
        runtime.spawn(async move {
            let served = axum::serve(listener, router)
                .with_graceful_shutdown(async move {
                    let _ = stop.wait_for(|s| *s).await;
                })
                .await;
            if let Err(e) = served {
                tracing::error!(error = %e, "control page server stopped");
            }
        });
        tracing::info!(%local, token = app.rule.needs_token(), "control page listening");
        Ok(Self {
            local,
            app,
            runtime: Some(runtime),
            shutdown: Some(shutdown_tx),
        })
    }

    /// The address actually bound (port 0 picks a free port).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The counts so far.
    pub fn counts(&self) -> WebCounts {
        self.app.counters.snapshot()
    }

    /// Lets the pages see the show's last state (up to 250 ms), stops the server and
    /// returns the counts.
    pub fn shutdown(mut self) -> WebCounts {
        let until = Instant::now() + Duration::from_millis(250);
        let last = self.app.view.loop_sample().seq;
        let c = &self.app.counters;
        while c.open.load(Ordering::Acquire) > 0
            && c.sent_seq.load(Ordering::Acquire) < last
            && Instant::now() < until
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        self.stop();
        self.app.counters.snapshot()
    }

    fn stop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(true);
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_millis(200));
        }
    }
}

impl Drop for WebServer {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Builds a state at [`UPDATE_HZ`], or at once when the show's phase, end or torque
/// changes, while any page is connected.
async fn broadcast(
    app: Arc<App>,
    mut builder: snapshot::Builder,
    info: InfoSource,
    tx: tokio::sync::watch::Sender<Arc<str>>,
    shutdown: tokio::sync::watch::Receiver<bool>,
) {
    let period = Duration::from_secs_f64(1.0 / UPDATE_HZ);
    let mut last_sent = Instant::now() - period;
    let mut last_key = (u8::MAX, u8::MAX, true, false);
    let mut ticker = tokio::time::interval(POLL);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    while !*shutdown.borrow() {
        ticker.tick().await;
        if tx.receiver_count() <= 1 {
            // Only the router's own receiver: nobody is watching.
            continue;
        }
        let sample = app.view.loop_sample();
        let st = app.control.status();
        let key = (
            st.phase as u8,
            st.end as u8,
            sample.torque_on,
            app.cue.started(),
        );
        if key == last_key && last_sent.elapsed() < period {
            continue;
        }
        last_key = key;
        last_sent = Instant::now();
        let text = builder.state(&app.view, &app.control, &app.cue, &info());
        app.counters.states.fetch_add(1, Ordering::AcqRel);
        app.counters
            .sent_seq
            .fetch_max(sample.seq, Ordering::AcqRel);
        let _ = tx.send(Arc::from(text));
    }
}
