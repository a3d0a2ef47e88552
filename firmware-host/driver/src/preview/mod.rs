//! Preview GIFs: the dancer (and the rig) as stick figures, with a beat indicator.
//!
//! Layout, left to right: the SMPL dancer from the front and from its left side (forward
//! kinematics on the neutral skeleton), then — when a rig is given — the rig from the
//! front and the side, posed by its own forward kinematics
//! ([`retarget::mapping::RigKinematics`]) from the servo angles. A strip across the top
//! holds the beat indicator (a disc that flashes orange on the frame a music beat falls
//! in) and a progress bar. Left limbs are blue, right limbs red.
//!
//! Frame rate: the 30 fps motion is shown at **10 fps** (every [`PREVIEW_STRIDE`]-rd
//! frame), because GIF delays are whole centiseconds and 10 cs is the divisor of 30 fps
//! that is exact. A clip of `n` frames gives `ceil(n / 3)` GIF frames.

pub mod canvas;

use canvas::{ink, Canvas, PALETTE};
use glam::{Mat3, Vec3};
use retarget::fk::forward_kinematics_pose;
use retarget::mapping::RigKinematics;
use retarget::rig::Rig;
use retarget::skeleton::PARENTS;
use retarget::{Pose, Skeleton, FPS, FRAME_DIMS, NUM_JOINTS};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Source frames per preview frame (30 fps → 10 fps).
pub const PREVIEW_STRIDE: usize = 3;
/// Preview frame rate, frames per second.
pub const PREVIEW_FPS: f32 = FPS / PREVIEW_STRIDE as f32;

const PANEL_W: usize = 150;
const PANEL_H: usize = 190;
const STRIP_H: usize = 14;
/// Metres of dancer a panel shows vertically.
const DANCER_VIEW_M: f32 = 2.2;

/// Why a preview could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// Nothing to draw.
    #[error("preview: no frames to draw")]
    Empty,
    /// The inputs do not fit together.
    #[error("preview: {0}")]
    Mismatch(String),
    /// The file could not be created or written.
    #[error("preview {path}")]
    Io {
        /// The GIF path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The GIF encoder failed.
    #[error("preview {path}: encoding the GIF: {message}")]
    Encode {
        /// The GIF path.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
}

/// What to draw.
#[derive(Debug, Clone, Copy)]
pub struct PreviewInput<'a> {
    /// SMPL frames, `n × FRAME_DIMS`: every `stride`-th frame of a 30 fps clip.
    pub motion: &'a [f32],
    /// Source frames between consecutive frames of `motion` (3 gives 10 fps).
    pub stride: usize,
    /// The rig and its angles (`n × servos`, degrees, same frames as `motion`).
    pub rig: Option<(&'a Rig, &'a [f32])>,
    /// Music beat times, seconds.
    pub beats_s: &'a [f64],
}

impl PreviewInput<'_> {
    fn frames(&self) -> usize {
        self.motion.len() / FRAME_DIMS
    }
}

/// Writes the preview GIF to `path` (creating its folder); returns the frame count.
pub fn write_gif(path: &Path, input: &PreviewInput<'_>) -> Result<usize, PreviewError> {
    let io = |source| PreviewError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    let n = encode_gif(&mut w, input).map_err(|e| match e {
        PreviewError::Encode { message, .. } => PreviewError::Encode {
            path: path.to_path_buf(),
            message,
        },
        other => other,
    })?;
    w.flush().map_err(io)?;
    Ok(n)
}

