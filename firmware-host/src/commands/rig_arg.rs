//! The `--rig` argument every command shares: a rig file, a shipped rig's name
//! (`humanoid20`, `puppet`), or `xl430xN` for N built-in XL430-W250 servos (ids 1..=N,
//! ±90°), handy with the simulator.

use anyhow::Context as _;
use driver::bus::sim::xl430_rig;
use retarget::rig::Rig;
use std::path::Path;

/// Loads the rig `arg` names.
pub fn load_rig(arg: &str) -> anyhow::Result<Rig> {
    let path = Path::new(arg);
    if !path.exists() {
        if let Some(n) = arg.strip_prefix("xl430x") {
            let n: usize = n
                .parse()
                .ok()
                .filter(|n| (1..=252).contains(n))
                .with_context(|| format!("built-in rig `{arg}`: N must be 1..=252"))?;
            return Ok(xl430_rig(n));
        }
    }
    // RigError already names the file or the name.
    Ok(Rig::open(arg)?)
}
