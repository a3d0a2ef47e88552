//! Ctrl-C / SIGTERM / SIGHUP → one shared stop flag.
//!
//! The output loop polls the flag every tick and soft-stops (ease to rest, torque off)
//! when it is set, so an interrupted run never leaves servos stiff in mid-move. The
//! handler can be installed once per process; every caller gets the same flag.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static STOP: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();

/// The signal handler could not be installed.
#[derive(Debug, Clone, thiserror::Error)]
#[error("installing the Ctrl-C/SIGTERM handler: {0}")]
pub struct SignalError(String);

/// The process-wide stop flag, set by Ctrl-C, SIGTERM or SIGHUP (handler installed on
/// the first call).
pub fn stop_flag() -> Result<Arc<AtomicBool>, SignalError> {
    STOP.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        ctrlc::set_handler(move || {
            if f.swap(true, Ordering::AcqRel) {
                // A second signal while stopping: the soft stop is bounded in time, so
                // just let it finish.
            }
        })
        .map(|()| flag)
        .map_err(|e| e.to_string())
    })
    .clone()
    .map_err(SignalError)
}
