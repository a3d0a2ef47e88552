//! Development aid: the online tracker's tempo over a recording, as the `state.csv`
//! `docs/tools/reaction_times.py` scores (`audio_s,tempo_bpm,...`, every 50 ms).
//! `cargo run --release -p music --example tempo_trace -- OUT_DIR file.wav…`
use music::annotated::online_frames;
use music::audio::decode_file;
use std::io::Write;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().ok_or("usage: OUT_DIR file.wav…")?);
    for wav in args {
        let path = std::path::PathBuf::from(&wav);
        let frames = online_frames(&decode_file(&path)?)?;
        let stem = path
            .file_stem()
            .ok_or("no file name")?
            .to_string_lossy()
            .to_string();
        let dir = out.join(&stem);
        std::fs::create_dir_all(&dir)?;
        let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("state.csv"))?);
        writeln!(f, "audio_s,tempo_bpm,confidence,delay_s,state,beats,frames")?;
        let mut next = 0.0f64;
        for fr in &frames {
            let t = fr.end_s();
            if t + 1e-9 < next {
                continue;
            }
            next = t + 0.05;
            let tempo = if fr.beat.tempo_bpm > 0.0 {
                format!("{:.2}", fr.beat.tempo_bpm)
            } else {
                String::new()
            };
            writeln!(f, "{t:.3},{tempo},{:.3},0,dancing,0,0", fr.beat.confidence)?;
        }
    }
    Ok(())
}