/// Encodes the preview GIF into `w`; returns the frame count.
pub fn encode_gif<W: Write>(w: W, input: &PreviewInput<'_>) -> Result<usize, PreviewError> {
    let n = input.frames();
    if n == 0 || input.stride == 0 {
        return Err(PreviewError::Empty);
    }
    let rig_view = match input.rig {
        Some((rig, angles)) => {
            let servos = rig.servos.len();
            if servos == 0 || angles.len() != n * servos {
                return Err(PreviewError::Mismatch(format!(
                    "{} angles for {n} frames of {servos} servos",
                    angles.len()
                )));
            }
            Some(RigView::new(rig, angles))
        }
        None => None,
    };
    let panels = if rig_view.is_some() { 4 } else { 2 };
    let (width, height) = (PANEL_W * panels, PANEL_H + STRIP_H);
    let enc_err = |e: gif::EncodingError| PreviewError::Encode {
        path: PathBuf::new(),
        message: e.to_string(),
    };
    let mut enc = gif::Encoder::new(w, width as u16, height as u16, &PALETTE).map_err(enc_err)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(enc_err)?;
    let delay_cs = ((input.stride as f32 * 100.0 / FPS).round() as u16).max(1);
    let skel = Skeleton::smpl_neutral();
    let dancer = DancerView::new(input.motion, n);
    let frame_s = input.stride as f64 / f64::from(FPS);
    let total_s = n as f64 * frame_s;
    let mut c = Canvas::new(width, height);
    let mut pose = Pose::rest();
    for i in 0..n {
        c.clear();
        let t0 = i as f64 * frame_s;
        let on_beat = input.beats_s.iter().any(|&b| b >= t0 && b < t0 + frame_s);
        draw_strip(&mut c, on_beat, (t0 + frame_s) / total_s);
        pose.set_from_frame(&input.motion[i * FRAME_DIMS..(i + 1) * FRAME_DIMS]);
        let fk = forward_kinematics_pose(&skel, &pose);
        dancer.draw(&mut c, &fk.positions);
        if let Some(rv) = &rig_view {
            rv.draw(&mut c, i);
        }
        for p in 1..panels {
            let x = (p * PANEL_W) as i64;
            c.rect(x, STRIP_H as i64, x + 1, height as i64, ink::FLOOR);
        }
        let mut frame =
            gif::Frame::from_indexed_pixels(width as u16, height as u16, c.pixels.clone(), None);
        frame.delay = delay_cs;
        enc.write_frame(&frame).map_err(enc_err)?;
    }
    Ok(n)
}

fn draw_strip(c: &mut Canvas, on_beat: bool, progress: f64) {
    let r = (STRIP_H as f32 * 0.5) - 2.0;
    let colour = if on_beat { ink::BEAT } else { ink::IDLE };
    c.disc(STRIP_H as f32 * 0.5, STRIP_H as f32 * 0.5, r, colour);
    let x0 = STRIP_H as i64 + 4;
    let x1 = c.width as i64 - 4;
    let y = STRIP_H as i64 / 2;
    c.rect(x0, y - 1, x1, y + 2, ink::IDLE);
    let xp = x0 + ((x1 - x0) as f64 * progress.clamp(0.0, 1.0)) as i64;
    c.rect(x0, y - 1, xp, y + 2, ink::PROGRESS);
}

/// Which side of the body a point belongs to (x > 0 is the left).
fn side_ink(x: f32) -> u8 {
    if x > 0.01 {
        ink::LEFT
    } else if x < -0.01 {
        ink::RIGHT
    } else {
        ink::CENTRE
    }
}

/// Front view: screen x = +x (the dancer's left on the viewer's right), y up.
/// Side view from the left: screen x = −z (facing left), y up.
fn project(p: Vec3, side: bool, centre: (f32, f32), scale: f32, floor_y: f32) -> (f32, f32) {
    let h = if side {
        -(p.z - centre.1)
    } else {
        p.x - centre.0
    };
    (PANEL_W as f32 * 0.5 + h * scale, floor_y - p.y * scale)
}

struct DancerView {
    centre: (f32, f32),
    scale: f32,
    floor_y: f32,
    ink: [u8; NUM_JOINTS],
}

