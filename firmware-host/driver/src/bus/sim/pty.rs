//! Serves a [`SimDevice`](super::SimDevice) on a pseudo-terminal, so any Dynamixel client (ours, the
//! ROBOTIS SDK, Dynamixel Wizard under Wine…) can open the link path as a serial port.
//!
//! The server keeps `link` a symlink to the PTY's slave side. Replies are written when
//! the simulated bus would have them complete (return delay + wire time after the
//! instruction). The `unplug` fault closes the PTY and removes the link; when the window
//! ends a fresh PTY appears under the same link, as a USB adapter re-enumerating would.

use super::{lock, SharedDevice};
use crate::bus::BusError;
use serial2::SerialPort;
use std::io::ErrorKind;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the server wakes to check for stop and unplug when idle.
const POLL: Duration = Duration::from_millis(5);

/// A running PTY server; dropping it stops the thread and removes the link.
pub struct PtyServer {
    link: PathBuf,
    device: SharedDevice,
    stop: Arc<AtomicBool>,
    plug_events: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for PtyServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PtyServer")
            .field("link", &self.link)
            .finish()
    }
}

struct Pty {
    master: SerialPort,
    _slave: SerialPort,
}

fn port_err(link: &Path, what: &str, e: std::io::Error) -> BusError {
    BusError::Port {
        port: link.display().to_string(),
        message: format!("{what}: {e}"),
    }
}

/// Points `link` at `target`, replacing an old symlink but never a real file.
fn make_link(link: &Path, target: &Path) -> Result<(), BusError> {
    match std::fs::symlink_metadata(link) {
        Ok(m) if m.file_type().is_symlink() => {
            std::fs::remove_file(link).map_err(|e| port_err(link, "removing the old link", e))?
        }
        Ok(_) => {
            return Err(BusError::Port {
                port: link.display().to_string(),
                message: "exists and is not a symlink; refusing to replace it".into(),
            })
        }
        Err(_) => {}
    }
    std::os::unix::fs::symlink(target, link).map_err(|e| port_err(link, "creating the link", e))
}

fn remove_link(link: &Path) {
    if std::fs::symlink_metadata(link).is_ok_and(|m| m.file_type().is_symlink()) {
        let _ = std::fs::remove_file(link);
    }
}

fn open_pty(link: &Path) -> Result<Pty, BusError> {
    let (mut master, slave) =
        SerialPort::pair().map_err(|e| port_err(link, "opening a pseudo-terminal", e))?;
    master
        .set_read_timeout(POLL)
        .map_err(|e| port_err(link, "configuring the pseudo-terminal", e))?;
    let slave_path = std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd()))
        .map_err(|e| port_err(link, "finding the pseudo-terminal's name", e))?;
    make_link(link, &slave_path)?;
    Ok(Pty {
        master,
        _slave: slave,
    })
}

impl PtyServer {
    /// Creates the PTY, points `link` at it and starts serving `device`.
    pub fn start(device: SharedDevice, link: &Path) -> Result<Self, BusError> {
        let first = open_pty(link)?;
        let stop = Arc::new(AtomicBool::new(false));
        let plug_events = Arc::new(AtomicU64::new(0));
        let thread = {
            let (device, stop, link, plug_events) = (
                device.clone(),
                stop.clone(),
                link.to_path_buf(),
                plug_events.clone(),
            );
            std::thread::Builder::new()
                .name("sim-bus-pty".into())
                .spawn(move || serve(device, first, &link, &stop, &plug_events))
                .map_err(|e| BusError::Protocol(format!("starting the PTY thread: {e}")))?
        };
        Ok(Self {
            link: link.to_path_buf(),
            device,
            stop,
            plug_events,
            thread: Some(thread),
        })
    }

    /// The symlink clients open.
    pub fn link(&self) -> &Path {
        &self.link
    }

    /// The simulated servos behind the PTY.
    pub fn device(&self) -> &SharedDevice {
        &self.device
    }

    /// How many times the port vanished and came back (the `unplug` fault).
    pub fn replug_count(&self) -> u64 {
        self.plug_events.load(Ordering::Acquire)
    }

    /// Whether the serving thread is still alive.
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops serving and removes the link.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        remove_link(&self.link);
    }
}

impl Drop for PtyServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn serve(
    device: SharedDevice,
    first: Pty,
    link: &Path,
    stop: &AtomicBool,
    plug_events: &AtomicU64,
) {
    let clock = lock(&device).clock().clone();
    let mut pty = Some(first);
    let mut buf = vec![0u8; 4096];
    while !stop.load(Ordering::Acquire) {
        let unplugged = lock(&device).unplugged();
        if unplugged {
            if pty.take().is_some() {
                tracing::info!(link = %link.display(), "sim-bus: port unplugged");
                remove_link(link);
            }
            std::thread::sleep(POLL);
            continue;
        }
        let Some(p) = pty.as_mut() else {
            match open_pty(link) {
                Ok(p) => {
                    tracing::info!(link = %link.display(), "sim-bus: port back");
                    plug_events.fetch_add(1, Ordering::AcqRel);
                    pty = Some(p);
                }
                Err(e) => {
                    tracing::warn!("sim-bus: cannot re-create the port: {e}");
                    std::thread::sleep(POLL);
                }
            }
            continue;
        };
        let n = match p.master.read(&mut buf) {
            Ok(0) => continue,
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => continue,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) => {
                tracing::warn!("sim-bus: reading the pseudo-terminal: {e}");
                std::thread::sleep(POLL);
                continue;
            }
        };
        let (replies, t_done) = {
            let mut d = lock(&device);
            let t_done = clock.now_s() + d.wire_s(n);
            (d.receive(&buf[..n]), t_done)
        };
        for r in replies {
            clock.sleep_until(t_done + r.done_after_s);
            if let Err(e) = p.master.write_all(&r.bytes) {
                tracing::warn!("sim-bus: writing the pseudo-terminal: {e}");
                break;
            }
        }
    }
    drop(pty);
}
