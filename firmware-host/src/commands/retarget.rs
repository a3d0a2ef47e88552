//! `mathdance retarget [MOTION] --rig FILE -o angles.csv [--fps N]`: SMPL motion (`.npy`,
//! `.npz`, `.bvh`) → servo angles (degrees, limits applied) as CSV. Without MOTION it
//! retargets the embedded demo dance (procedural, seed 0).

use anyhow::Context;
use retarget::mapping::Retargeter;
use retarget::Skeleton;
use std::path::PathBuf;

/// Retarget a motion clip onto a rig and write servo angles as CSV.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Motion file: `.npy` (T×147, or FineDance T×315), `.npz` (AMASS) or `.bvh`.
    /// Default: the embedded 20 s demo dance (procedural, seed 0).
    motion: Option<PathBuf>,
    /// Rig: a file (`.toml` or bare `.urdf`) or a shipped rig's name.
    #[arg(long, default_value = super::model_arg::DEFAULT_RIG)]
    rig: String,
    /// Output CSV (`t_s,<servo names>`, degrees).
    #[arg(short, long)]
    output: PathBuf,
    /// Output frame rate (the motion is resampled; default: the motion's own, 30).
    #[arg(long)]
    fps: Option<f32>,
}

/// Length of the embedded demo dance, seconds.
const DEMO_SECONDS: f32 = 20.0;

/// Run `retarget`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = super::rig_arg::load_rig(&args.rig).context("invalid rig")?;
    let (mut motion, source) = match &args.motion {
        Some(path) => (
            retarget::load_motion(path).context("cannot load motion")?,
            path.display().to_string(),
        ),
        None => (
            corpus::synth::demo_clip(DEMO_SECONDS, 0)
                .context("cannot synthesise the demo dance")?
                .dance
                .motion,
            "the embedded demo dance".to_string(),
        ),
    };
    if let Some(fps) = args.fps {
        if !(fps.is_finite() && (1.0..=1000.0).contains(&fps)) {
            anyhow::bail!("--fps {fps}: must be within 1..=1000");
        }
        motion = motion.resample(fps);
    }
    if motion.num_frames() == 0 {
        anyhow::bail!("{source}: the motion has no frames");
    }
    let mut r = Retargeter::try_new(&rig, &Skeleton::smpl_neutral())?;
    let angles = r.motion_deg(&motion);
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create directory", dir.display()))?;
    }
    let file = std::fs::File::create(&args.output)
        .with_context(|| format!("{}: cannot create", args.output.display()))?;
    angles
        .write_csv(std::io::BufWriter::new(file))
        .with_context(|| format!("{}: cannot write", args.output.display()))?;
    let per = r.limb_direction_errors(&motion, &angles);
    let mean = if per.is_empty() {
        0.0
    } else {
        per.iter().map(|(_, e)| e).sum::<f32>() / per.len() as f32
    };
    eprintln!(
        "{source}: wrote {} frames x {} servos at {} fps to {}; mean limb-direction error {mean:.2} deg",
        angles.num_frames(),
        angles.names.len(),
        angles.fps,
        args.output.display()
    );
    Ok(())
}