impl DancerView {
    fn new(motion: &[f32], n: usize) -> Self {
        // Centre on the mean root position over the clip (so travel shows).
        let (mut sx, mut sz) = (0.0f32, 0.0f32);
        for i in 0..n {
            sx += motion[i * FRAME_DIMS];
            sz += motion[i * FRAME_DIMS + 2];
        }
        let centre = (sx / n as f32, sz / n as f32);
        let centre = if centre.0.is_finite() && centre.1.is_finite() {
            centre
        } else {
            (0.0, 0.0)
        };
        let rest = Skeleton::smpl_neutral().rest_positions();
        let mut ink = [ink::CENTRE; NUM_JOINTS];
        for (j, p) in rest.iter().enumerate() {
            ink[j] = side_ink(p.x);
        }
        Self {
            centre,
            scale: PANEL_H as f32 / DANCER_VIEW_M,
            floor_y: (STRIP_H + PANEL_H) as f32 - 0.08 * PANEL_H as f32,
            ink,
        }
    }

    fn draw(&self, c: &mut Canvas, pos: &[Vec3; NUM_JOINTS]) {
        for (panel, side) in [(0usize, false), (1, true)] {
            let dx = (panel * PANEL_W) as f32;
            draw_floor(c, panel, self.floor_y);
            let pr = |p: Vec3| {
                let (x, y) = project(p, side, self.centre, self.scale, self.floor_y);
                (x + dx, y)
            };
            for j in 1..NUM_JOINTS {
                let Some(parent) = PARENTS[j] else { continue };
                c.line(pr(pos[parent]), pr(pos[j]), 3.0, self.ink[j]);
            }
            let head = pr(pos[15]);
            c.disc(head.0, head.1, 5.0, ink::CENTRE);
        }
    }
}

struct RigView {
    kin: RigKinematics,
    parent: Vec<Option<usize>>,
    tips: Vec<Option<Vec3>>,
    angles: Vec<f32>,
    servos: usize,
    ink: Vec<u8>,
    tip_ink: Vec<u8>,
    scale: f32,
    lift_m: f32,
    floor_y: f32,
}

impl RigView {
    fn new(rig: &Rig, angles: &[f32]) -> Self {
        let kin = RigKinematics::new(rig);
        let servos = rig.servos.len();
        let parent: Vec<Option<usize>> = rig.servos.iter().map(|s| s.geometry.parent).collect();
        let tips: Vec<Option<Vec3>> = rig.servos.iter().map(|s| s.geometry.tip_xyz).collect();
        let (rot, pos) = fk(&kin, &vec![0.0; servos], servos);
        let mut lo = Vec3::splat(0.0);
        let mut hi = Vec3::splat(0.0);
        let mut ink = Vec::with_capacity(servos);
        let mut tip_ink = Vec::with_capacity(servos);
        for i in 0..servos {
            lo = lo.min(pos[i]);
            hi = hi.max(pos[i]);
            ink.push(side_ink(pos[i].x));
            let tip = tips[i].map(|t| pos[i] + rot[i] * t);
            if let Some(t) = tip {
                lo = lo.min(t);
                hi = hi.max(t);
            }
            tip_ink.push(side_ink(tip.unwrap_or(pos[i]).x));
        }
        let extent = (hi - lo).max_element().max(1e-3);
        let scale = 0.8 * PANEL_H as f32 / extent;
        Self {
            kin,
            parent,
            tips,
            angles: angles.to_vec(),
            servos,
            ink,
            tip_ink,
            scale,
            lift_m: -lo.y,
            floor_y: (STRIP_H + PANEL_H) as f32 - 0.08 * PANEL_H as f32,
        }
    }

    fn draw(&self, c: &mut Canvas, frame: usize) {
        let a = &self.angles[frame * self.servos..(frame + 1) * self.servos];
        let (rot, pos) = fk(&self.kin, a, self.servos);
        for (panel, side) in [(2usize, false), (3, true)] {
            let dx = (panel * PANEL_W) as f32;
            draw_floor(c, panel, self.floor_y);
            let pr = |p: Vec3| {
                let lifted = p + Vec3::new(0.0, self.lift_m, 0.0);
                let (x, y) = project(lifted, side, (0.0, 0.0), self.scale, self.floor_y);
                (x + dx, y)
            };
            for i in 0..self.servos {
                let from = self.parent[i].map_or(Vec3::ZERO, |p| pos[p]);
                c.line(pr(from), pr(pos[i]), 3.0, self.ink[i]);
                if let Some(t) = self.tips[i] {
                    c.line(pr(pos[i]), pr(pos[i] + rot[i] * t), 3.0, self.tip_ink[i]);
                }
                let p = pr(pos[i]);
                c.disc(p.0, p.1, 2.0, ink::CENTRE);
            }
        }
    }
}

