//! `mathdance`: make a robot dance to music.
//!
//! The binary owns the command line, the threads, the clocks and every message a user
//! reads; the geometry lives in `retarget` and the learned models in `model`.

mod commands;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Make a servo robot or puppet rig dance to music, live or from a recorded track.
#[derive(Parser, Debug)]
#[command(name = "mathdance", version, about, long_about = None)]
struct Cli {
    /// Show tracing logs (-v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,

    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Rig files: `rig check FILE [--json]` validates a rig and prints its servos.
    Rig(commands::rig::Args),
    /// Retarget a motion clip onto a rig and write servo angles as CSV.
    Retarget(commands::retarget::Args),
    /// Talk to a servo bus directly (scan).
    Bus(commands::bus::Args),
    /// Run emulated XL430 servos for a rig on a pseudo-terminal.
    SimBus(commands::sim_bus::Args),
    /// Dataset tools (`data synth`: write the procedural training corpus).
    Data(commands::data::Args),
    /// Measurements criterion cannot make (e.g. output-loop jitter over a long run).
    Bench(commands::bench::Args),
    /// Compute the 30 fps music features of an audio file or a live input.
    Features(commands::features::Args),
    /// Print the tempo and beat times of an audio file as JSON.
    Beats(commands::beats::Args),
    /// List audio input and output devices.
    Devices(commands::devices::Args),
    /// Train a learned stage (tokenizer, …).
    Train(commands::train::Args),
    /// Evaluate a learned stage and print its metrics as JSON.
    Eval(commands::eval::Args),
    /// Play a track and make the rig dance to it in sync (no arguments: the bundled
    /// track, the embedded humanoid20 rig, the simulated bus).
    Replay(commands::replay::Args),
    /// Dance to live music from a microphone (or a file paced in real time), locked to
    /// the beat as it is heard.
    Live(commands::live::Args),
    /// Generate a dance for an audio file offline and write it as .npy, .bvh or .json.
    Generate(commands::generate::Args),
    /// Quantize a model folder's generator weights to GGUF (q8_0 or q4k).
    Quantize(commands::quantize::Args),
}

fn init_tracing(verbose: u8) {
    let level = match verbose {
        // symphonia logs its probe failures as errors; ours already names the file.
        0 => "warn,symphonia_core=off,symphonia=off",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_tracing(cli.verbose);
    let result: anyhow::Result<()> = match cli.command {
        Command::Rig(args) => commands::rig::run(args),
        Command::Retarget(args) => commands::retarget::run(args),
        Command::Bus(args) => commands::bus::run(args),
        Command::SimBus(args) => commands::sim_bus::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Data(args) => commands::data::run(args),
        Command::Features(args) => commands::features::run(args),
        Command::Beats(args) => commands::beats::run(args),
        Command::Devices(args) => commands::devices::run(args),
        Command::Train(args) => commands::train::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Replay(args) => commands::replay::run(args, cli.verbose),
        Command::Live(args) => commands::live::run(args, cli.verbose),
        Command::Generate(args) => commands::generate::run(args),
        Command::Quantize(args) => commands::quantize::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("mathdance: error: {}", one_line(&err));
            let code = err.downcast_ref::<commands::Exit>().map_or(1, |e| e.code);
            ExitCode::from(code)
        }
    }
}

/// The error as one line: the outermost context, then each cause after a colon (every
/// error prints only its own part; the chain supplies the rest).
fn one_line(err: &anyhow::Error) -> String {
    format!("{err:#}").replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[derive(Debug, thiserror::Error)]
    #[error("clip.npy")]
    struct Wrapping {
        #[source]
        source: std::io::Error,
    }

    #[test]
    fn each_cause_is_printed_once_on_one_line() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let err = anyhow::Error::new(Wrapping { source: io }).context("cannot load motion");
        assert_eq!(one_line(&err), "cannot load motion: clip.npy: no such file");
    }

    #[test]
    fn distinct_causes_are_all_kept_on_one_line() {
        let err = anyhow::anyhow!("bad value\non two lines")
            .context("field speed")
            .context("invalid rig");
        assert_eq!(
            one_line(&err),
            "invalid rig: field speed: bad value on two lines"
        );
    }
}
