//! What the page is sent: once a `hello` (names and bone topology), then a `state` per
//! update (the show now). Built on the web thread from copies of the driver's view
//! ([`driver::output::ShowView`]) and control handle; the forward kinematics of the
//! dancer (SMPL) and of the rig (`retarget::mapping::RigKinematics`) run here, never on
//! the output loop.

use super::PipelineInfo;
use crate::cue::Cue;
use driver::output::{ControlEnd, LoopPhase, ShowControl, ShowView};
use glam::{Mat3, Vec3};
use retarget::mapping::RigKinematics;
use retarget::rig::Rig;
use retarget::skeleton::PARENTS;
use retarget::{Pose, Skeleton, FRAME_DIMS, NUM_JOINTS};
use serde::Serialize;

/// The pipeline states the page shows.
pub fn state_name(
    control: &driver::output::Status,
    cue: &Cue,
    info: &PipelineInfo,
    torque_on: bool,
) -> &'static str {
    match control.end {
        ControlEnd::EStop => return "e-stopped",
        ControlEnd::Stopped => return "stopped",
        ControlEnd::Other => return "done",
        ControlEnd::Running => {}
    }
    if !cue.started() {
        return "ready";
    }
    match control.phase {
        LoopPhase::Paused => "paused",
        LoopPhase::SoftStop => "stopping",
        LoopPhase::Hold | LoopPhase::WatchdogRest => "resting",
        LoopPhase::Reconnecting => "reconnecting",
        LoopPhase::Done => "done",
        LoopPhase::SoftStart if !torque_on => "starting",
        LoopPhase::SoftStart | LoopPhase::Running => info.activity,
    }
}

/// The names and topology, sent once per connection.
#[derive(Debug, Serialize)]
pub struct Hello<'a> {
    #[serde(rename = "type")]
    kind: &'static str,
    servos: Vec<&'a str>,
    /// Parent of each SMPL joint (-1: the root).
    dancer_parents: Vec<i32>,
    /// Parent servo of each servo (-1: the base).
    rig_parents: Vec<i32>,
    genres: &'static [&'static str],
    tracks: &'a [String],
    token_required: bool,
}

/// The rig's geometry for the page.
pub struct RigGeometry {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    tips: Vec<Option<Vec3>>,
    kin: RigKinematics,
    /// Lifts the rig so its lowest point at rest is on the floor (y = 0).
    lift_m: f32,
}

impl RigGeometry {
    /// The geometry of `rig`.
    pub fn new(rig: &Rig) -> Self {
        let kin = RigKinematics::new(rig);
        let n = rig.servos.len();
        let tips: Vec<Option<Vec3>> = rig.servos.iter().map(|s| s.geometry.tip_xyz).collect();
        let (mut rot, mut pos) = (vec![Mat3::IDENTITY; n], vec![Vec3::ZERO; n]);
        kin.forward(&vec![0.0; n], &mut rot, &mut pos);
        let mut lo = 0.0f32;
        for i in 0..n {
            lo = lo.min(pos[i].y);
            if let Some(t) = tips[i] {
                lo = lo.min((pos[i] + rot[i] * t).y);
            }
        }
        Self {
            names: rig.servos.iter().map(|s| s.name.clone()).collect(),
            parents: rig.servos.iter().map(|s| s.geometry.parent).collect(),
            tips,
            kin,
            lift_m: -lo,
        }
    }
}

/// Builds the messages of one page server.
pub struct Builder {
    rig: RigGeometry,
    skeleton: Skeleton,
    pose: Pose,
    frame: [f32; FRAME_DIMS],
    rot: Vec<Mat3>,
    pos: Vec<Vec3>,
}

/// One servo's line on the page.
#[derive(Debug, Serialize)]
struct ServoLine {
    cmd: f32,
    /// Present position; `null` until read.
    pos: Option<f32>,
    /// Not reported by this bus: `null` (the page shows "—").
    load: Option<f32>,
    /// Not reported by this bus: `null`.
    temp_c: Option<f32>,
    /// Hardware error status (0: none).
    err: u8,
    ok: bool,
    timeouts: u64,
    dropped: bool,
}

/// The show now.
#[derive(Debug, Serialize)]
struct State {
    #[serde(rename = "type")]
    kind: &'static str,
    seq: u64,
    t_s: f64,
    state: &'static str,
    phase: &'static str,
    torque_on: bool,
    beats: u64,
    tempo_bpm: Option<f64>,
    confidence: Option<f64>,
    accent: u8,
    energy: f32,
    genre: Option<&'static str>,
    track: usize,
    started: bool,
    /// Balance margin, metres (`null`: not provided; the page shows "—").
    balance_margin_m: Option<f64>,
    faults: usize,
    servos: Vec<ServoLine>,
    /// SMPL joints, metres, flattened x,y,z (empty before the first frame).
    dancer: Vec<f32>,
    /// Rig joint origins, metres, flattened x,y,z.
    rig: Vec<f32>,
    /// Rig link tips (x,y,z; NaN-free: a link without a tip repeats its origin).
    rig_tips: Vec<f32>,
    /// The rig's base link origin (where parentless servos hang from).
    rig_base: [f32; 3],
}

