//! Telemetry CSV: one row per tick, written on its own thread so the loop never waits
//! on a disk.
//!
//! Columns: `t_s` (loop clock time of the tick), then for each servo `cmd:<name>` (the
//! command sent, degrees) and `pos:<name>` (present position read back, degrees; empty on
//! ticks without a read, `NaN` when the servo did not answer), then the bus's own columns
//! if it has any (the physics rig: `trunk_tilt_deg`, `base_height_m`, `foot_slip_m`,
//! `base_turn_deg`, `self_contacts`, `torque_saturated`, `cop_margin_mm`, `com_margin_mm`).

use super::frames::MAX_SERVOS;
use crate::bus::sim::MAX_PLANT_COLUMNS;
use heapless::Vec as HVec;
use std::io::{self, Write};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;

/// One tick's telemetry, fixed-size so queueing it never allocates.
#[derive(Debug, Clone)]
pub(crate) struct Row {
    pub t_s: f64,
    pub cmd: HVec<f32, MAX_SERVOS>,
    pub pos: HVec<f32, MAX_SERVOS>,
    /// Whether `pos` was read this tick.
    pub pos_read: bool,
    /// The bus's extra columns (empty for most buses).
    pub extra: HVec<f32, MAX_PLANT_COLUMNS>,
}

/// The loop's end of the telemetry queue.
pub(crate) struct TelemetrySink {
    tx: Option<SyncSender<Row>>,
    thread: Option<JoinHandle<io::Result<()>>>,
    pub dropped: u64,
}

/// Rows buffered between the loop and the writer (about 20 s at 200 Hz).
const QUEUE_ROWS: usize = 4096;

impl TelemetrySink {
    /// No telemetry.
    pub fn none() -> Self {
        Self {
            tx: None,
            thread: None,
            dropped: 0,
        }
    }

    /// Writes the header now (so a bad path fails before the loop starts) and starts
    /// the writer thread.
    pub fn start(
        mut w: Box<dyn Write + Send>,
        names: &[String],
        extra: &[&str],
    ) -> io::Result<Self> {
        write!(w, "t_s")?;
        for n in names {
            write!(w, ",cmd:{n},pos:{n}")?;
        }
        for e in extra.iter().take(MAX_PLANT_COLUMNS) {
            write!(w, ",{e}")?;
        }
        writeln!(w)?;
        let (tx, rx) = sync_channel::<Row>(QUEUE_ROWS);
        let thread = std::thread::Builder::new()
            .name("mathdance-telemetry".into())
            .spawn(move || write_rows(w, rx))?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            dropped: 0,
        })
    }

    /// Whether rows are wanted at all.
    pub fn enabled(&self) -> bool {
        self.tx.is_some()
    }

    /// Queues a row without blocking; a full queue drops it (counted).
    pub fn push(&mut self, row: Row) {
        if let Some(tx) = &self.tx {
            match tx.try_send(row) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => self.dropped += 1,
                Err(TrySendError::Disconnected(_)) => {
                    // The writer died; its error is collected in `finish`.
                    self.dropped += 1;
                }
            }
        }
    }

    /// Closes the queue, waits for the writer to flush, returns its error if any.
    pub fn finish(&mut self) -> Option<String> {
        self.tx = None;
        let t = self.thread.take()?;
        match t.join() {
            Ok(Ok(())) => None,
            Ok(Err(e)) => Some(e.to_string()),
            Err(_) => Some("telemetry writer thread panicked".into()),
        }
    }
}

fn write_rows(w: Box<dyn Write + Send>, rx: Receiver<Row>) -> io::Result<()> {
    let mut w = io::BufWriter::new(w);
    for row in rx {
        write!(w, "{}", row.t_s)?;
        for (i, c) in row.cmd.iter().enumerate() {
            write!(w, ",{c}")?;
            match (row.pos_read, row.pos.get(i)) {
                (true, Some(p)) if p.is_nan() => write!(w, ",NaN")?,
                (true, Some(p)) => write!(w, ",{p}")?,
                _ => write!(w, ",")?,
            }
        }
        for e in &row.extra {
            write!(w, ",{e}")?;
        }
        writeln!(w)?;
    }
    w.flush()
}
