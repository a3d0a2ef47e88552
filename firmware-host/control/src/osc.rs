//! OSC over UDP: a listener thread that turns packets into [`ShowControl`] calls, and a
//! sender thread that reports the show (beats, state, faults) to one address.
//!
//! In (`/mathdance/…`):
//!
//! | address | arguments | does |
//! |---|---|---|
//! | `estop` | any (none needed) | [`ShowControl::estop`]: torque off at once, the show ends |
//! | `stop` | any | soft stop: ease to rest, torque off, the show ends |
//! | `pause`, `resume` | none, or a number/bool (0/false is a button's release: ignored) | rest while the music runs on / soft start back in |
//! | `accent` | one number, 0..=4 (rounded) | how hard the dance hits the beat |
//! | `energy` | one number, 0..=1 | how much of the dance (0 stands at rest) |
//! | `genre` | one string: a genre name, an id `0..=15`, or `none` | recorded (the genre the operator asks for) |
//!
//! E-stop and stop act on any message to their address, whatever its arguments: a control
//! surface's button that sends `0` on release still stops the rig. Bundles are unpacked
//! and their messages applied at once (time tags are ignored). A packet that does not
//! decode counts as `malformed`; a message to another address, or with arguments that do
//! not fit, as `rejected`; a packet from a sender the [`SenderRule`] does not accept as
//! `refused`. None of them is ever fatal.
//!
//! Out (to [`OscConfig::out`]): `/mathdance/beat i` (the beat's number, from 1) on each
//! beat, `/mathdance/state s` (see [`crate::state_name`]) on each change and once at the
//! start, `/mathdance/fault is` (servo index, or −1 for the whole bus; what happened) on
//! each fault. Sending failures (nobody listening) are counted, never fatal.

use crate::access::{AccessError, SenderRule};
use driver::output::{Accent, PublishedFault, ShowControl};
use rosc::{OscMessage, OscPacket, OscType};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// The default listening address (`--osc` without a value).
pub const DEFAULT_LISTEN: SocketAddr = SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 9000);
/// How often the sender looks at the show, real time.
const OUT_POLL: Duration = Duration::from_millis(5);
/// How long the listener blocks in one receive before looking at its shutdown flag.
const RECV_TIMEOUT: Duration = Duration::from_millis(50);
/// Beats sent at most per look (simulated time can pass many at once).
const MAX_BEATS_PER_POLL: u64 = 16;

/// Why the OSC surface could not start.
#[derive(Debug, thiserror::Error)]
pub enum OscError {
    /// The listening address breaks the access rules.
    #[error(transparent)]
    Access(#[from] AccessError),
    /// The listening socket could not be bound.
    #[error("OSC: cannot listen on {addr}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The socket error.
        #[source]
        source: std::io::Error,
    },
    /// The sending socket could not be opened.
    #[error("OSC: cannot open a socket to send to {addr}")]
    Out {
        /// The `--osc-out` address.
        addr: SocketAddr,
        /// The socket error.
        #[source]
        source: std::io::Error,
    },
    /// A thread could not be started.
    #[error("OSC: starting a thread")]
    Thread(#[source] std::io::Error),
}

/// Where the OSC surface listens, whom it accepts, where it reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OscConfig {
    /// Listening address (`--osc`; default [`DEFAULT_LISTEN`]).
    pub listen: SocketAddr,
    /// Senders accepted (`--osc-allow`): empty accepts loopback senders only and needs a
    /// loopback `listen`; otherwise exactly these addresses are accepted.
    pub allow: Vec<IpAddr>,
    /// Where beats, state and faults go (`--osc-out`), if anywhere.
    pub out: Option<SocketAddr>,
}

impl OscConfig {
    /// Loopback, the default port, no output.
    pub fn loopback() -> Self {
        Self {
            listen: DEFAULT_LISTEN,
            allow: Vec::new(),
            out: None,
        }
    }

    /// The access rule this configuration asks for (refused: see [`AccessError`]).
    pub fn sender_rule(&self) -> Result<SenderRule, AccessError> {
        SenderRule::new("--osc", "--osc-allow", self.listen, &self.allow)
    }
}