fn round_mm(v: f32) -> f32 {
    (v * 1000.0).round() / 1000.0
}

impl Builder {
    /// A builder for `rig`.
    pub fn new(rig: &Rig) -> Self {
        let n = rig.servos.len();
        Self {
            rig: RigGeometry::new(rig),
            skeleton: Skeleton::smpl_neutral(),
            pose: Pose::rest(),
            frame: [0.0; FRAME_DIMS],
            rot: vec![Mat3::IDENTITY; n],
            pos: vec![Vec3::ZERO; n],
        }
    }

    /// The `hello` message.
    pub fn hello(&self, cue: &Cue, token_required: bool) -> String {
        let idx = |p: Option<usize>| p.map_or(-1, |p| p as i32);
        let h = Hello {
            kind: "hello",
            servos: self.rig.names.iter().map(String::as_str).collect(),
            dancer_parents: PARENTS.iter().map(|p| idx(*p)).collect(),
            rig_parents: self.rig.parents.iter().map(|p| idx(*p)).collect(),
            genres: &music::genres::GENRES,
            tracks: cue.names(),
            token_required,
        };
        serde_json::to_string(&h).unwrap_or_default()
    }

    /// The `state` message for the show now.
    pub fn state(
        &mut self,
        view: &ShowView,
        control: &ShowControl,
        cue: &Cue,
        info: &PipelineInfo,
    ) -> String {
        let s = view.loop_sample();
        let st = control.status();
        let n = s.servos.min(self.rig.names.len());
        let servos = (0..n)
            .map(|i| ServoLine {
                cmd: round_mm(s.cmd_deg[i]),
                pos: s.pos_deg[i].is_finite().then(|| round_mm(s.pos_deg[i])),
                load: None,
                temp_c: None,
                err: s.hardware_error[i],
                ok: s.responding[i],
                timeouts: s.timeouts[i],
                dropped: s.dropped[i],
            })
            .collect();
        // The dancer at the moment the rig is commanded for (now + actuator latency).
        let mut dancer = Vec::new();
        let play_t = s.t_s + s.actuator_latency_s;
        if s.seq > 0 && view.frame_at(play_t, &mut self.frame).is_some() {
            self.pose.set_from_frame(&self.frame);
            let fk = retarget::fk::forward_kinematics_pose(&self.skeleton, &self.pose);
            dancer.reserve(NUM_JOINTS * 3);
            for p in fk.positions {
                dancer.extend([round_mm(p.x), round_mm(p.y), round_mm(p.z)]);
            }
        }
        let (mut rig, mut rig_tips) = (Vec::new(), Vec::new());
        if n == self.rig.names.len() {
            self.rig
                .kin
                .forward(&s.cmd_deg[..n], &mut self.rot, &mut self.pos);
            let lift = Vec3::new(0.0, self.rig.lift_m, 0.0);
            for i in 0..n {
                let p = self.pos[i] + lift;
                let t = self.rig.tips[i].map_or(p, |t| p + self.rot[i] * t);
                rig.extend([round_mm(p.x), round_mm(p.y), round_mm(p.z)]);
                rig_tips.extend([round_mm(t.x), round_mm(t.y), round_mm(t.z)]);
            }
        }
        let state = State {
            kind: "state",
            seq: s.seq,
            t_s: s.t_s,
            state: state_name(&st, cue, info, s.torque_on),
            phase: crate::state_name(&st),
            torque_on: s.torque_on,
            beats: st.beats,
            tempo_bpm: info.tempo_bpm,
            confidence: info.confidence,
            accent: st.accent.level(),
            energy: st.energy,
            genre: st.genre.and_then(music::genres::genre_name),
            track: cue.chosen(),
            started: cue.started(),
            balance_margin_m: view
                .balance_margin_m()
                .map(|m| (f64::from(m) * 1e4).round() / 1e4)
                .or(info.balance_margin_m),
            faults: st.faults.len() + usize::from(st.bus_fault),
            servos,
            dancer,
            rig,
            rig_tips,
            rig_base: [0.0, round_mm(self.rig.lift_m), 0.0],
        };
        serde_json::to_string(&state).unwrap_or_default()
    }
}
