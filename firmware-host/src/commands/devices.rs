//! `mathdance devices`: the audio input and output devices cpal can see.

use driver::audio::list_devices;

/// List audio input and output devices.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let devices = list_devices()?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&devices)?);
        return Ok(());
    }
    if devices.is_empty() {
        println!("no audio devices found");
    }
    for d in &devices {
        let dir = match (d.input, d.output) {
            (true, true) => "in/out",
            (true, false) => "in",
            (false, true) => "out",
            (false, false) => "-",
        };
        let cfg = d
            .default_input
            .as_deref()
            .or(d.default_output.as_deref())
            .unwrap_or("");
        println!("{dir:7} {:40} {:30} {cfg}", d.id, d.name);
    }
    Ok(())
}
