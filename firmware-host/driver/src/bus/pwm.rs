//! Hobby servos on a Pololu Maestro or a Lynxmotion SSC-32, over the `serialport` crate.
//! Frames come from [`servo_protocol::frames`]; this module converts degrees to pulse widths,
//! clamps, and owns the port.
//!
//! These controllers cannot read positions back: [`ServoBus::read_positions_deg`] reports
//! the last commanded angles (NaN before the first command). Torque off stops the pulse
//! train (Maestro target 0; SSC-32 output low), which leaves a hobby servo limp.

use crate::bus::dynamixel::port_error;
use crate::bus::{BusError, FoundServo, ServoBus, ServoHealth};
use retarget::rig::{Controller, PwmKind, Rig, Servo, PWM_RAW_RANGE_US};
use servo_protocol::frames::{self, FrameEncodeError};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// One rig servo on a PWM channel.
#[derive(Debug, Clone)]
struct PwmServo {
    servo: Servo,
    channel: u8,
}

impl PwmServo {
    fn pulse_us(&self, deg: f32) -> f32 {
        let raw = self.servo.deg_to_raw(self.servo.clamp_deg(deg));
        let raw = if raw.is_finite() {
            raw
        } else {
            self.servo.deg_to_raw(0.0)
        };
        raw.clamp(PWM_RAW_RANGE_US.0, PWM_RAW_RANGE_US.1)
    }
}

/// A rig's servos on a Maestro or SSC-32.
pub struct PwmBus {
    kind: PwmKind,
    port: Option<Box<dyn serialport::SerialPort>>,
    path: PathBuf,
    baud: u32,
    spec: String,
    servos: Vec<PwmServo>,
    /// Rig indices sorted by channel (so consecutive channels form one 0x9F block).
    by_channel: Vec<usize>,
    last_deg: Vec<f32>,
    health: Vec<ServoHealth>,
    frame: heapless::Vec<u8, 256>,
    text: heapless::String<512>,
}

impl std::fmt::Debug for PwmBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PwmBus")
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

fn open_port(path: &Path, baud: u32) -> Result<Box<dyn serialport::SerialPort>, BusError> {
    serialport::new(path.to_string_lossy(), baud)
        .timeout(Duration::from_millis(50))
        .open()
        .map_err(|e| {
            let io: std::io::Error = e.into();
            port_error(path, &io)
        })
}

fn frame_err(e: FrameEncodeError) -> BusError {
    BusError::Protocol(format!("encoding a servo frame: {e}"))
}

impl PwmBus {
    /// Opens `path` and binds the rig's PWM servos of `kind` to it.
    pub fn open(
        kind: PwmKind,
        path: &Path,
        baud: u32,
        rig: &Rig,
        spec: &str,
    ) -> Result<Self, BusError> {
        let max_channel = match kind {
            PwmKind::Maestro => frames::MAESTRO_MAX_CHANNEL,
            PwmKind::Ssc32 => frames::SSC32_MAX_CHANNEL,
        };
        let mut servos = Vec::with_capacity(rig.servos.len());
        for s in &rig.servos {
            match s.controller {
                Controller::Pwm {
                    kind: k, channel, ..
                } if k == kind => {
                    if channel > max_channel {
                        return Err(BusError::BadSpec {
                            spec: spec.into(),
                            reason: format!(
                                "servo `{}` is on channel {channel}; a {} has channels 0..={max_channel}",
                                s.name,
                                kind.name()
                            ),
                        });
                    }
                    servos.push(PwmServo {
                        servo: s.clone(),
                        channel,
                    });
                }
                _ => {
                    return Err(BusError::BadSpec {
                        spec: spec.into(),
                        reason: format!(
                            "servo `{}` is a {} servo, but this bus is a {}",
                            s.name,
                            s.controller.describe(),
                            kind.name()
                        ),
                    })
                }
            }
        }
        let mut by_channel: Vec<usize> = (0..servos.len()).collect();
        by_channel.sort_by_key(|&i| servos[i].channel);
        if let Some(w) = by_channel
            .windows(2)
            .find(|w| servos[w[0]].channel == servos[w[1]].channel)
        {
            return Err(BusError::BadSpec {
                spec: spec.into(),
                reason: format!(
                    "servos `{}` and `{}` share channel {}",
                    servos[w[0]].servo.name, servos[w[1]].servo.name, servos[w[0]].channel
                ),
            });
        }
        let port = open_port(path, baud)?;
        let n = servos.len();
        Ok(Self {
            kind,
            port: Some(port),
            path: path.to_path_buf(),
            baud,
            spec: spec.into(),
            servos,
            by_channel,
            last_deg: vec![f32::NAN; n],
            health: vec![ServoHealth::default(); n],
            frame: heapless::Vec::new(),
            text: heapless::String::new(),
        })
    }

