//! Tests of the model-free metrics on hand-built sets and joint trajectories.

use evaluation::metrics::bas::{bas_from_speed, joint_speed};
use evaluation::metrics::features::{
    BodyScale, GEOMETRIC_LEFT_HAND_ABOVE_NECK, GEOMETRIC_RIGHT_HAND_ABOVE_NECK,
};
use evaluation::metrics::fid::GaussianStats;
use evaluation::metrics::retrieval::{
    mean_rank, median_rank, ranks_from_similarity, recall_at_k, retrieval_scores, Similarity,
};
use evaluation::metrics::*;
use glam::Vec3;
use nalgebra::{DMatrix, DVector};
use retarget::motion::{Motion, Pose};
use retarget::skeleton::{Joint, Skeleton, NUM_JOINTS};

const FPS: f32 = 30.0;

/// Deterministic pseudo-random numbers in [-1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn random_set(n: usize, dim: usize, seed: u64) -> FeatureSet {
    let mut r = Lcg(seed);
    // Correlated columns so the covariance is not diagonal.
    let data: Vec<f64> = (0..n)
        .flat_map(|_| {
            let base: Vec<f64> = (0..dim).map(|_| r.next()).collect();
            (0..dim)
                .map(|c| base[c] + 0.5 * base[(c + 1) % dim] * (c as f64 + 1.0))
                .collect::<Vec<_>>()
        })
        .collect();
    FeatureSet::new(dim, data).unwrap()
}

/// The SMPL neutral rest pose standing on the floor (y = 0).
fn standing() -> [Vec3; NUM_JOINTS] {
    let skel = Skeleton::smpl_neutral();
    let lift = Vec3::new(0.0, skel.pelvis_height_m(), 0.0);
    skel.rest_positions().map(|p| p + lift)
}

/// `frames` frames of the standing pose translated by `offset(t)`.
fn translated(frames: usize, offset: impl Fn(f32) -> Vec3) -> Vec<JointPositions> {
    let pose = standing();
    (0..frames)
        .map(|t| {
            let o = offset(t as f32 / FPS);
            pose.map(|p| p + o)
        })
        .collect()
}

// ---------------------------------------------------------------- FID

#[test]
fn fid_of_a_set_against_itself_is_zero() {
    let a = random_set(60, 8, 1);
    let f = fid(&a, &a).unwrap();
    let (_, cov) = evaluation::metrics::linalg::mean_and_covariance("a", &a).unwrap();
    let scale = cov.trace();
    assert!(f <= 1e-6 * scale, "fid {f} vs trace {scale}");
}

#[test]
fn fid_of_a_mean_shift_is_the_squared_shift() {
    let a = random_set(80, 6, 2);
    let d = [0.5, -1.0, 2.0, 0.0, 0.25, 3.0];
    let d2: f64 = d.iter().map(|x| x * x).sum();
    let shifted: Vec<f64> = a
        .rows()
        .flat_map(|r| r.iter().zip(&d).map(|(x, s)| x + s).collect::<Vec<_>>())
        .collect();
    let b = FeatureSet::new(6, shifted).unwrap();
    let f = fid(&b, &a).unwrap();
    assert!((f - d2).abs() <= 1e-6 * d2, "fid {f} vs |d|² {d2}");
}

#[test]
fn frechet_distance_of_hand_computed_diagonal_gaussians() {
    // Σ1 = diag(4,1), Σ2 = diag(1,4): tr sqrt(Σ1Σ2) = tr diag(2,2) = 4,
    // so FID = |μ1-μ2|² + 5 + 5 - 8 = 1 + 2 with μ1 - μ2 = (1, 0).
    let a = GaussianStats {
        mean: DVector::from_vec(vec![1.0, 0.0]),
        cov: DMatrix::from_row_slice(2, 2, &[4.0, 0.0, 0.0, 1.0]),
    };
    let b = GaussianStats {
        mean: DVector::from_vec(vec![0.0, 0.0]),
        cov: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 4.0]),
    };
    assert!((frechet_distance(&a, &b).unwrap() - 3.0).abs() < 1e-12);
}

