//! alsa-lib's error messages, through `tracing` instead of raw stderr lines.
//!
//! Without this, every failed device lookup on a box with no sound card prints about ten
//! `ALSA lib …` lines before mathdance's own one-line error. The handler is installed once,
//! before the first use of the audio host; the messages are kept at `debug` level under the
//! `alsa` target (`RUST_LOG=alsa=debug` shows them).

#[cfg(target_os = "linux")]
mod linux {
    use std::ffi::{c_char, c_int, CStr};
    use std::sync::Once;

    extern "C" {
        fn mathdance_alsa_route_errors() -> c_int;
    }

    /// Called by the C shim with one formatted alsa-lib message.
    ///
    /// # Safety
    /// The C shim passes valid NUL-terminated strings that live for the call.
    #[no_mangle]
    unsafe extern "C" fn mathdance_alsa_message(
        file: *const c_char,
        line: c_int,
        function: *const c_char,
        err: c_int,
        message: *const c_char,
    ) {
        let text = |p: *const c_char| {
            if p.is_null() {
                std::borrow::Cow::Borrowed("?")
            } else {
                // SAFETY: non-null, NUL-terminated, valid for this call (see above).
                unsafe { CStr::from_ptr(p) }.to_string_lossy()
            }
        };
        tracing::debug!(
            target: "alsa",
            "{}:{} ({}) {}{}",
            text(file),
            line,
            text(function),
            text(message),
            if err != 0 { format!(" (error {err})") } else { String::new() }
        );
    }

    static INSTALL: Once = Once::new();

    /// Installs the handler (once per process).
    pub fn route_alsa_errors() {
        INSTALL.call_once(|| {
            // SAFETY: sets a process-wide function pointer in alsa-lib; the handler it
            // points to is static and only formats and forwards text.
            let rc = unsafe { mathdance_alsa_route_errors() };
            if rc != 0 {
                tracing::debug!(target: "alsa", "could not install the ALSA error handler ({rc})");
            }
        });
    }
}

#[cfg(target_os = "linux")]
pub use linux::route_alsa_errors;

/// Nothing to route where cpal does not use ALSA.
#[cfg(not(target_os = "linux"))]
pub fn route_alsa_errors() {}
