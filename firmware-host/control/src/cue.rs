//! The set list: the tracks named on the command line, which one the operator chose, and
//! the start of the show.
//!
//! A show given several tracks waits for the operator: a surface picks a track by its
//! index in the list ([`Cue::choose`]) and starts the show ([`Cue::start`]). Only
//! indices into the list given at start are accepted, so no control ever names a file.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A choice outside the set list.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("track {index}: the set list has {len} track(s) (0..{len})")]
pub struct CueError {
    /// The index asked for.
    pub index: usize,
    /// The number of tracks.
    pub len: usize,
}

#[derive(Debug)]
struct Inner {
    names: Vec<String>,
    chosen: AtomicUsize,
    started: AtomicBool,
    waits: bool,
}

/// The set list of one run (see the module docs). Clones share it.
#[derive(Debug, Clone)]
pub struct Cue {
    inner: Arc<Inner>,
}

impl Cue {
    /// A set list of `names` (what the page shows; the caller keeps the paths). With more
    /// than one track the show waits for [`Cue::start`]; with one it is started already.
    pub fn new(names: Vec<String>) -> Self {
        let waits = names.len() > 1;
        Self {
            inner: Arc::new(Inner {
                names,
                chosen: AtomicUsize::new(0),
                started: AtomicBool::new(!waits),
                waits,
            }),
        }
    }

    /// The tracks' names, in order.
    pub fn names(&self) -> &[String] {
        &self.inner.names
    }

    /// The track chosen (index into [`Cue::names`]).
    pub fn chosen(&self) -> usize {
        self.inner.chosen.load(Ordering::Acquire)
    }

    /// Whether the show has started (or never waited).
    pub fn started(&self) -> bool {
        self.inner.started.load(Ordering::Acquire)
    }

    /// Whether this set list made the show wait for a start.
    pub fn waits(&self) -> bool {
        self.inner.waits
    }

    /// Chooses the track to play; refused once the show has started, or outside the list.
    pub fn choose(&self, index: usize) -> Result<(), CueError> {
        let len = self.inner.names.len();
        if index >= len || self.started() {
            return Err(CueError { index, len });
        }
        self.inner.chosen.store(index, Ordering::Release);
        Ok(())
    }

    /// Starts the show with the chosen track (no effect once started).
    pub fn start(&self) {
        self.inner.started.store(true, Ordering::Release);
    }

    /// Blocks until the show is started or `give_up()` says to stop waiting (polled every
    /// 20 ms); returns whether it was started.
    pub fn wait_start(&self, give_up: &dyn Fn() -> bool) -> bool {
        loop {
            if self.started() {
                return true;
            }
            if give_up() {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_tracks_in_the_list_can_be_chosen_and_only_before_the_start() {
        let c = Cue::new(vec!["a.wav".into(), "b.wav".into()]);
        assert!(c.waits() && !c.started());
        assert_eq!(c.choose(2), Err(CueError { index: 2, len: 2 }));
        c.choose(1).unwrap();
        assert_eq!(c.chosen(), 1);
        c.start();
        assert!(c.wait_start(&|| false));
        assert!(c.choose(0).is_err());
        assert_eq!(c.chosen(), 1);
        let one = Cue::new(vec!["x".into()]);
        assert!(one.started() && !one.waits());
    }
}