#[test]
fn fid_rejects_bad_sets() {
    let one = FeatureSet::new(3, vec![1.0, 2.0, 3.0]).unwrap();
    assert!(matches!(
        fid(&one, &one),
        Err(MetricsError::TooFew {
            needed: 2,
            got: 1,
            ..
        })
    ));
    let other = random_set(5, 4, 3);
    assert!(matches!(
        fid(&other, &random_set(5, 3, 3)),
        Err(MetricsError::DimensionMismatch { .. })
    ));
    assert_eq!(
        FeatureSet::new(2, vec![0.0, 1.0, f64::NAN, 2.0]),
        Err(MetricsError::NonFinite {
            what: "feature set",
            row: 1,
            column: 0
        })
    );
    assert!(matches!(
        FeatureSet::new(2, vec![0.0; 3]),
        Err(MetricsError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        FeatureSet::from_rows::<Vec<f64>>("x", &[]),
        Err(MetricsError::Empty { what: "x" })
    ));
}

// ---------------------------------------------------------------- kinetic features

#[test]
fn static_pose_has_zero_kinetic_features() {
    let cfg = FeatureConfig::physical(FPS).unwrap();
    let k = kinetic_features(&translated(40, |_| Vec3::ZERO), &cfg).unwrap();
    assert_eq!(k.len(), KINETIC_DIM);
    assert!(k.iter().all(|&v| v == 0.0), "{k:?}");
}

#[test]
fn constant_horizontal_speed_gives_v_squared() {
    // Bailando's "kinetic energy" is v² (unit mass, no ½): a body gliding at 1.5 m/s
    // along X has horizontal feature 2.25 m²/s², vertical 0 and no acceleration.
    let v = 1.5;
    let cfg = FeatureConfig::physical(FPS).unwrap();
    let k = kinetic_features(&translated(60, |t| Vec3::new(v * t, 0.0, 0.0)), &cfg).unwrap();
    for j in 0..NUM_JOINTS {
        let (h, vert, acc) = (k[3 * j], k[3 * j + 1], k[3 * j + 2]);
        assert!((h - 2.25).abs() < 1e-4, "joint {j}: horizontal {h}");
        assert!(vert.abs() < 1e-8, "joint {j}: vertical {vert}");
        assert!(acc < 1e-2, "joint {j}: expenditure {acc}");
    }
    // Bailando's hard-coded 1/60 s on 30 fps data doubles velocities: energies × 4.
    let kb = kinetic_features(
        &translated(60, |t| Vec3::new(v * t, 0.0, 0.0)),
        &FeatureConfig::bailando(),
    )
    .unwrap();
    assert!((kb[0] / k[0] - 4.0).abs() < 1e-4);
}

#[test]
fn vertical_speed_and_constant_acceleration() {
    let cfg = FeatureConfig::physical(FPS).unwrap();
    // Rising at 0.8 m/s: vertical feature 0.64, horizontal 0.
    let k = kinetic_features(&translated(45, |t| Vec3::new(0.0, 0.8 * t, 0.0)), &cfg).unwrap();
    assert!(
        (k[1] - 0.64).abs() < 1e-4 && k[0].abs() < 1e-8,
        "{:?}",
        &k[..3]
    );
    // x = ½·a·t² with a = 2 m/s²: every second difference is a·dt², so the energy
    // expenditure (mean |acceleration|) is a.
    let k = kinetic_features(&translated(45, |t| Vec3::new(t * t, 0.0, 0.0)), &cfg).unwrap();
    assert!((k[2] - 2.0).abs() < 0.02, "expenditure {}", k[2]);
}

#[test]
fn kinetic_features_reject_short_or_nan_motion() {
    let cfg = FeatureConfig::physical(FPS).unwrap();
    assert!(matches!(
        kinetic_features(&translated(2, |_| Vec3::ZERO), &cfg),
        Err(MetricsError::TooFew {
            needed: 3,
            got: 2,
            ..
        })
    ));
    let mut p = translated(10, |_| Vec3::ZERO);
    p[4][7].y = f32::NAN;
    assert!(matches!(
        kinetic_features(&p, &cfg),
        Err(MetricsError::NonFinite {
            row: 4,
            column: 7,
            ..
        })
    ));
    assert!(matches!(
        kinetic_features(&[], &cfg),
        Err(MetricsError::Empty { .. })
    ));
    assert!(matches!(
        FeatureConfig::physical(0.0),
        Err(MetricsError::InvalidParameter { name: "fps", .. })
    ));
}

// ---------------------------------------------------------------- geometric features

#[test]
fn hand_above_head_flips_the_hand_above_neck_feature() {
    let cfg = FeatureConfig::physical(FPS).unwrap();
    let rest = translated(20, |_| Vec3::ZERO);
    let g = geometric_features(&rest, &cfg).unwrap();
    assert_eq!(g.len(), GEOMETRIC_DIM);
    assert_eq!(g[GEOMETRIC_RIGHT_HAND_ABOVE_NECK], 0.0);
    assert_eq!(g[GEOMETRIC_LEFT_HAND_ABOVE_NECK], 0.0);

    // Right wrist 30 cm above the head in frames 10.. (frames 1..=19 are scored: 10 of
    // 19 have the hand up).
    let mut raised = rest.clone();
    for f in raised.iter_mut().skip(10) {
        f[Joint::RightWrist.index()] = f[Joint::Head.index()] + Vec3::new(0.0, 0.3, 0.0);
    }
    let g = geometric_features(&raised, &cfg).unwrap();
    assert!((g[GEOMETRIC_RIGHT_HAND_ABOVE_NECK] - 10.0 / 19.0).abs() < 1e-12);
    assert_eq!(g[GEOMETRIC_LEFT_HAND_ABOVE_NECK], 0.0);
    assert!(g.iter().all(|&v| (0.0..=1.0).contains(&v)));
}

#[test]
fn fast_root_feature_depends_on_speed_and_frame_time() {
    // f_fast(root, 2.3·hl): hl ≈ 0.257 m, threshold ≈ 0.59 m/s.
    let hl = BodyScale::bailando().humerus_m;
    assert!((hl - 0.2568).abs() < 1e-3, "hl {hl}");
    let cfg = FeatureConfig::physical(FPS).unwrap();
    let slow = geometric_features(&translated(30, |t| Vec3::new(0.3 * t, 0.0, 0.0)), &cfg).unwrap();
    let fast = geometric_features(&translated(30, |t| Vec3::new(1.0 * t, 0.0, 0.0)), &cfg).unwrap();
    assert_eq!(slow[31], 0.0);
    assert_eq!(fast[31], 1.0);
    // Bailando's 1/120 s frame time makes 0.3 m/s at 30 fps look like 1.2 m/s.
    let b = geometric_features(
        &translated(30, |t| Vec3::new(0.3 * t, 0.0, 0.0)),
        &FeatureConfig::bailando(),
    )
    .unwrap();
    assert_eq!(b[31], 1.0);
}

// ---------------------------------------------------------------- classic scores

fn clip(speed: f32, wave: f32) -> ClassicFeatures {
    let cfg = FeatureConfig::physical(FPS).unwrap();
    let mut p = translated(60, |t| Vec3::new(speed * t, 0.05 * (wave * t).sin(), 0.0));
    // Swing the right wrist so geometric features vary between clips.
    for (t, f) in p.iter_mut().enumerate() {
        let up = (t as f32 * wave / FPS).sin() * 0.6;
        f[Joint::RightWrist.index()] += Vec3::new(0.0, up, 0.0);
    }
    clip_features(&p, &cfg).unwrap()
}

#[test]
fn classic_scores_of_ground_truth_against_itself_and_a_collapsed_model() {
    let gt: Vec<ClassicFeatures> = (0..8)
        .map(|i| clip(0.2 + 0.15 * i as f32, 2.0 + i as f32))
        .collect();
    let own = classic_scores(&gt, &gt).unwrap();
    assert!(own.fid_k < 1e-6 && own.fid_g < 1e-6, "{own:?}");
    assert!(own.div_k > 1.0 && own.div_g > 0.0);

    // A "model" that always produces (nearly) the same dance: less diverse, far in FID.
    let collapsed: Vec<ClassicFeatures> = (0..8)
        .map(|i| clip(0.2 + 0.001 * i as f32, 2.0 + 0.01 * i as f32))
        .collect();
    let s = classic_scores(&collapsed, &gt).unwrap();
    assert!(s.fid_k > 1.0, "{s:?}");
    assert!(s.div_k < own.div_k / 5.0, "{s:?} vs {own:?}");
    assert!(matches!(
        classic_scores(&gt[..1], &gt),
        Err(MetricsError::TooFew { .. })
    ));
}

#[test]
fn diversity_is_mean_pairwise_distance() {
    // Points 0, 3, 4 on a line and (0,0),(3,0),(0,4) in the plane: distances 3, 4, 5.
    let s = FeatureSet::new(2, vec![0.0, 0.0, 3.0, 0.0, 0.0, 4.0]).unwrap();
    assert!((diversity(&s).unwrap() - 4.0).abs() < 1e-12);
}

// ---------------------------------------------------------------- BAS

const BEAT_FRAMES: usize = 20; // 90 BPM at 30 fps

fn beats_s(offset_frames: f64, count: usize) -> Vec<f64> {
    (1..=count)
        .map(|k| (k as f64 * BEAT_FRAMES as f64 + offset_frames) / f64::from(FPS))
        .collect()
}

#[test]
fn bas_is_one_when_speed_minima_sit_on_the_beats() {
    // Speed 1 − cos(2πt/P): zero exactly at every beat.
    let speed: Vec<f64> = (0..300)
        .map(|t| 1.0 - (2.0 * std::f64::consts::PI * t as f64 / BEAT_FRAMES as f64).cos())
        .collect();
    let on = bas_from_speed(&speed, &beats_s(0.0, 13), FPS).unwrap();
    assert!(on > 0.99, "on-beat BAS {on}");
    let off = bas_from_speed(&speed, &beats_s(10.0, 13), FPS).unwrap();
    assert!(off < 0.05, "half-beat-shifted BAS {off}");
}

#[test]
fn bas_from_joint_positions_and_from_servo_channels() {
    // A body that swings ±10 cm along X reversing on every beat: its speed is
    // ∝ |sin(πt/P)|, zero on the beats.
    let swing = |t: f32| {
        Vec3::new(
            0.1 * (std::f32::consts::PI * t * FPS / BEAT_FRAMES as f32).cos(),
            0.0,
            0.0,
        )
    };
    let p = translated(300, swing);
    let on = bas(&p, &beats_s(0.0, 13), FPS).unwrap();
    let off = bas(&p, &beats_s(10.0, 13), FPS).unwrap();
    // Speed sample t is the step t → t+1, so a reversal on frame kP makes samples kP−1
    // and kP equal and the detected beat may sit one frame early: exp(−1/18) ≈ 0.946
    // (Bailando has the same half-frame offset).
    assert!(on > 0.94, "on-beat BAS {on}");
    assert!(off < 0.1 && off < on / 5.0, "shifted BAS {off}");

    // The same swing as three servo angles (degrees), as telemetry `pos:` columns.
    let data: Vec<f32> = (0..300)
        .flat_map(|t| {
            let c = (std::f32::consts::PI * t as f32 / BEAT_FRAMES as f32).cos();
            [30.0 * c, -12.0 * c, 5.0 * c + 90.0]
        })
        .collect();
    let on = bas_from_channels(&data, 3, FPS, &beats_s(0.0, 13)).unwrap();
    let off = bas_from_channels(&data, 3, FPS, &beats_s(10.0, 13)).unwrap();
    assert!(on > 0.94 && off < 0.1, "channels: on {on}, off {off}");
    // Speed of the channel signal equals mean |Δangle| per frame.
    let sp = evaluation::metrics::bas::channel_speed(&data[..6], 3).unwrap();
    let want = (data[3] - data[0]).abs() + (data[4] - data[1]).abs() + (data[5] - data[2]).abs();
    assert!((sp[0] - f64::from(want) / 3.0).abs() < 1e-6);
    assert_eq!(joint_speed(&p).unwrap().len(), 299);
}

#[test]
fn bas_of_a_static_pose_is_zero_and_bad_input_is_typed() {
    let still = translated(100, |_| Vec3::ZERO);
    assert_eq!(bas(&still, &beats_s(0.0, 4), FPS).unwrap(), 0.0);
    // No beat inside the clip.
    assert!(matches!(
        bas(&still, &[100.0], FPS),
        Err(MetricsError::NoMusicBeats { .. })
    ));
    assert!(matches!(
        bas(&still, &[f64::NAN], FPS),
        Err(MetricsError::NonFinite {
            what: "music beats",
            ..
        })
    ));
    assert!(matches!(
        bas_from_channels(&[1.0; 7], 3, FPS, &[0.1]),
        Err(MetricsError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        bas_from_channels(&[1.0; 6], 0, FPS, &[0.1]),
        Err(MetricsError::DimensionMismatch { .. })
    ));
    let mut nan = still.clone();
    nan[3][0].x = f32::NAN;
    assert!(matches!(
        bas(&nan, &[0.5], FPS),
        Err(MetricsError::NonFinite {
            row: 3,
            column: 0,
            ..
        })
    ));
}

// ---------------------------------------------------------------- physical

#[test]
fn planted_feet_do_not_skate_and_sliding_feet_do() {
    let cfg = ContactConfig::default();
    let planted = foot_skating(&translated(30, |_| Vec3::ZERO), FPS, &cfg).unwrap();
    assert!(planted.contact_share > 0.0, "{planted:?}");
    assert_eq!(planted.mean_speed_m_s, 0.0);

    let sliding =
        foot_skating(&translated(30, |t| Vec3::new(0.0, 0.0, 0.5 * t)), FPS, &cfg).unwrap();
    assert!((sliding.mean_speed_m_s - 0.5).abs() < 1e-4, "{sliding:?}");
    assert_eq!(sliding.contact_share, planted.contact_share);

    // Feet 1 m in the air are never in contact, however they move.
    let flying =
        foot_skating(&translated(30, |t| Vec3::new(2.0 * t, 1.0, 0.0)), FPS, &cfg).unwrap();
    assert_eq!(flying.contact_share, 0.0);
    assert_eq!(flying.mean_speed_m_s, 0.0);
}

#[test]
fn ground_penetration_depth_and_share() {
    let cfg = ContactConfig::default();
    let standing = ground_penetration(&translated(10, |_| Vec3::ZERO), &cfg).unwrap();
    assert_eq!(standing.frame_share, 0.0);
    assert!(standing.mean_depth_m < cfg.penetration_tolerance_m);

    // Sink the body 20 cm in the second half of the clip.
    let lowest_rest = [
        Joint::LeftAnkle,
        Joint::RightAnkle,
        Joint::LeftFoot,
        Joint::RightFoot,
    ]
    .iter()
    .map(|j| f64::from(standing_pose_height(*j)))
    .fold(f64::INFINITY, f64::min);
    let p = translated(10, |t| {
        if t * FPS >= 4.5 {
            Vec3::new(0.0, -0.2, 0.0)
        } else {
            Vec3::ZERO
        }
    });
    let pen = ground_penetration(&p, &cfg).unwrap();
    let depth = 0.2 - lowest_rest.max(0.0);
    assert!((pen.max_depth_m - depth).abs() < 1e-5, "{pen:?} vs {depth}");
    assert!((pen.mean_depth_m - depth / 2.0).abs() < 1e-5);
    assert_eq!(pen.frame_share, 0.5);
}

fn standing_pose_height(j: Joint) -> f32 {
    standing()[j.index()].y
}

#[test]
fn joint_positions_from_a_motion_match_the_rest_pose() {
    let skel = Skeleton::smpl_neutral();
    let mut pose = Pose::rest();
    pose.root = Vec3::new(0.0, skel.pelvis_height_m(), 0.0);
    let m = Motion::from_poses(FPS, &[pose, pose]).unwrap();
    let p = joint_positions(&skel, &m).unwrap();
    assert_eq!(p.len(), 2);
    for (a, b) in p[1].iter().zip(standing()) {
        assert!((*a - b).length() < 1e-5);
    }
    let empty = Motion::new(FPS, vec![]).unwrap();
    assert!(matches!(
        joint_positions(&skel, &empty),
        Err(MetricsError::Empty { .. })
    ));
}

// ---------------------------------------------------------------- retrieval maths

#[test]
fn recall_and_ranks_on_a_constructed_similarity_matrix() {
    #[rustfmt::skip]
    let sim = [
        0.9, 0.1, 0.2, 0.3, // own 0.9 is best → rank 1
        0.5, 0.4, 0.6, 0.1, // two better → rank 3
        0.2, 0.2, 0.2, 0.2, // all tied → pessimistic rank 4
        0.1, 0.9, 0.8, 0.85, // one better → rank 2
    ];
    let ranks = ranks_from_similarity(&sim, 4).unwrap();
    assert_eq!(ranks, vec![1, 3, 4, 2]);
    assert_eq!(recall_at_k(&ranks, 1).unwrap(), 0.25);
    assert_eq!(recall_at_k(&ranks, 2).unwrap(), 0.5);
    assert_eq!(recall_at_k(&ranks, 3).unwrap(), 0.75);
    assert_eq!(recall_at_k(&ranks, 5).unwrap(), 1.0);
    assert_eq!(median_rank(&ranks).unwrap(), 2.5);
    assert_eq!(mean_rank(&ranks).unwrap(), 2.5);
    assert!(matches!(
        recall_at_k(&ranks, 0),
        Err(MetricsError::InvalidParameter { name: "k", .. })
    ));
    assert!(matches!(
        ranks_from_similarity(&sim[..15], 4),
        Err(MetricsError::LengthMismatch { .. })
    ));
}

#[test]
fn retrieval_scores_from_embeddings() {
    // 12 clips: music i = e_i (one-hot in 12-d); generated dance i points at music
    // (i + 1) mod 12 for the first 6 clips, at its own music otherwise.
    let n = 12;
    let onehot = |i: usize| {
        (0..n)
            .map(|k| if k == i { 1.0 } else { 0.0 })
            .collect::<Vec<f64>>()
    };
    let music = FeatureSet::from_rows("music", &(0..n).map(onehot).collect::<Vec<_>>()).unwrap();
    let generated: Vec<Vec<f64>> = (0..n)
        .map(|i| onehot(if i < 6 { (i + 1) % n } else { i }))
        .collect();
    let generated = FeatureSet::from_rows("generated", &generated).unwrap();
    let s = retrieval_scores(&generated, &music, &music, Similarity::Cosine).unwrap();
    // Own music has similarity 0 for the first six: one candidate is better and the 10
    // others tie with it → pessimistic rank 12.
    assert_eq!(s.r_at_5, 0.5);
    assert_eq!(s.r_at_10, 0.5);
    assert_eq!(s.mean_rank, (6.0 * 12.0 + 6.0) / 12.0);
    assert_eq!(s.median_rank, 6.5);
    let sqrt2 = 2f64.sqrt();
    assert!((s.mm_dist - sqrt2 / 2.0).abs() < 1e-12);
    assert!((s.m_dist - sqrt2 / 2.0).abs() < 1e-12);
    // Dances 5 and 6 both point at e_6: one of the 66 pairs is at distance 0.
    assert!((s.div - sqrt2 * 65.0 / 66.0).abs() < 1e-12);
    assert!(s.fid >= 0.0);

    let short = FeatureSet::from_rows("short", &(0..3).map(onehot).collect::<Vec<_>>()).unwrap();
    assert!(matches!(
        retrieval_scores(&generated, &short, &music, Similarity::Cosine),
        Err(MetricsError::LengthMismatch {
            left: 12,
            right: 3,
            ..
        })
    ));
}

// ---------------------------------------------------------------- cross-check

/// A 150-frame synthetic dance: every joint of the standing pose swings on its own
/// pseudo-random sinusoids while the body drifts.
fn synthetic_clip() -> Vec<JointPositions> {
    let rest = standing();
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) as f32
    };
    let amp: Vec<[f32; 6]> = (0..24)
        .map(|_| [rnd(), rnd(), rnd(), rnd(), rnd(), rnd()])
        .collect();
    (0..150)
        .map(|t| {
            let tt = t as f32 / 30.0;
            let mut f = rest;
            for (j, p) in f.iter_mut().enumerate() {
                let a = amp[j];
                *p += Vec3::new(
                    0.4 * a[0] * (tt * (1.0 + 4.0 * a[3]) + a[4] * 6.0).sin(),
                    0.5 * a[1] * (tt * (1.0 + 5.0 * a[4]) + a[5] * 6.0).sin() - 0.05,
                    0.4 * a[2] * (tt * (1.0 + 3.0 * a[5]) + a[3] * 6.0).cos(),
                ) + Vec3::new(-0.6 * tt, 0.0, 0.1 * tt);
            }
            f
        })
        .collect()
}