/// What the OSC surface has seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OscCounts {
    /// Datagrams received (all of them).
    pub received: u64,
    /// Messages applied to the show.
    pub applied: u64,
    /// Datagrams that were not OSC.
    pub malformed: u64,
    /// Messages to an unknown address, or whose arguments did not fit.
    pub rejected: u64,
    /// Datagrams from senders not accepted.
    pub refused: u64,
    /// Messages sent to `--osc-out`.
    pub sent: u64,
    /// Messages that could not be sent.
    pub send_errors: u64,
}

#[derive(Debug, Default)]
struct Counters {
    received: AtomicU64,
    applied: AtomicU64,
    malformed: AtomicU64,
    rejected: AtomicU64,
    refused: AtomicU64,
    sent: AtomicU64,
    send_errors: AtomicU64,
}

impl Counters {
    fn snapshot(&self) -> OscCounts {
        let l = |a: &AtomicU64| a.load(Ordering::Acquire);
        OscCounts {
            received: l(&self.received),
            applied: l(&self.applied),
            malformed: l(&self.malformed),
            rejected: l(&self.rejected),
            refused: l(&self.refused),
            sent: l(&self.sent),
            send_errors: l(&self.send_errors),
        }
    }

    fn bump(a: &AtomicU64) {
        a.fetch_add(1, Ordering::AcqRel);
    }
}

