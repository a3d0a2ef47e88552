//! Motion generation on its own thread, running ahead of the playhead.
//!
//! A [`MotionWorker`] runs a generation job (the model's streaming generator, or a
//! precomputed clip cut into chunks) on a worker thread. The job hands frames to an
//! [`Emitter`] in chunks; the chunks go through a bounded queue, so the job runs at most
//! `ahead_chunks` chunks ahead of whoever consumes them, and it blocks there — never the
//! consumer, which only ever polls with a timeout. Dropping the worker closes the queue:
//! the job's next [`Emitter::emit`] returns [`Stopped`] and the job ends.

use crate::output::{ControlFollower, ShowControl};
use model::beatlock::WarpConfig;
use model::pipeline::{load_model, PipelineError, TrackStream};
use nets::dance::GenerateOptions;
use retarget::error::one_line;
use retarget::FRAME_DIMS;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The consumer has gone away; the job should return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the motion consumer has stopped")]
pub struct Stopped;

/// A job's failure, as text (model errors are not `Send` in general).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct JobError(pub String);

impl From<Stopped> for JobError {
    fn from(s: Stopped) -> Self {
        JobError(s.to_string())
    }
}

enum Msg {
    Frames(Vec<f32>),
    Failed(String),
}

/// The job's end of the queue: hands over frames (each [`FRAME_DIMS`] floats) in order.
pub struct Emitter {
    tx: SyncSender<Msg>,
    frames: usize,
}

impl Emitter {
    /// Queues a chunk of whole frames (blocks while the queue is full). An empty chunk
    /// is ignored. Returns [`Stopped`] when the consumer has gone.
    pub fn emit(&mut self, frames: Vec<f32>) -> Result<(), Stopped> {
        if frames.is_empty() {
            return Ok(());
        }
        debug_assert_eq!(frames.len() % FRAME_DIMS, 0, "whole frames only");
        self.frames += frames.len() / FRAME_DIMS;
        self.tx.send(Msg::Frames(frames)).map_err(|_| Stopped)
    }

    /// Frames emitted so far.
    pub fn frames_emitted(&self) -> usize {
        self.frames
    }
}

/// What [`MotionWorker::next_frame`] found.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// One frame of [`FRAME_DIMS`] floats.
    Frame(Vec<f32>),
    /// Nothing yet (the job is still working).
    Pending,
    /// The job finished; every frame has been taken.
    Done,
}

/// A generation job on its own thread (see the module docs).
pub struct MotionWorker {
    rx: Option<Receiver<Msg>>,
    buffered: VecDeque<Vec<f32>>,
    /// Offset into the front chunk, frames.
    front_at: usize,
    buffered_frames: usize,
    taken: usize,
    done: bool,
    /// The job's error, reported once the frames before it have been taken.
    failed: Option<String>,
    thread: Option<JoinHandle<()>>,
    started: Instant,
    first_frame_after: Option<Duration>,
}

impl MotionWorker {
    /// Starts `job` on a thread named `name`; it may run `ahead_chunks` chunks ahead.
    pub fn spawn<F>(name: &str, ahead_chunks: usize, job: F) -> Result<Self, std::io::Error>
    where
        F: FnOnce(&mut Emitter) -> Result<(), JobError> + Send + 'static,
    {
        let (tx, rx) = sync_channel(ahead_chunks.max(1));
        let thread = std::thread::Builder::new()
            .name(name.to_string())
            .spawn(move || {
                let mut em = Emitter {
                    tx: tx.clone(),
                    frames: 0,
                };
                if let Err(e) = job(&mut em) {
                    // The consumer may be gone already; nothing else to tell.
                    let _ = tx.send(Msg::Failed(e.0));
                }
            })?;
        Ok(Self {
            rx: Some(rx),
            buffered: VecDeque::new(),
            front_at: 0,
            buffered_frames: 0,
            taken: 0,
            done: false,
            failed: None,
            thread: Some(thread),
            started: Instant::now(),
            first_frame_after: None,
        })
    }

    /// Waits up to `timeout` for one message from the job.
    fn pull(&mut self, timeout: Duration) {
        let Some(rx) = &self.rx else {
            return;
        };
        let msg = if timeout.is_zero() {
            match rx.try_recv() {
                Ok(m) => Some(m),
                Err(std::sync::mpsc::TryRecvError::Empty) => None,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    self.done = true;
                    None
                }
            }
        } else {
            match rx.recv_timeout(timeout) {
                Ok(m) => Some(m),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => {
                    self.done = true;
                    None
                }
            }
        };
        match msg {
            Some(Msg::Frames(f)) => {
                if self.first_frame_after.is_none() {
                    self.first_frame_after = Some(self.started.elapsed());
                }
                self.buffered_frames += f.len() / FRAME_DIMS;
                self.buffered.push_back(f);
            }
            Some(Msg::Failed(e)) => {
                self.done = true;
                self.failed = Some(e);
            }
            None => {}
        }
    }

    /// The job's error once every frame before it has been taken.
    fn end(&mut self) -> Result<Next, JobError> {
        match self.failed.take() {
            Some(e) => Err(JobError(e)),
            None => Ok(Next::Done),
        }
    }

    /// Blocks until at least `frames` frames are buffered, the job ends, or `timeout`
    /// passes; returns the frames buffered. `Err` when the job failed before giving any.
    pub fn prefetch(&mut self, frames: usize, timeout: Duration) -> Result<usize, JobError> {
        let deadline = Instant::now() + timeout;
        while self.buffered_frames < frames && !self.done {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            self.pull(left.min(Duration::from_millis(50)));
        }
        if self.buffered_frames == 0 {
            if let Some(e) = self.failed.take() {
                return Err(JobError(e));
            }
        }
        Ok(self.buffered_frames)
    }

    /// The next frame, waiting up to `timeout` for the job when none is buffered.
    pub fn next_frame(&mut self, timeout: Duration) -> Result<Next, JobError> {
        if self.buffered_frames == 0 {
            if self.done {
                return self.end();
            }
            self.pull(timeout);
            if self.buffered_frames == 0 {
                return if self.done {
                    self.end()
                } else {
                    Ok(Next::Pending)
                };
            }
        } else if !self.done {
            // Keep the queue moving so the job is not held up by a full channel.
            self.pull(Duration::ZERO);
        }
        let Some(front) = self.buffered.front() else {
            return Ok(Next::Pending); // unreachable: buffered_frames > 0
        };
        let start = self.front_at * FRAME_DIMS;
        let frame = front[start..start + FRAME_DIMS].to_vec();
        self.front_at += 1;
        if self.front_at * FRAME_DIMS >= front.len() {
            self.buffered.pop_front();
            self.front_at = 0;
        }
        self.buffered_frames -= 1;
        self.taken += 1;
        Ok(Next::Frame(frame))
    }

    /// Frames handed out so far.
    pub fn frames_taken(&self) -> usize {
        self.taken
    }

    /// Frames generated but not yet taken.
    pub fn frames_buffered(&self) -> usize {
        self.buffered_frames
    }

    /// How long after the spawn the first frame arrived (`None` before it has).
    pub fn first_frame_after(&self) -> Option<Duration> {
        self.first_frame_after
    }
}