#[test]
fn features_and_bas_match_the_bailando_reference_on_a_synthetic_clip() {
    // Oracle values from running a NumPy/SciPy transcription of Bailando's
    // kinetic.py / manual_new.py / beat_align_score.py on this clip (Bailando's frame
    // times 1/60 and 1/120): geometric features as frame counts out of 149 scored frames.
    let p = synthetic_clip();
    let cfg = FeatureConfig::bailando();
    #[rustfmt::skip]
    let counts = [
        25, 104, 38, 69, 71, 71, 24, 139, 149, 57, 57, 61, 149, 149, 38, 46,
        43, 52, 55, 21, 69, 149, 148, 143, 127, 63, 108, 25, 20, 0, 0, 149,
    ];
    let g = geometric_features(&p, &cfg).unwrap();
    for (i, (&got, want)) in g.iter().zip(counts).enumerate() {
        assert!(
            (got * 149.0 - f64::from(want)).abs() < 1e-9,
            "feature {i}: {got}"
        );
    }
    let k = kinetic_features(&p, &cfg).unwrap();
    let want = [
        (0, 2.6174262183734265),
        (1, 2.309335995183562),
        (2, 7.619911180666568),
        (45, 4.531281524523486),
        (46, 4.255517823345838),
        (47, 25.00642807565419),
        (63, 2.213642388228738),
        (64, 0.14117443954597927),
        (65, 4.653663513815326),
    ];
    for (i, w) in want {
        assert!((k[i] - w).abs() < 1e-5 * w, "kinetic {i}: {} vs {w}", k[i]);
    }
    let beats: Vec<f64> = (1..12).map(|k| k as f64 * 0.41 + 0.07).collect();
    let b = bas(&p, &beats, FPS).unwrap();
    assert!((b - 0.30278816201438674).abs() < 1e-9, "BAS {b}");
}