fn fk(kin: &RigKinematics, angles: &[f32], n: usize) -> (Vec<Mat3>, Vec<Vec3>) {
    let mut rot = vec![Mat3::IDENTITY; n];
    let mut pos = vec![Vec3::ZERO; n];
    kin.forward(angles, &mut rot, &mut pos);
    (rot, pos)
}

/// The floor line across panel `panel` at canvas height `floor_y`.
fn draw_floor(c: &mut Canvas, panel: usize, floor_y: f32) {
    let x0 = (panel * PANEL_W) as i64;
    let fl = floor_y.round() as i64;
    c.rect(x0 + 6, fl, x0 + PANEL_W as i64 - 6, fl + 1, ink::FLOOR);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode_frames(bytes: &[u8]) -> (usize, u16, u16) {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut d = opts.read_info(bytes).unwrap();
        let (w, h) = (d.width(), d.height());
        let mut n = 0;
        while d.read_next_frame().unwrap().is_some() {
            n += 1;
        }
        (n, w, h)
    }

    #[test]
    fn one_gif_frame_per_input_frame_with_and_without_a_rig() {
        let rest = Pose::rest().to_frame();
        let motion: Vec<f32> = (0..7).flat_map(|_| rest).collect();
        let beats = [0.0, 0.5, 1.0];
        let mut bytes = Vec::new();
        let input = PreviewInput {
            motion: &motion,
            stride: PREVIEW_STRIDE,
            rig: None,
            beats_s: &beats,
        };
        assert_eq!(encode_gif(&mut bytes, &input).unwrap(), 7);
        assert_eq!(
            decode_frames(&bytes),
            (7, (2 * PANEL_W) as u16, (PANEL_H + STRIP_H) as u16)
        );

        let rig_path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rigs/humanoid20.toml");
        let rig = Rig::load(&rig_path).unwrap();
        let angles = vec![10.0; 7 * rig.servos.len()];
        let mut bytes = Vec::new();
        let input = PreviewInput {
            rig: Some((&rig, &angles)),
            ..input
        };
        assert_eq!(encode_gif(&mut bytes, &input).unwrap(), 7);
        assert_eq!(decode_frames(&bytes).0, 7);
        let short = vec![0.0; 3];
        let bad = PreviewInput {
            rig: Some((&rig, &short)),
            ..input
        };
        assert!(matches!(
            encode_gif(Vec::new(), &bad),
            Err(PreviewError::Mismatch(_))
        ));
    }

    #[test]
    fn the_beat_disc_lights_only_on_beat_frames() {
        let rest = Pose::rest().to_frame();
        let motion: Vec<f32> = (0..4).flat_map(|_| rest).collect();
        let mut bytes = Vec::new();
        // One beat at 0.15 s: inside preview frame 1 ([0.1, 0.2)).
        let input = PreviewInput {
            motion: &motion,
            stride: PREVIEW_STRIDE,
            rig: None,
            beats_s: &[0.15],
        };
        encode_gif(&mut bytes, &input).unwrap();
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut d = opts.read_info(bytes.as_slice()).unwrap();
        let w = d.width() as usize;
        let centre = (STRIP_H / 2) * w + STRIP_H / 2;
        let mut lit = Vec::new();
        while let Some(f) = d.read_next_frame().unwrap() {
            assert_eq!(f.delay, 10, "10 fps");
            lit.push(f.buffer[centre] == ink::BEAT);
        }
        assert_eq!(lit, vec![false, true, false, false]);
    }
}