impl Drop for MotionWorker {
    fn drop(&mut self) {
        // Closing the receiver makes the job's next emit fail, so it ends promptly.
        self.rx = None;
        self.buffered.clear();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A job that emits a precomputed clip (`frames × FRAME_DIMS` floats) in chunks of
/// `chunk_frames`.
pub fn clip_job(
    data: Vec<f32>,
    chunk_frames: usize,
) -> impl FnOnce(&mut Emitter) -> Result<(), JobError> + Send + 'static {
    move |em: &mut Emitter| {
        for c in data.chunks(chunk_frames.max(1) * FRAME_DIMS) {
            em.emit(c.to_vec())?;
        }
        Ok(())
    }
}

/// A job that streams a track's dance from the model in `model_dir` (the embedded
/// default when `None`), loaded on the worker thread so a load error arrives through
/// [`MotionWorker::prefetch`] before the bus is opened: `frames` frames to the music
/// `features` (row-major, one row a frame), beat-locked when `beat_lock` is given
/// ([`model::pipeline::TrackStream`]). Fed one token at a time as fast as the queue
/// takes it, so it runs ahead of the playhead. With a `control` channel, its accent is
/// applied to the lock before every token (so a change reaches the frames not yet
/// generated: keep the worker's queue short for it to be felt soon), and so is a genre
/// the operator asks for.
pub fn dance_job(
    model_dir: Option<PathBuf>,
    features: Vec<f32>,
    frames: usize,
    opts: GenerateOptions,
    beat_lock: Option<(WarpConfig, Vec<f64>)>,
    control: Option<ShowControl>,
) -> impl FnOnce(&mut Emitter) -> Result<(), JobError> + Send + 'static {
    move |em: &mut Emitter| {
        let fail = |e: PipelineError| JobError(one_line(&e));
        let model = load_model(model_dir.as_deref()).map_err(fail)?;
        let mut stream =
            TrackStream::new(&model, &features, frames, &opts, beat_lock).map_err(fail)?;
        let mut follower = ControlFollower::new(opts.genre);
        loop {
            if let Some(c) = control.as_ref() {
                let change = follower.changes(c);
                if let Some((pulse, sharpness)) = change.pulse {
                    stream.set_pulse(pulse, sharpness);
                }
                if let Some(g) = change.genre {
                    stream.set_genre(g).map_err(fail)?;
                }
            }
            let Some(chunk) = stream.next_chunk().map_err(fail)? else {
                break;
            };
            em.emit(chunk)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(n: usize, base: f32) -> Vec<f32> {
        (0..n * FRAME_DIMS).map(|i| base + i as f32).collect()
    }

    #[test]
    fn frames_come_out_in_order_across_chunks() {
        let data = frames(10, 0.0);
        let mut w = MotionWorker::spawn("t", 2, clip_job(data.clone(), 3)).unwrap();
        let mut got = Vec::new();
        loop {
            match w.next_frame(Duration::from_secs(5)).unwrap() {
                Next::Frame(f) => got.extend(f),
                Next::Pending => continue,
                Next::Done => break,
            }
        }
        assert_eq!(got, data);
        assert_eq!(w.frames_taken(), 10);
    }

    #[test]
    fn a_failing_job_reports_its_error_after_its_frames() {
        let mut w = MotionWorker::spawn("t", 4, |em: &mut Emitter| {
            em.emit(frames(2, 0.0))?;
            Err(JobError("model exploded".into()))
        })
        .unwrap();
        assert_eq!(w.prefetch(2, Duration::from_secs(5)).unwrap(), 2);
        let mut n = 0;
        let err = loop {
            match w.next_frame(Duration::from_secs(5)) {
                Ok(Next::Frame(_)) => n += 1,
                Ok(Next::Pending) => continue,
                Ok(Next::Done) => panic!("error lost"),
                Err(e) => break e,
            }
        };
        assert_eq!(n, 2);
        assert_eq!(err.0, "model exploded");
    }

    #[test]
    fn dropping_the_worker_stops_a_job_blocked_on_a_full_queue() {
        let w = MotionWorker::spawn("t", 1, |em: &mut Emitter| loop {
            em.emit(frames(1, 0.0))?;
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(20));
        drop(w); // joins: would hang if the job could not notice
    }
}