/// The running OSC surface (see the module docs). Dropping it stops its threads.
#[derive(Debug)]
pub struct OscServer {
    local: SocketAddr,
    counters: Arc<Counters>,
    shutdown: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl OscServer {
    /// Checks the access rules, binds, and starts the listener (and the sender, with
    /// `cfg.out`) for the show behind `control`.
    pub fn start(cfg: OscConfig, control: ShowControl) -> Result<Self, OscError> {
        let rule = cfg.sender_rule()?;
        let socket = UdpSocket::bind(cfg.listen).map_err(|source| OscError::Bind {
            addr: cfg.listen,
            source,
        })?;
        let bind_err = |source| OscError::Bind {
            addr: cfg.listen,
            source,
        };
        socket
            .set_read_timeout(Some(RECV_TIMEOUT))
            .map_err(bind_err)?;
        let local = socket.local_addr().map_err(bind_err)?;
        let counters = Arc::new(Counters::default());
        let shutdown = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        {
            let (counters, shutdown, control) =
                (counters.clone(), shutdown.clone(), control.clone());
            let listener = Listener {
                socket,
                rule,
                control,
                counters,
                shutdown,
            };
            threads.push(
                std::thread::Builder::new()
                    .name("mathdance-osc-in".into())
                    .spawn(move || listener.run())
                    .map_err(OscError::Thread)?,
            );
        }
        if let Some(out) = cfg.out {
            let any: SocketAddr = if out.is_ipv4() {
                (Ipv4Addr::UNSPECIFIED, 0).into()
            } else {
                (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
            };
            let socket =
                UdpSocket::bind(any).map_err(|source| OscError::Out { addr: out, source })?;
            let reporter = Reporter {
                socket,
                to: out,
                control,
                counters: counters.clone(),
                shutdown: shutdown.clone(),
            };
            let spawned = std::thread::Builder::new()
                .name("mathdance-osc-out".into())
                .spawn(move || reporter.run());
            match spawned {
                Ok(t) => threads.push(t),
                Err(e) => {
                    // Stop the listener already started before reporting.
                    let server = Self {
                        local,
                        counters,
                        shutdown,
                        threads,
                    };
                    drop(server);
                    return Err(OscError::Thread(e));
                }
            }
        }
        tracing::info!(%local, out = ?cfg.out, "OSC control listening");
        Ok(Self {
            local,
            counters,
            shutdown,
            threads,
        })
    }

    /// The address actually bound (port 0 picks a free port).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The counts so far.
    pub fn counts(&self) -> OscCounts {
        self.counters.snapshot()
    }

    /// Stops the threads (the sender reports the final state first) and returns the
    /// counts.
    pub fn shutdown(mut self) -> OscCounts {
        self.stop_threads();
        self.counters.snapshot()
    }

    fn stop_threads(&mut self) {
        self.shutdown.store(true, Ordering::Release);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for OscServer {
    fn drop(&mut self) {
        self.stop_threads();
    }
}

/// The listening thread.
struct Listener {
    socket: UdpSocket,
    rule: SenderRule,
    control: ShowControl,
    counters: Arc<Counters>,
    shutdown: Arc<AtomicBool>,
}

/// Why a message was not applied.
#[derive(Debug)]
enum Reject {
    Address,
    Args(&'static str),
}

impl std::fmt::Display for Reject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reject::Address => write!(f, "unknown address"),
            Reject::Args(want) => write!(f, "arguments: want {want}"),
        }
    }
}

impl Listener {
    fn run(self) {
        // The largest UDP payload: any datagram fits, so none is cut and misread.
        let mut buf = vec![0u8; 65_536];
        let mut warned_malformed = false;
        while !self.shutdown.load(Ordering::Acquire) {
            let (len, from) = match self.socket.recv_from(&mut buf) {
                Ok(r) => r,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    continue
                }
                Err(e) => {
                    // E.g. an ICMP error surfaced on the socket: not ours to die of.
                    tracing::debug!(error = %e, "OSC receive");
                    std::thread::sleep(Duration::from_millis(1));
                    continue;
                }
            };
            Counters::bump(&self.counters.received);
            if !self.rule.accepts(&from) {
                Counters::bump(&self.counters.refused);
                tracing::warn!(%from, "OSC packet from a sender not allowed (--osc-allow): refused");
                continue;
            }
            let data = buf.get(..len).unwrap_or_default();
            match rosc::decoder::decode_udp(data) {
                Ok((_, packet)) => self.apply_packet(&packet, from, 0),
                Err(e) => {
                    Counters::bump(&self.counters.malformed);
                    if warned_malformed {
                        tracing::debug!(%from, error = %e, "malformed OSC packet ignored");
                    } else {
                        warned_malformed = true;
                        tracing::warn!(%from, error = %e, "malformed OSC packet ignored (further ones logged at debug level)");
                    }
                }
            }
        }
    }

    fn apply_packet(&self, packet: &OscPacket, from: SocketAddr, depth: usize) {
        match packet {
            OscPacket::Message(m) => match self.apply(m) {
                Ok(()) => {
                    Counters::bump(&self.counters.applied);
                    tracing::info!(%from, addr = %m.addr, args = ?m.args, "OSC control");
                }
                Err(r) => {
                    Counters::bump(&self.counters.rejected);
                    tracing::warn!(%from, addr = %m.addr, args = ?m.args, reason = %r, "OSC message rejected");
                }
            },
            OscPacket::Bundle(b) => {
                // rosc bounds the nesting while decoding; this keeps it bounded here too.
                if depth < 8 {
                    for p in &b.content {
                        self.apply_packet(p, from, depth + 1);
                    }
                }
            }
        }
    }

    fn apply(&self, m: &OscMessage) -> Result<(), Reject> {
        let Some(name) = m.addr.strip_prefix("/mathdance/") else {
            return Err(Reject::Address);
        };
        let c = &self.control;
        match name {
            // Safety first: any message to these addresses acts, whatever its arguments.
            "estop" => c.estop(),
            "stop" => c.stop(),
            "pause" => {
                if pressed(&m.args)? {
                    c.pause();
                }
            }
            "resume" => {
                if pressed(&m.args)? {
                    c.resume();
                }
            }
            "accent" => {
                let k = one_number(&m.args)?;
                let a = Accent::new(k).map_err(|_| Reject::Args("accent must be 0..=4"))?;
                c.set_accent(a);
            }
            "energy" => {
                let e = one_number(&m.args)?;
                c.set_energy(e as f32)
                    .map_err(|_| Reject::Args("energy must be 0..=1"))?;
            }
            "genre" => {
                let [OscType::String(s)] = m.args.as_slice() else {
                    return Err(Reject::Args("one string"));
                };
                let g = crate::parse_genre(s).ok_or(Reject::Args("unknown genre"))?;
                c.set_genre(g).map_err(|_| Reject::Args("unknown genre"))?;
            }
            _ => return Err(Reject::Address),
        }
        Ok(())
    }
}

/// Exactly one numeric argument, as f64.
fn one_number(args: &[OscType]) -> Result<f64, Reject> {
    match args {
        [OscType::Float(v)] => Ok(f64::from(*v)),
        [OscType::Double(v)] => Ok(*v),
        [OscType::Int(v)] => Ok(f64::from(*v)),
        [OscType::Long(v)] => Ok(*v as f64),
        _ => Err(Reject::Args("one number")),
    }
}

/// A button: no argument, or a first argument that is not 0/false (a release).
fn pressed(args: &[OscType]) -> Result<bool, Reject> {
    match args.first() {
        None => Ok(true),
        Some(OscType::Float(v)) => Ok(*v != 0.0),
        Some(OscType::Double(v)) => Ok(*v != 0.0),
        Some(OscType::Int(v)) => Ok(*v != 0),
        Some(OscType::Long(v)) => Ok(*v != 0),
        Some(OscType::Bool(b)) => Ok(*b),
        Some(_) => Err(Reject::Args("none, or a number or bool")),
    }
}

/// The sending thread.
struct Reporter {
    socket: UdpSocket,
    to: SocketAddr,
    control: ShowControl,
    counters: Arc<Counters>,
    shutdown: Arc<AtomicBool>,
}

impl Reporter {
    fn run(self) {
        let mut state: Option<&'static str> = None;
        // Beats count from 1: every beat published after the start goes out.
        let mut beats = 0u64;
        let mut faults_seen = 0u32;
        let mut faults_sent: Vec<(usize, PublishedFault)> = Vec::new();
        let mut bus_fault_sent = false;
        loop {
            // Read the flag first so the last pass sees everything before it.
            let last = self.shutdown.load(Ordering::Acquire);
            // The count before the status, so a fault counted is in the status read.
            let count = self.control.fault_count();
            let st = self.control.status();
            if st.beats > beats {
                let from = (beats + 1).max(st.beats.saturating_sub(MAX_BEATS_PER_POLL - 1));
                for b in from..=st.beats {
                    let n = i32::try_from(b).unwrap_or(i32::MAX);
                    self.send("/mathdance/beat", vec![OscType::Int(n)]);
                }
                beats = st.beats;
            }
            // Faults before the state they may have caused.
            if count != faults_seen {
                faults_seen = count;
                for f in &st.faults {
                    if !faults_sent.contains(f) {
                        faults_sent.push(*f);
                        let text = match f.1 {
                            PublishedFault::HardwareError(e) => {
                                format!("hardware error status 0x{e:02x}")
                            }
                            PublishedFault::Unresponsive => "not answering".to_string(),
                        };
                        let servo = i32::try_from(f.0).unwrap_or(i32::MAX);
                        self.send(
                            "/mathdance/fault",
                            vec![OscType::Int(servo), OscType::String(text)],
                        );
                    }
                }
                if st.bus_fault && !bus_fault_sent {
                    bus_fault_sent = true;
                    self.send(
                        "/mathdance/fault",
                        vec![OscType::Int(-1), OscType::String("bus fault".into())],
                    );
                }
            }
            let name = crate::state_name(&st);
            if state != Some(name) {
                state = Some(name);
                self.send("/mathdance/state", vec![OscType::String(name.into())]);
            }
            if last {
                break;
            }
            std::thread::sleep(OUT_POLL);
        }
    }

    fn send(&self, addr: &str, args: Vec<OscType>) {
        let packet = OscPacket::Message(OscMessage {
            addr: addr.to_string(),
            args,
        });
        let sent = rosc::encoder::encode(&packet)
            .map_err(|e| e.to_string())
            .and_then(|bytes| {
                self.socket
                    .send_to(&bytes, self.to)
                    .map_err(|e| e.to_string())
            });
        match sent {
            Ok(_) => Counters::bump(&self.counters.sent),
            Err(e) => {
                Counters::bump(&self.counters.send_errors);
                tracing::debug!(to = %self.to, addr, error = %e, "OSC send failed");
            }
        }
    }
}
