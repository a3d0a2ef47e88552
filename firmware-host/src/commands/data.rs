//! `mathdance data …`: dataset tools. `data synth` writes the procedural corpus;
//! `data import` turns folders of real motion capture (BVH) into a corpus; `data accompany`
//! makes music for an imported corpus from each clip's own beats.

use anyhow::Context;
use clap::{Args as ClapArgs, Subcommand};
use corpus::synth::{generate_corpus, CorpusSpec};
use std::path::PathBuf;
use std::time::Instant;

/// Dataset tools.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: DataCommand,
}

#[derive(Subcommand, Debug)]
enum DataCommand {
    /// Write a procedural music + dance corpus (FineDance layout) to train on.
    Synth(SynthArgs),
    /// Import folders of BVH motion capture into a corpus (motion/*.npy, splits.json,
    /// corpus.json with each clip's provenance); some trials of every subject are held out.
    Import(ImportArgs),
    /// Make paired training data from an imported corpus that has no music: find each
    /// clip's beats in its motion and synthesise music on them (motion copied unchanged;
    /// split and provenance kept; how the music was made recorded per clip).
    Accompany(AccompanyArgs),
}

/// `data accompany` options.
#[derive(ClapArgs, Debug)]
struct AccompanyArgs {
    /// The imported corpus (motion/*.npy, splits.json, corpus.json; `data import` writes it).
    #[arg(long = "from", value_name = "REAL_CORPUS")]
    from: PathBuf,
    /// The paired corpus to create (must not exist).
    #[arg(long, value_name = "PAIRED_CORPUS")]
    out: PathBuf,
    /// Seed of the style choice and the music: the same seed gives the same files.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Audio sample rate, Hz.
    #[arg(long, default_value_t = 22_050)]
    sample_rate: u32,
    /// A genre (one of the 16) whose style accompanies every clip, or SUBJECT=GENRE for
    /// the clips of one subject (repeatable); clips not named are styled by tempo.
    #[arg(long, value_name = "[SUBJECT=]GENRE")]
    style: Vec<String>,
}

/// `data import` options.
#[derive(ClapArgs, Debug)]
struct ImportArgs {
    /// A folder of .bvh files (searched recursively; a file's folder is its subject).
    /// Repeat for several folders.
    #[arg(long = "from", value_name = "DIR", required = true)]
    from: Vec<PathBuf>,
    /// The corpus folder to create (must not exist).
    #[arg(long, value_name = "CORPUS")]
    out: PathBuf,
    /// Frame rate to use instead of the files' headers (for mislabelled files).
    #[arg(long)]
    fps: Option<f64>,
    /// Where the files come from, kept in corpus.json.
    #[arg(long, default_value = "unspecified")]
    source: String,
    /// The files' licence, kept in corpus.json and with every clip (required: data of
    /// unknown licence must not train shipped weights).
    #[arg(long)]
    licence: String,
}

/// `data synth` options.
#[derive(ClapArgs, Debug)]
struct SynthArgs {
    /// Output folder (motion/, music/, beats/, genres.json, README.md).
    #[arg(long)]
    out: PathBuf,
    /// Total length to generate, minutes.
    #[arg(long, default_value_t = 120.0)]
    minutes: f32,
    /// Seed: the same seed gives the same files, byte for byte.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Audio sample rate, Hz.
    #[arg(long, default_value_t = 22_050)]
    sample_rate: u32,
    /// Shortest clip, seconds.
    #[arg(long, default_value_t = 30.0)]
    min_clip_s: f32,
    /// Longest clip, seconds.
    #[arg(long, default_value_t = 90.0)]
    max_clip_s: f32,
}

/// Run a `data` subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        DataCommand::Synth(a) => synth(a),
        DataCommand::Import(a) => import(a),
        DataCommand::Accompany(a) => accompany(a),
    }
}

