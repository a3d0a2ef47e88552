//! Listing and finding cpal audio devices.

use super::AudioSourceError;
use cpal::traits::{DeviceTrait, HostTrait};

/// One audio device as `mathdance devices` shows it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DeviceInfo {
    /// The backend's id (e.g. `alsa:hw:CARD=PCH,DEV=0`): pass it, or the name, to `--device`.
    pub id: String,
    /// Human-readable name.
    pub name: String,
    /// Whether it can capture.
    pub input: bool,
    /// Whether it can play.
    pub output: bool,
    /// Default input configuration, e.g. "2 ch, 48000 Hz, f32".
    pub default_input: Option<String>,
    /// Default output configuration.
    pub default_output: Option<String>,
}

fn describe(cfg: &cpal::SupportedStreamConfig) -> String {
    format!(
        "{} ch, {} Hz, {}",
        cfg.channels(),
        cfg.sample_rate(),
        cfg.sample_format()
    )
}

/// The default audio host, with alsa-lib's messages routed into the log first.
pub(crate) fn host() -> cpal::Host {
    super::alsa_log::route_alsa_errors();
    cpal::default_host()
}

/// Lists the devices of the default host.
pub fn list_devices() -> Result<Vec<DeviceInfo>, AudioSourceError> {
    let host = host();
    let devices = host.devices().map_err(|e| AudioSourceError::Backend {
        device: "(enumeration)".into(),
        message: e.to_string(),
    })?;
    Ok(devices
        .map(|d| {
            let default_input = d.default_input_config().ok().map(|c| describe(&c));
            let default_output = d.default_output_config().ok().map(|c| describe(&c));
            DeviceInfo {
                id: d.id().map(|i| i.to_string()).unwrap_or_default(),
                name: device_name(&d).unwrap_or_default(),
                input: default_input.is_some(),
                output: default_output.is_some(),
                default_input,
                default_output,
            }
        })
        .collect())
}

/// A device's human-readable name, when the backend can tell it.
pub(crate) fn device_name(d: &cpal::Device) -> Option<String> {
    d.description().ok().map(|x| x.name().to_string())
}

/// The device whose id, id without the host prefix, or name equals `name` (or the
/// default device when `name` is `None`).
pub fn find_device(name: Option<&str>, input: bool) -> Result<cpal::Device, AudioSourceError> {
    let host = host();
    let direction = if input { "input" } else { "output" };
    let not_found = |n: &str| AudioSourceError::NoDevice {
        direction,
        name: n.to_string(),
    };
    let Some(name) = name else {
        let d = if input {
            host.default_input_device()
        } else {
            host.default_output_device()
        };
        return d.ok_or_else(|| not_found("(default)"));
    };
    let devices = host.devices().map_err(|e| AudioSourceError::Backend {
        device: name.to_string(),
        message: e.to_string(),
    })?;
    for d in devices {
        let id = d.id().map(|i| i.to_string()).unwrap_or_default();
        let short = id
            .split_once(':')
            .map(|(_, r)| r.to_string())
            .unwrap_or_default();
        let dname = device_name(&d).unwrap_or_default();
        if id == name || short == name || dname == name {
            return Ok(d);
        }
    }
    Err(not_found(name))
}
