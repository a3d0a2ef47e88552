//! Where rigs come from: a file on disk (`.toml`, or a bare `.urdf`), or one of the rigs
//! that ship with mathdance, compiled in and addressable by name from any directory.
//!
//! Every way in goes through one loader ([`Rig::from_source`]); a TOML's `urdf = "…"`
//! reference is resolved against the same source (the file's folder, or the embedded
//! files), so an embedded rig never needs to be written to disk.

use crate::rig::Rig;
use crate::rig_error::RigError;
use crate::rig_toml::parse_rig_toml;
use crate::urdf::Urdf;
use std::path::{Path, PathBuf};

/// A file of a shipped rig: its name under `configs/rigs/` and its text.
type EmbeddedFile = (&'static str, &'static str);

/// Every file under `configs/rigs/`, compiled in.
const EMBEDDED_FILES: [EmbeddedFile; 3] = [
    (
        "humanoid20.toml",
        include_str!("../../configs/rigs/humanoid20.toml"),
    ),
    (
        "humanoid20.urdf",
        include_str!("../../configs/rigs/humanoid20.urdf"),
    ),
    (
        "puppet.toml",
        include_str!("../../configs/rigs/puppet.toml"),
    ),
];

/// The names of the rigs that ship with mathdance (`--rig humanoid20`).
pub const SHIPPED_RIGS: [&str; 2] = ["humanoid20", "puppet"];

/// Where a rig's text comes from.
#[derive(Debug, Clone, Copy)]
pub enum RigSource<'a> {
    /// A `.toml` rig file or a bare `.urdf` on disk; a referenced URDF is read from the
    /// file's folder.
    File(&'a Path),
    /// A shipped rig, by name (one of [`SHIPPED_RIGS`]).
    Shipped(&'a str),
}

impl Rig {
    /// Loads a rig from `source`.
    pub fn from_source(source: RigSource) -> Result<Rig, RigError> {
        match source {
            RigSource::File(path) => Rig::load(path),
            RigSource::Shipped(name) => {
                let file = format!("{name}.toml");
                let text = embedded(&file).ok_or_else(|| RigError::UnknownRig {
                    name: name.to_string(),
                    shipped: SHIPPED_RIGS.join(", "),
                })?;
                let origin = PathBuf::from(format!("configs/rigs/{file} (embedded)"));
                let read_urdf = |rel: &str| {
                    let text = embedded(rel).ok_or_else(|| RigError::Io {
                        path: PathBuf::from(format!("configs/rigs/{rel} (embedded)")),
                        source: std::io::Error::from(std::io::ErrorKind::NotFound),
                    })?;
                    Ok((
                        text.to_string(),
                        PathBuf::from(format!("configs/rigs/{rel}")),
                    ))
                };
                parse_rig_toml(text, &read_urdf, &origin)
            }
        }
    }

    /// The rig `arg` names: a file if one exists at that path, else a shipped rig's name.
    pub fn open(arg: &str) -> Result<Rig, RigError> {
        let path = Path::new(arg);
        if !path.exists() && SHIPPED_RIGS.contains(&arg) {
            return Rig::from_source(RigSource::Shipped(arg));
        }
        if !path.exists() && path.extension().is_none() {
            return Err(RigError::UnknownRig {
                name: arg.to_string(),
                shipped: SHIPPED_RIGS.join(", "),
            });
        }
        Rig::load(path)
    }

    /// Load a rig from a `.toml` rig file or a bare `.urdf`.
    pub fn load(path: &Path) -> Result<Rig, RigError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        match ext.as_deref() {
            Some("toml") => {
                let base = path.parent().unwrap_or_else(|| Path::new("."));
                Rig::from_toml_str(&text, base, path)
            }
            Some("urdf") => Rig::from_urdf_str(&text, path),
            _ => Err(RigError::UnsupportedFile {
                path: path.to_path_buf(),
            }),
        }
    }

    /// Parse and validate a rig TOML. `base_dir` resolves a referenced URDF; `origin`
    /// names the file in errors.
    pub fn from_toml_str(text: &str, base_dir: &Path, origin: &Path) -> Result<Rig, RigError> {
        let read_urdf = |rel: &str| {
            let path = base_dir.join(rel);
            std::fs::read_to_string(&path)
                .map(|text| (text, path.clone()))
                .map_err(|source| RigError::Io { path, source })
        };
        parse_rig_toml(text, &read_urdf, origin)
    }

    /// A rig with one servo per independent revolute joint of a URDF (mimic joints
    /// excluded), limits converted from radians, no drives. See [`Urdf::bare_rig`] for
    /// the defaults it fills in.
    pub fn from_urdf_str(text: &str, origin: &Path) -> Result<Rig, RigError> {
        let urdf = Urdf::parse(text, origin)?;
        urdf.bare_rig(origin)
    }
}

/// The text of `configs/rigs/<file>`, as compiled in.
fn embedded(file: &str) -> Option<&'static str> {
    EMBEDDED_FILES
        .iter()
        .find(|(name, _)| *name == file)
        .map(|(_, text)| *text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_rig_loads_by_name_and_equals_its_file() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs");
        for name in SHIPPED_RIGS {
            let embedded = Rig::from_source(RigSource::Shipped(name)).unwrap();
            let file = Rig::load(&dir.join(format!("{name}.toml"))).unwrap();
            assert_eq!(embedded.servos, file.servos, "{name}");
            assert_eq!(embedded.name, file.name);
            assert!(embedded.source.display().to_string().contains("(embedded)"));
        }
    }

    #[test]
    fn an_unknown_name_lists_the_shipped_rigs() {
        let e = Rig::open("humanoid21").unwrap_err().to_string();
        assert!(
            e.contains("humanoid21") && e.contains("humanoid20, puppet"),
            "{e}"
        );
        let e = Rig::open("no/such/rig.toml").unwrap_err().to_string();
        assert!(e.contains("no/such/rig.toml"), "{e}");
    }
}