fn accompany(a: AccompanyArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let genre = |name: &str| {
        music::genres::genre_id(name).with_context(|| {
            format!(
                "--style {name}: not one of the 16 genres ({})",
                music::genres::GENRES.join(", ")
            )
        })
    };
    let mut style = None;
    let mut subject_styles = std::collections::BTreeMap::new();
    for s in &a.style {
        match s.split_once('=') {
            Some((subject, name)) => {
                subject_styles.insert(subject.to_string(), genre(name)?);
            }
            None => style = Some(genre(s)?),
        }
    }
    anyhow::ensure!(
        (8_000..=96_000).contains(&a.sample_rate),
        "--sample-rate {}: must be 8000..=96000 Hz",
        a.sample_rate
    );
    let opts = corpus::accompany::AccompanyOptions {
        seed: a.seed,
        sample_rate: a.sample_rate,
        style,
        subject_styles,
    };
    let report = corpus::accompany::accompany_corpus(&a.from, &a.out, &opts, |done, total| {
        tracing::info!(
            "clip {done}/{total} accompanied ({:.1} s elapsed)",
            started.elapsed().as_secs_f64()
        );
    })
    .with_context(|| format!("accompanying {} into {}", a.from.display(), a.out.display()))?;
    let weak = report
        .clips
        .values()
        .filter(|(_, r)| r.pulse == corpus::accompany::Pulse::Weak)
        .count();
    println!(
        "accompanied {} clips ({} with a weak pulse), {:.1} min of music, into {} in {:.1} s",
        report.clips.len(),
        weak,
        report.music_s / 60.0,
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn import(a: ImportArgs) -> anyhow::Result<()> {
    use corpus::dataset::Split;
    let started = Instant::now();
    let opts = corpus::import::ImportOptions {
        source: a.source,
        licence: a.licence,
        fps_override: a.fps,
    };
    let report = corpus::import::import_bvh_folders(&a.from, &a.out, &opts)?;
    let subjects: std::collections::BTreeSet<&str> =
        report.clips.iter().map(|c| c.subject.as_str()).collect();
    eprintln!(
        "imported {} clips of {} subjects into {} in {:.1} s: train {:.2} min, val {:.2} min, test {:.2} min",
        report.clips.len(),
        subjects.len(),
        a.out.display(),
        started.elapsed().as_secs_f64(),
        report.minutes(Split::Train),
        report.minutes(Split::Val),
        report.minutes(Split::Test),
    );
    Ok(())
}

fn synth(a: SynthArgs) -> anyhow::Result<()> {
    let spec = CorpusSpec {
        minutes: a.minutes,
        seed: a.seed,
        sample_rate: a.sample_rate,
        min_clip_s: a.min_clip_s,
        max_clip_s: a.max_clip_s,
    };
    let started = Instant::now();
    let report = generate_corpus(&a.out, &spec, |done, total| {
        tracing::info!(
            "clip {done}/{total} written ({:.1} s elapsed)",
            started.elapsed().as_secs_f64()
        );
    })
    .with_context(|| format!("writing the corpus to {}", a.out.display()))?;
    let secs = started.elapsed().as_secs_f64();
    println!(
        "wrote {} clips, {:.1} min of music and dance, to {} in {:.1} s ({:.0}× real time)",
        report.clips.len(),
        report.total_s / 60.0,
        a.out.display(),
        secs,
        report.total_s / secs.max(1e-9)
    );
    println!(
        "genres: {}; primitives used: {}",
        report.genres.len(),
        report.primitives.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(subcommand)]
        cmd: Cmd,
    }

    #[derive(clap::Subcommand, Debug)]
    enum Cmd {
        Data(Args),
    }

    #[test]
    fn data_synth_writes_the_layout_and_rejects_bad_requests() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("corpus");
        let out_s = out.to_string_lossy().into_owned();
        let argv = [
            "mathdance",
            "data",
            "synth",
            "--out",
            &out_s,
            "--minutes",
            "0.2",
            "--seed",
            "3",
            "--min-clip-s",
            "8",
            "--max-clip-s",
            "8",
        ];
        let Cmd::Data(args) = Cli::try_parse_from(argv).unwrap().cmd;
        run(args).unwrap();
        for sub in ["motion", "music", "beats"] {
            assert!(
                std::fs::read_dir(out.join(sub)).unwrap().count() >= 1,
                "{sub}"
            );
        }
        assert!(out.join("genres.json").is_file() && out.join("README.md").is_file());
        let argv = [
            "mathdance",
            "data",
            "synth",
            "--out",
            &out_s,
            "--minutes",
            "0",
        ];
        let Cmd::Data(args) = Cli::try_parse_from(argv).unwrap().cmd;
        let err = run(args).unwrap_err();
        assert!(format!("{err:#}").contains("minutes"), "{err:#}");
    }

    #[test]
    fn data_accompany_names_the_file_when_the_input_is_not_an_imported_corpus() {
        let dir = tempfile::tempdir().unwrap();
        let from = dir.path().join("nothing_here");
        std::fs::create_dir_all(&from).unwrap();
        let out = dir.path().join("paired");
        let (from_s, out_s) = (
            from.to_string_lossy().into_owned(),
            out.to_string_lossy().into_owned(),
        );
        let argv = [
            "mathdance",
            "data",
            "accompany",
            "--from",
            &from_s,
            "--out",
            &out_s,
        ];
        let Cmd::Data(args) = Cli::try_parse_from(argv).unwrap().cmd;
        let err = format!("{:#}", run(args).unwrap_err());
        assert!(
            err.contains("nothing_here") && err.contains("motion"),
            "{err}"
        );
        assert!(!err.contains('\n'), "{err}");
        assert!(!out.exists());
        // An existing output is refused before anything is read.
        std::fs::create_dir_all(&out).unwrap();
        let Cmd::Data(args) = Cli::try_parse_from(argv).unwrap().cmd;
        let err = format!("{:#}", run(args).unwrap_err());
        assert!(err.contains("already exists"), "{err}");
        // An unknown style is a usage error naming it.
        let argv = [
            "mathdance",
            "data",
            "accompany",
            "--from",
            &from_s,
            "--out",
            &out_s,
            "--style",
            "Salsa",
        ];
        let Cmd::Data(args) = Cli::try_parse_from(argv).unwrap().cmd;
        let err = format!("{:#}", run(args).unwrap_err());
        assert!(err.contains("Salsa"), "{err}");
    }
}
