//! Builds the one C file the driver needs: the shim that routes alsa-lib's error messages
//! into `tracing` (see `csrc/alsa_log.c`). Linux only, where cpal uses ALSA.

fn main() {
    println!("cargo:rerun-if-changed=csrc/alsa_log.c");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        cc::Build::new()
            .file("csrc/alsa_log.c")
            .warnings(true)
            .compile("mathdance_alsa_log");
    }
}
