//! Helpers for the end-to-end tests in `tests/tests/`: locating the `mathdance` binary
//! and the repository's bundled configs.
//!
//! The binary lives in another package, so `CARGO_BIN_EXE_mathdance` is not available
//! here; it is found next to the test executable instead (`target/<profile>/mathdance`),
//! which `cargo test --workspace` builds before running any test.

use std::path::PathBuf;
use std::process::Command;

/// The repository root (the workspace directory), for bundled configs and data.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// Path of the `mathdance` binary of the same build profile as this test.
///
/// Panics with an explanation when it has not been built (tests only).
pub fn mathdance_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>/mathdance
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("test executable sits in target/<profile>/deps");
    let bin = profile_dir.join(format!("mathdance{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: run the suite with `cargo test --workspace` so the binary is built",
        bin.display()
    );
    bin
}

/// A `mathdance` command run from the repository root, as the README runs it.
pub fn mathdance() -> Command {
    let mut cmd = Command::new(mathdance_bin());
    cmd.current_dir(repo_root());
    cmd
}

/// A file shipped inside a crate that cargo has downloaded into its registry source cache
/// (`$CARGO_HOME/registry/src/*/<crate>-<version>/<rel>`), newest version first.
///
/// The tests use this to fetch permissively licensed real data at build time through
/// cargo (a dev-dependency makes cargo download the crate) instead of committing it.
pub fn registry_file(krate: &str, rel: &str) -> Option<PathBuf> {
    let home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))?;
    let mut found: Vec<PathBuf> = std::fs::read_dir(home.join("registry/src"))
        .ok()?
        .flatten()
        .filter_map(|index| std::fs::read_dir(index.path()).ok())
        .flat_map(|d| d.flatten().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix(krate))
                .is_some_and(|rest| rest.starts_with('-'))
        })
        .map(|p| p.join(rel))
        .filter(|p| p.exists())
        .collect();
    found.sort();
    found.pop()
}

pub mod browser;
pub mod telemetry;

/// Writes a steady-tempo drum track (120 BPM, `seconds` long, 22.05 kHz WAV) into `dir`.
pub fn write_test_track(dir: &std::path::Path, seconds: f64) -> PathBuf {
    let (audio, _beats) = music::audio::synth::drum_track(120.0, seconds, 22_050, 0.25);
    let path = dir.join("drums.wav");
    corpus::synth::music::wav::write_wav(&path, &audio.samples, audio.sample_rate)
        .expect("write test track");
    path
}

/// Where Debian's `sonic-pi-samples` puts its CC0 loops (installed by `.ci/setup`).
pub const SONIC_PI_SAMPLES: &str = "/usr/share/sonic-pi/samples";

/// The CC0 Sonic Pi loop `name` (e.g. `loop_tabla`) repeated to `seconds`, written as a
/// WAV into `dir`: a real recorded groove as long as a test needs. Panics with the
/// install hint when the package is missing (tests only).
pub fn write_looped_sample(dir: &std::path::Path, name: &str, seconds: f64) -> PathBuf {
    let src = std::path::Path::new(SONIC_PI_SAMPLES).join(format!("{name}.flac"));
    let audio = music::audio::decode_file(&src).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; install the Debian package sonic-pi-samples (`sudo apt-get install \
             sonic-pi-samples`, or run `.ci/setup`)",
            src.display()
        )
    });
    assert!(!audio.samples.is_empty(), "{} is empty", src.display());
    let want = (seconds * f64::from(audio.sample_rate)).round() as usize;
    let samples: Vec<f32> = audio.samples.iter().copied().cycle().take(want).collect();
    let path = dir.join(format!("{name}_{seconds:.0}s.wav"));
    corpus::synth::music::wav::write_wav(&path, &samples, audio.sample_rate)
        .expect("write looped sample");
    path
}

/// Number of image frames in a GIF file (walks its blocks; panics on a malformed file).
pub fn gif_frame_count(b: &[u8]) -> usize {
    fn skip_sub_blocks(b: &[u8], mut i: usize) -> usize {
        loop {
            let n = b[i] as usize;
            i += 1;
            if n == 0 {
                return i;
            }
            i += n;
        }
    }
    assert_eq!(&b[..3], b"GIF", "not a GIF");
    let mut i = 13;
    let flags = b[10];
    if flags & 0x80 != 0 {
        i += 3 * (1 << ((flags & 7) + 1));
    }
    let mut frames = 0;
    loop {
        match b[i] {
            0x3B => return frames,
            0x21 => i = skip_sub_blocks(b, i + 2),
            0x2C => {
                frames += 1;
                let f = b[i + 9];
                i += 10;
                if f & 0x80 != 0 {
                    i += 3 * (1 << ((f & 7) + 1));
                }
                i = skip_sub_blocks(b, i + 1); // after the LZW minimum code size
            }
            x => panic!("bad GIF block 0x{x:02x} at {i}"),
        }
    }
}

/// Writes a random-init model folder (the edge configs, seed 1) into `dir/model` and
/// returns its path: valid SMPL output, not a dance; for pipeline tests.
pub fn random_model(dir: &std::path::Path) -> PathBuf {
    let cfg = repo_root().join("configs/model/edge.toml");
    let tok = nets::tokenizer::TokenizerConfig::load(&cfg).expect("tokenizer config");
    let gen = nets::generator::GeneratorConfig::load(&cfg).expect("generator config");
    let path = dir.join("model");
    std::fs::create_dir_all(&path).expect("model dir");
    nets::dance::DanceModel::write_random(&path, &tok, &gen, 1).expect("random model");
    path
}
