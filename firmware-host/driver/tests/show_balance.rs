//! The default show (the bundled track, the embedded model, beat-locked as `replay` plays
//! it) through retargeting, the limit filter and the body-safety stage: on humanoid20
//! every frame has flat soles and the COM and ZMP at least 1 cm inside the support
//! polygon; the puppet (mounted) is not balanced at all.

use model::beatlock::WarpConfig;
use model::pipeline::{beat_locked_dance, load_model};
use model::track::Track;
use nets::dance::GenerateOptions;
use retarget::mapping::Retargeter;
use retarget::rig::Rig;
use retarget::safety::{safe_motion_deg, SafetyConfig};
use retarget::{Motion, Skeleton};

fn default_show() -> &'static Motion {
    static SHOW: std::sync::OnceLock<Motion> = std::sync::OnceLock::new();
    SHOW.get_or_init(generate)
}

fn generate() -> Motion {
    let track = Track::bundled(None).expect("bundled track");
    let model = load_model(None).expect("embedded model");
    beat_locked_dance(
        &model,
        &track.features_flat(),
        track.frames(),
        &track.beats_s,
        &GenerateOptions::default(),
        WarpConfig::default(),
    )
    .expect("dance")
}

#[test]
fn the_default_show_stands_on_flat_soles_with_a_centimetre_of_margin() {
    let motion = default_show();
    let rig = Rig::open("humanoid20").unwrap();
    let mut r = Retargeter::try_new(&rig, &Skeleton::smpl_neutral()).unwrap();
    let (on, s) = safe_motion_deg(&mut r, motion, SafetyConfig::default()).unwrap();
    let off_cfg = SafetyConfig {
        balance: false,
        ..SafetyConfig::default()
    };
    let (off, _) = safe_motion_deg(&mut r, motion, off_cfg).unwrap();
    let n = rig.servos.len();
    assert_eq!(s.frames as usize, motion.num_frames());
    assert_eq!(
        s.balance_frames, s.frames,
        "every frame balanced, none in safe stand"
    );
    assert!(s.safe_stand_from.is_none());
    assert!(
        s.max_sole_tilt_deg < 0.5,
        "sole tilt {}°",
        s.max_sole_tilt_deg
    );
    assert!(s.margin_min_m >= 0.01, "margin min {} m", s.margin_min_m);
    assert_eq!(s.margin_short_frames, 0);
    assert!(s.collision_min_distance_m >= retarget::collision::CLEARANCE_M);
    // Balance moved the legs, and only a little beyond halving their motion
    // (`BalanceConfig::leg_amplitude`); the arms and head are the dance's (self-collision
    // aside).
    let amplitude = retarget::balance::BalanceConfig::default().leg_amplitude;
    let rest = rig.rest_pose_in_limits_deg();
    let legs: Vec<usize> = (0..n)
        .filter(|&i| {
            let name = &rig.servos[i].name;
            name.contains("hip") || name.contains("knee") || name.contains("ankle")
        })
        .collect();
    let mut leg_sum = 0.0f64;
    for t in 0..motion.num_frames() {
        let (a, b) = (on.frame(t), off.frame(t));
        for &i in &legs {
            let halved = rest[i] + amplitude * (b[i] - rest[i]);
            leg_sum += f64::from((a[i] - halved).abs());
        }
        for i in (0..n).filter(|i| !legs.contains(i)) {
            assert_eq!(a[i], b[i], "frame {t}: {} moved", rig.servos[i].name);
        }
    }
    let leg_mean = leg_sum / (motion.num_frames() * legs.len()) as f64;
    println!(
        "default show on humanoid20: {} frames, margin min {:.1} mm, p5 {:.0} mm, \
         intervened {} frames ({} moving the COM), leg joints moved {:.3}° mean ({:.3}° by the stage's count), \
         max sole tilt {:.3}°, the dance's own margin min {:.1} mm (after the frames commanded before)",
        s.frames,
        s.margin_min_m * 1e3,
        s.margin_quantile_m(0.05).unwrap_or(f32::NAN) * 1e3,
        s.balance_intervened,
        s.balance_com_shifted,
        leg_mean,
        s.leg_deg_mean(),
        s.max_sole_tilt_deg,
        s.margin_before_min_m * 1e3,
    );
    assert!(leg_mean > 0.0 && leg_mean < 3.0, "{leg_mean}");
}

#[test]
fn the_puppet_is_not_balanced() {
    let motion = default_show();
    let rig = Rig::open("puppet").unwrap();
    let mut r = Retargeter::try_new(&rig, &Skeleton::smpl_neutral()).unwrap();
    let (on, s) = safe_motion_deg(&mut r, motion, SafetyConfig::default()).unwrap();
    let off_cfg = SafetyConfig {
        balance: false,
        ..SafetyConfig::default()
    };
    let (off, _) = safe_motion_deg(&mut r, motion, off_cfg).unwrap();
    assert_eq!(on.data, off.data);
    assert_eq!(s.balance_frames, 0);
    assert!(s.safe_stand_from.is_none());
}