    /// The bytes [`ServoBus::write_positions_deg`] sends for `targets_deg` (clamped).
    pub fn encode_positions(&mut self, targets_deg: &[f32]) -> Result<&[u8], BusError> {
        match self.kind {
            PwmKind::Maestro => {
                let mut pairs: heapless::Vec<(u8, u16), 32> = heapless::Vec::new();
                for &i in &self.by_channel {
                    let s = &self.servos[i];
                    let q = frames::us_to_quarter_us(s.pulse_us(targets_deg[i]));
                    pairs
                        .push((s.channel, q))
                        .map_err(|_| frame_err(FrameEncodeError::BufferTooSmall))?;
                }
                frames::maestro_targets(&pairs, true, &mut self.frame).map_err(frame_err)?;
                Ok(&self.frame)
            }
            PwmKind::Ssc32 => {
                let mut pairs: heapless::Vec<(u8, u16), 32> = heapless::Vec::new();
                for &i in &self.by_channel {
                    let s = &self.servos[i];
                    pairs
                        .push((s.channel, s.pulse_us(targets_deg[i]).round() as u16))
                        .map_err(|_| frame_err(FrameEncodeError::BufferTooSmall))?;
                }
                frames::ssc32_group_move(&pairs, None, &mut self.text).map_err(frame_err)?;
                Ok(self.text.as_bytes())
            }
        }
    }

    fn send(&mut self, bytes: &[u8]) -> Result<(), BusError> {
        let port_name = self.path.display().to_string();
        let Some(port) = self.port.as_mut() else {
            return Err(BusError::Disconnected { port: port_name });
        };
        if port.write_all(bytes).and_then(|_| port.flush()).is_err() {
            self.port = None;
            for h in &mut self.health {
                h.responding = false;
            }
            return Err(BusError::Disconnected { port: port_name });
        }
        for h in &mut self.health {
            h.responding = true;
        }
        Ok(())
    }
}

impl ServoBus for PwmBus {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        if targets_deg.len() != self.servos.len() {
            return Err(BusError::Protocol(format!(
                "{} targets for a rig of {} servos",
                targets_deg.len(),
                self.servos.len()
            )));
        }
        let bytes = self.encode_positions(targets_deg)?.to_vec();
        self.send(&bytes)?;
        for (i, s) in self.servos.iter().enumerate() {
            self.last_deg[i] = s.servo.clamp_deg(targets_deg[i]);
        }
        Ok(())
    }

    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        if out.len() != self.last_deg.len() {
            return Err(BusError::Protocol(format!(
                "{} slots for a rig of {} servos",
                out.len(),
                self.last_deg.len()
            )));
        }
        out.copy_from_slice(&self.last_deg);
        Ok(())
    }

    fn set_torque(&mut self, on: bool) -> Result<(), BusError> {
        if on {
            // Pulses resume with the next position write.
            return Ok(());
        }
        let bytes: Vec<u8> = match self.kind {
            PwmKind::Maestro => {
                let pairs: Vec<(u8, u16)> = self
                    .by_channel
                    .iter()
                    .map(|&i| (self.servos[i].channel, 0))
                    .collect();
                frames::maestro_targets(&pairs, true, &mut self.frame).map_err(frame_err)?;
                self.frame.to_vec()
            }
            PwmKind::Ssc32 => {
                let mut s = String::new();
                for &i in &self.by_channel {
                    s.push_str(&format!("#{}L", self.servos[i].channel));
                }
                s.push('\r');
                s.into_bytes()
            }
        };
        self.send(&bytes)?;
        self.last_deg.fill(f32::NAN);
        Ok(())
    }

    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError> {
        // A PWM controller cannot see its servos; check that the controller itself
        // answers (Maestro: Get Errors 0xA1 → 2 bytes; SSC-32: VER → a version line),
        // then list the rig's channels.
        let query: &[u8] = match self.kind {
            PwmKind::Maestro => &[0xA1],
            PwmKind::Ssc32 => b"VER\r",
        };
        self.send(query)?;
        let port_name = self.path.display().to_string();
        let Some(port) = self.port.as_mut() else {
            return Err(BusError::Disconnected { port: port_name });
        };
        let mut buf = [0u8; 64];
        let n = port.read(&mut buf).unwrap_or(0);
        if n == 0 {
            return Err(BusError::Protocol(format!(
                "the {} on {port_name} does not answer",
                self.kind.name()
            )));
        }
        Ok(self
            .by_channel
            .iter()
            .map(|&i| FoundServo {
                id: self.servos[i].channel,
                model_number: 0,
                firmware: None,
            })
            .collect())
    }

    fn health(&self) -> &[ServoHealth] {
        &self.health
    }

    fn reconnect(&mut self) -> Result<(), BusError> {
        self.port = Some(open_port(&self.path, self.baud)?);
        Ok(())
    }

    fn describe(&self) -> String {
        self.spec.clone()
    }
}
