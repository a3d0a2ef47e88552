//! `Playback` and its `PlaybackClock` without a sound card: a test-only `.asoundrc`
//! (found through `HOME`) defines an output PCM that writes whatever it is given to a
//! raw file (ALSA's `file` plugin over the `null` PCM), as the cpal input smoke test
//! does for capture. The `null` PCM does not pace playback, so the device takes the
//! clip as fast as the callback fills it: this checks the plumbing (device lookup by
//! name, resampling to the device rate, the callback copying the clip to every channel
//! and then silence) and the clock's invariants (it never runs backwards, reaches the
//! end of the clip, and `sleep_until` returns at or after the requested time), not
//! real-time pacing.
//!
//! One test in this binary on purpose: it sets `HOME` for the whole process.

use driver::audio::Playback;
use driver::clock::Clock;
use music::audio::Audio;
use std::time::{Duration, Instant};

#[test]
fn playback_through_an_alsa_file_pcm_plays_the_clip_and_its_clock_advances() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("out.raw");
    let rc = format!(
        "pcm.mdfile_out {{\n type file\n slave.pcm \"null\"\n file \"{}\"\n format \"raw\"\n}}\n\
         pcm.mathdance_out {{\n type plug\n slave {{ pcm \"mdfile_out\" format FLOAT_LE rate 48000 channels 2 }}\n \
         hint {{ show on description \"mathdance test output\" }}\n}}\n",
        raw.display()
    );
    std::fs::write(dir.path().join(".asoundrc"), rc).unwrap();
    // The only test in this binary, so no other thread reads HOME meanwhile.
    std::env::set_var("HOME", dir.path());

    // 0.5 s of a 441 Hz tone at 22.05 kHz: Playback must resample it to 48 kHz.
    let sr = 22_050u32;
    let audio = Audio {
        sample_rate: sr,
        samples: (0..sr / 2)
            .map(|i| 0.5 * (2.0 * std::f32::consts::PI * 441.0 * i as f32 / sr as f32).sin())
            .collect(),
    };
    let play = Playback::start(&audio, Some("mathdance_out")).unwrap();
    let clock = play.clock();
    let t0 = Instant::now();
    let mut last = f64::NEG_INFINITY;
    let mut readings = 0usize;
    while !play.finished() {
        let now = clock.now_s();
        assert!(now >= last - 1e-9, "the playhead went back: {last} → {now}");
        last = now;
        readings += 1;
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the clip never finished: playhead {now:.3} s"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(clock.now_s() >= 0.5 - 1e-6, "{}", clock.now_s());
    // sleep_until on a time already passed returns at once, and never early.
    clock.sleep_until(0.25);
    assert!(clock.now_s() >= 0.25);
    let wall_s = t0.elapsed().as_secs_f64();
    drop(play);

    // The file holds the clip at 48 kHz on both channels (interleaved f32), then silence.
    let bytes = std::fs::read(&raw).unwrap();
    let samples: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let frames: Vec<(f32, f32)> = samples.chunks_exact(2).map(|f| (f[0], f[1])).collect();
    assert!(
        frames.len() >= 24_000,
        "{} frames written for a 0.5 s clip at 48 kHz",
        frames.len()
    );
    assert!(frames.iter().all(|(l, r)| l == r), "channels differ");
    let clip: Vec<f32> = frames[..24_000].iter().map(|f| f.0).collect();
    let rms = (clip.iter().map(|x| x * x).sum::<f32>() / clip.len() as f32).sqrt();
    assert!((rms - 0.5 / 2f32.sqrt()).abs() < 0.02, "clip RMS {rms}");
    // 441 Hz for 0.5 s: 220.5 cycles, 441 zero crossings (the pitch survived resampling).
    let crossings = clip
        .windows(2)
        .filter(|w| (w[0] < 0.0) != (w[1] < 0.0))
        .count();
    assert!(
        (crossings as i64 - 441).abs() <= 3,
        "{crossings} zero crossings"
    );
    let tail = &frames[24_100.min(frames.len())..];
    assert!(
        tail.iter().all(|f| f.0.abs() < 1e-3),
        "not silent after the clip"
    );
    println!(
        "playhead readings {readings}, wall {wall_s:.3} s for 0.5 s of audio, {} frames written",
        frames.len()
    );
}
