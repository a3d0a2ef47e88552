//! Tokenizer behaviour: FSQ codes, gradients through every parameter, training, saving
//! and loading, evaluation, and the tensor FK against retarget's.

use candle_core::{Device, Tensor, Var};
use candle_nn::VarMap;
use corpus::random_smooth_motion;
use evaluation::tokenizer::{evaluate, motion_errors};
use nets::fk_tensor::FkTensor;
use nets::fsq::Fsq;
use nets::tokenizer::{
    PoseNorm, QuantizerKind, RootCoding, Tokenizer, TokenizerConfig, TokenizerError,
    TokenizerModel, TokenizerTrainConfig, CONFIG_FILE, WEIGHTS_FILE,
};
use retarget::fk::forward_kinematics_motion;
use retarget::motion::{Motion, FRAME_DIMS};
use retarget::skeleton::Skeleton;
use training::tokenizer::{batch_tensor, train_tokenizer, TrainOptions};

fn tiny_config(quantizer: QuantizerKind) -> TokenizerConfig {
    TokenizerConfig {
        window_frames: 64,
        feature_dim: 24,
        encoder_kernel: 4,
        decoder_kernel: 3,
        levels: vec![8, 5, 5, 5],
        quantizer,
        vq_codes: 1000,
        vq_code_dim: None,
        vq_commitment: 0.25,
        root: RootCoding::Absolute,
        train: TokenizerTrainConfig {
            batch_size: 4,
            learning_rate: 3e-3,
            epochs: 1,
            window_stride: 16,
            checkpoint_every: 50,
            // An overfitting check: the same windows every epoch, unturned.
            augment: false,
            ..Default::default()
        },
    }
}

fn clips(n: usize, frames: usize) -> Vec<Motion> {
    (0..n)
        .map(|i| random_smooth_motion(100 + i as u64, frames).unwrap())
        .collect()
}

#[test]
fn fsq_index_code_bijection_over_all_1000_codes() {
    let fsq = Fsq::paper();
    assert_eq!(fsq.codebook_size(), 1000);
    let all: Vec<u16> = (0..1000).collect();
    let codes = fsq.indices_to_codes(&all, &Device::Cpu).unwrap();
    assert_eq!(codes.dims(), &[1000, 4]);
    assert_eq!(fsq.codes_to_indices(&codes).unwrap(), all);
    // Distinct indices give distinct codes.
    let rows: Vec<Vec<f32>> = codes.to_vec2().unwrap();
    let mut uniq: Vec<String> = rows.iter().map(|r| format!("{r:?}")).collect();
    uniq.sort();
    uniq.dedup();
    assert_eq!(uniq.len(), 1000);
    // Latents placed inside each code's rounding cell quantize to that code: the
    // bound → round → index path is onto all 1000 codes and agrees with the table.
    let levels = [8f32, 5.0, 5.0, 5.0];
    let mut z = Vec::new();
    for r in &rows {
        for (i, &q) in r.iter().enumerate() {
            let l = levels[i];
            let hw = (l / 2.0).floor();
            let half_l = (l - 1.0) * (1.0 - 1e-3) / 2.0;
            let offset = if l as u32 % 2 == 0 { 0.5 } else { 0.0 };
            let shift = (offset / half_l).atanh();
            // Integer level, nudged 0.3 of a step towards the centre (stays in its cell).
            let level = q * hw;
            let v = level + offset - 0.3 * (level + offset).signum();
            z.push((v / half_l).atanh() - shift);
        }
    }
    let z = Tensor::from_vec(z, (1000, 4), &Device::Cpu).unwrap();
    let q = fsq.quantize(&z).unwrap();
    assert_eq!(fsq.codes_to_indices(&q).unwrap(), all);
    // Any latent, however large, lands on a valid code.
    let wild = Tensor::new(
        &[[-1e6f32, 1e6, 0.0, -3.0], [50.0, -50.0, 2.0, 0.1]],
        &Device::Cpu,
    )
    .unwrap();
    let idx = fsq.codes_to_indices(&fsq.quantize(&wild).unwrap()).unwrap();
    assert!(idx.iter().all(|&i| i < 1000));
}

#[test]
fn batch_gradient_is_the_sum_of_item_gradients() {
    // Guards against wrong backward passes for batches (candle 0.11.1's conv1d kernel
    // gradient is wrong for batch > 1, which silently stalls training).
    let cfg = tiny_config(QuantizerKind::Fsq);
    let data = clips(2, 64);
    let norm = PoseNorm::from_motions(&data);
    let varmap = VarMap::new();
    let model = TokenizerModel::init(&cfg, &norm, &varmap, 2, &Device::Cpu).unwrap();
    let sq_err = |w: &[(usize, usize)]| {
        let x = batch_tensor(&data, w, 64, &Device::Cpu).unwrap();
        let r = model.reconstruct(&x).unwrap().frames;
        (r - x).unwrap().sqr().unwrap().sum_all().unwrap()
    };
    let both = sq_err(&[(0, 0), (1, 0)]).backward().unwrap();
    let a = sq_err(&[(0, 0)]).backward().unwrap();
    let b = sq_err(&[(1, 0)]).backward().unwrap();
    let vars = varmap.data().lock().unwrap();
    for (name, var) in vars.iter() {
        let t = var.as_tensor();
        let sum = (a.get(t).unwrap() + b.get(t).unwrap()).unwrap();
        let scale = sum
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        let diff = (both.get(t).unwrap() - &sum)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(
            diff <= 1e-3 * scale.max(1.0),
            "{name}: {diff} vs scale {scale}"
        );
    }
}

fn assert_every_parameter_gets_a_gradient(quantizer: QuantizerKind, root: RootCoding) {
    let mut cfg = tiny_config(quantizer);
    cfg.root = root;
    let data = clips(2, 64);
    let norm = PoseNorm::from_coded_motions(root, &data);
    let varmap = VarMap::new();
    let model = TokenizerModel::init(&cfg, &norm, &varmap, 1, &Device::Cpu).unwrap();
    let x = batch_tensor(&data, &[(0, 0), (1, 0)], 64, &Device::Cpu).unwrap();
    let loss = model.loss(&x).unwrap();
    let grads = loss.total.backward().unwrap();
    let vars = varmap.data().lock().unwrap();
    assert!(vars.len() >= 20, "only {} parameters", vars.len());
    let mut names: Vec<&String> = vars.keys().collect();
    names.sort();
    for name in names {
        let var: &Var = &vars[name];
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("{name} receives no gradient"));
        let mag = g
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(
            mag > 0.0 && mag.is_finite(),
            "{name}: gradient magnitude {mag}"
        );
    }
}

#[test]
fn every_fsq_tokenizer_parameter_receives_a_gradient() {
    assert_every_parameter_gets_a_gradient(QuantizerKind::Fsq, RootCoding::Absolute);
}

#[test]
fn every_vq_tokenizer_parameter_receives_a_gradient() {
    assert_every_parameter_gets_a_gradient(QuantizerKind::Vq, RootCoding::Absolute);
}

#[test]
fn every_velocity_coded_tokenizer_parameter_receives_a_gradient() {
    assert_every_parameter_gets_a_gradient(QuantizerKind::Fsq, RootCoding::Velocity);
}

#[test]
fn tiny_training_run_halves_the_loss() {
    tiny_training_run_halves_the_loss_with(RootCoding::Absolute);
}

#[test]
fn a_velocity_coded_tiny_training_run_halves_the_loss() {
    tiny_training_run_halves_the_loss_with(RootCoding::Velocity);
}

fn tiny_training_run_halves_the_loss_with(root: RootCoding) {
    let mut cfg = tiny_config(QuantizerKind::Fsq);
    cfg.root = root;
    cfg.feature_dim = 32;
    cfg.train.epochs = 1000;
    let data = clips(4, 128);
    let dir = tempfile::tempdir().unwrap();
    let opts = TrainOptions {
        out_dir: dir.path().to_path_buf(),
        seed: 3,
        resume: false,
        max_steps: Some(200),
    };
    let mut losses = Vec::new();
    train_tokenizer(&cfg, &data, &opts, &mut |p| losses.push(p.log.total)).unwrap();
    let head: f32 = losses[..5].iter().sum::<f32>() / 5.0;
    let tail: f32 = losses[losses.len() - 5..].iter().sum::<f32>() / 5.0;
    assert!(
        tail <= 0.5 * head,
        "loss went from {head} to {tail}, less than a 50 % drop"
    );
    // The run left a loadable model and a log with one row per step.
    let tok = Tokenizer::load(dir.path()).unwrap();
    let (u, l) = tok.encode(&data[0]).unwrap();
    assert_eq!((u.len(), l.len()), (16, 16));
    let log = std::fs::read_to_string(dir.path().join("loss_log.csv")).unwrap();
    assert_eq!(log.lines().count(), 201);
}

#[test]
fn training_is_deterministic_and_resume_replays_the_same_steps() {
    let cfg = tiny_config(QuantizerKind::Fsq);
    let data = clips(3, 96);
    let run = |steps: usize, dir: &std::path::Path, resume: bool| {
        let opts = TrainOptions {
            out_dir: dir.to_path_buf(),
            seed: 9,
            resume,
            max_steps: Some(steps),
        };
        let mut losses = Vec::new();
        train_tokenizer(&cfg, &data, &opts, &mut |p| losses.push(p.log.total)).unwrap();
        losses
    };
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let straight = run(6, a.path(), false);
    assert_eq!(straight, run(6, b.path(), false), "same seed, same losses");
    let c = tempfile::tempdir().unwrap();
    let mut cfg_small = cfg.clone();
    cfg_small.train.checkpoint_every = 3;
    let opts = TrainOptions {
        out_dir: c.path().to_path_buf(),
        seed: 9,
        resume: false,
        max_steps: Some(3),
    };
    let mut first = Vec::new();
    train_tokenizer(&cfg_small, &data, &opts, &mut |p| first.push(p.log.total)).unwrap();
    let opts = TrainOptions {
        max_steps: Some(6),
        resume: true,
        ..opts
    };
    let mut rest = Vec::new();
    train_tokenizer(&cfg_small, &data, &opts, &mut |p| rest.push(p.log.total)).unwrap();
    first.extend(rest);
    assert_eq!(
        first, straight,
        "interrupted + resumed run equals the straight one"
    );
}

fn saved_random_tokenizer(dir: &std::path::Path, cfg: &TokenizerConfig) -> Tokenizer {
    let data = clips(1, 64);
    let norm = PoseNorm::from_coded_motions(cfg.root, &data);
    let varmap = VarMap::new();
    TokenizerModel::init(cfg, &norm, &varmap, 5, &Device::Cpu).unwrap();
    Tokenizer::save_parts(dir, cfg, &norm, &varmap).unwrap();
    Tokenizer::load(dir).unwrap()
}

#[test]
fn encode_and_decode_any_length_with_8_frames_per_token() {
    let dir = tempfile::tempdir().unwrap();
    let tok = saved_random_tokenizer(dir.path(), &tiny_config(QuantizerKind::Fsq));
    for frames in [1, 8, 13, 100] {
        let m = random_smooth_motion(1, frames).unwrap();
        let (u, l) = tok.encode(&m).unwrap();
        assert_eq!(u.len(), frames.div_ceil(8));
        assert_eq!(l.len(), u.len());
        assert!(u.iter().chain(&l).all(|&c| c < 1000));
        let d = tok.decode(&u, &l).unwrap();
        assert_eq!(d.num_frames(), 8 * u.len());
        assert_eq!(tok.reconstruct(&m).unwrap().num_frames(), frames);
    }
    let empty = Motion::new(30.0, vec![]).unwrap();
    assert_eq!(tok.encode(&empty).unwrap(), (vec![], vec![]));
}

#[test]
fn corrupt_or_mismatched_weights_give_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(QuantizerKind::Fsq);
    saved_random_tokenizer(dir.path(), &cfg);
    // Mismatch: the config asks for wider layers than the file holds.
    let mut wide = cfg.clone();
    wide.feature_dim = 32;
    std::fs::write(dir.path().join(CONFIG_FILE), wide.to_toml_string()).unwrap();
    let err = Tokenizer::load(dir.path()).unwrap_err();
    assert!(matches!(err, TokenizerError::Weights { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains(WEIGHTS_FILE) && msg.contains("shape"), "{msg}");
    // Corrupt: garbage bytes where the safetensors file was.
    std::fs::write(dir.path().join(CONFIG_FILE), cfg.to_toml_string()).unwrap();
    std::fs::write(dir.path().join(WEIGHTS_FILE), b"not a safetensors file").unwrap();
    let err = Tokenizer::load(dir.path()).unwrap_err();
    assert!(matches!(err, TokenizerError::Weights { .. }), "{err}");
    assert!(err.to_string().contains(WEIGHTS_FILE));
    // A config typo names the field.
    std::fs::write(
        dir.path().join(CONFIG_FILE),
        "[tokenizer]\nwindow_frames = 64\nfeature_dimm = 24\nlevels = [8,5,5,5]\n",
    )
    .unwrap();
    let err = Tokenizer::load(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("feature_dim") && err.contains(CONFIG_FILE),
        "{err}"
    );
}

#[test]
fn eval_metrics_on_a_fixture() {
    // Known errors: shifting the root 1 cm along x moves every joint 1 cm.
    let m = random_smooth_motion(4, 40).unwrap();
    let mut shifted = m.data().to_vec();
    for f in shifted.chunks_exact_mut(FRAME_DIMS) {
        f[0] += 0.01;
    }
    let shifted = Motion::new(30.0, shifted).unwrap();
    let e = motion_errors(&m, &shifted);
    assert!((e.mpjpe_mm - 10.0).abs() < 1e-3, "{e:?}");
    // The pose itself did not change: aligned at the pelvis, nothing is off.
    assert!(e.mpjpe_pelvis_mm < 1e-3, "{e:?}");
    assert!((e.joints_mae - 0.01 / 3.0).abs() < 1e-6, "{e:?}");
    assert!((e.smpl_mae - 0.01 / 147.0).abs() < 1e-7, "{e:?}");
    assert!((e.smpl_mse - 1e-4 / 147.0).abs() < 1e-9, "{e:?}");

    // The JSON of a whole evaluation has every field, and CUR counts codes.
    let dir = tempfile::tempdir().unwrap();
    let tok = saved_random_tokenizer(dir.path(), &tiny_config(QuantizerKind::Fsq));
    let data = clips(2, 50);
    let metrics = evaluate(&tok, &data).unwrap();
    let json: serde_json::Value = serde_json::to_value(&metrics).unwrap();
    for key in [
        "joints_mse",
        "joints_mae",
        "smpl_mse",
        "smpl_mae",
        "mpjpe_mm",
        "mpjpe_pelvis_mm",
        "cur_t1_upper",
        "cur_t5_upper",
        "cur_t10_upper",
        "cur_t1_lower",
        "cur_t5_lower",
        "cur_t10_lower",
    ] {
        let v = json[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing"));
        assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
    }
    assert_eq!(metrics.frames, 100);
    assert_eq!(metrics.tokens, 14);
    // CUR T@k counts the codes used MORE than k times.
    let mut counts = std::collections::BTreeMap::<u16, u32>::new();
    for code in data.iter().flat_map(|c| tok.encode(c).unwrap().0) {
        *counts.entry(code).or_default() += 1;
    }
    let used_more_than_once = counts.values().filter(|&&n| n > 1).count();
    assert!((metrics.cur_t1_upper - used_more_than_once as f64 / 1000.0).abs() < 1e-12);
    assert!(metrics.cur_t5_upper <= metrics.cur_t1_upper);
    assert!(metrics.mpjpe_mm >= 1000.0 * metrics.joints_mae);
}

#[test]
fn tensor_fk_matches_retarget_fk() {
    let skel = Skeleton::smpl_neutral();
    let m = random_smooth_motion(11, 30).unwrap();
    let fk = FkTensor::new(&skel, &Device::Cpu).unwrap();
    let x = Tensor::from_vec(m.data().to_vec(), (2, 15, FRAME_DIMS), &Device::Cpu).unwrap();
    let pos = fk.positions(&x).unwrap();
    assert_eq!(pos.dims(), &[2, 15, 24, 3]);
    let got: Vec<f32> = pos.flatten_all().unwrap().to_vec1().unwrap();
    let want: Vec<f32> = forward_kinematics_motion(&skel, &m)
        .iter()
        .flat_map(|f| f.positions.iter().flat_map(|p| p.to_array()))
        .collect();
    let worst = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(
        worst < 1e-5,
        "tensor FK differs from retarget FK by {worst} m"
    );
    // The joints actually move: the comparison is not between rest poses.
    let spread = want.iter().fold(0f32, |a, &b| a.max(b.abs()));
    assert!(spread > 0.5);
}

#[test]
fn edge_and_paper_configs_parse() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/model");
    let edge = TokenizerConfig::load(&root.join("edge.toml")).unwrap();
    let paper = TokenizerConfig::load(&root.join("paper.toml")).unwrap();
    assert_eq!(paper.feature_dim, 512);
    assert_eq!(paper.levels, vec![8, 5, 5, 5]);
    assert_eq!(paper.tokens_per_window(), 45);
    assert_eq!(edge.codebook_size(), 1000);
    assert_eq!((paper.train.beta1, paper.train.beta2), (0.5, 0.99));
}

/// Central finite difference of `f` at `x` along coordinate `i`.
fn finite_difference(f: &dyn Fn(&[f32]) -> f64, x: &[f32], i: usize, h: f32) -> f64 {
    let mut a = x.to_vec();
    let mut b = x.to_vec();
    a[i] += h;
    b[i] -= h;
    (f(&a) - f(&b)) / (2.0 * h as f64)
}

#[test]
fn tensor_fk_gradient_matches_finite_differences() {
    let skel = Skeleton::smpl_neutral();
    let fk = FkTensor::new(&skel, &Device::Cpu).unwrap();
    let m = random_smooth_motion(5, 2).unwrap();
    let x0 = m.data().to_vec();
    // A fixed random weighting of every joint coordinate, so each joint's gradient counts.
    let w: Vec<f32> = (0..2 * 24 * 3)
        .map(|i| ((i * 37 % 11) as f32 - 5.0) / 5.0)
        .collect();
    let wt = Tensor::from_vec(w.clone(), (2, 24, 3), &Device::Cpu).unwrap();
    let loss = |x: &[f32]| -> f64 {
        let t = Tensor::from_vec(x.to_vec(), (2, FRAME_DIMS), &Device::Cpu).unwrap();
        let p = fk.positions(&t).unwrap();
        (p * &wt)
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap() as f64
    };
    let var = candle_core::Var::from_vec(x0.clone(), (2, FRAME_DIMS), &Device::Cpu).unwrap();
    let p = fk.positions(var.as_tensor()).unwrap();
    let grads = (p * &wt).unwrap().sum_all().unwrap().backward().unwrap();
    let g: Vec<f32> = grads
        .get(var.as_tensor())
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    let mut worst = 0f64;
    for (i, &gi) in g.iter().enumerate() {
        let fd = finite_difference(&loss, &x0, i, 1e-2);
        worst = worst.max((fd - gi as f64).abs());
    }
    assert!(worst < 2e-2, "FK gradient off by {worst}");
    assert!(g.iter().map(|v| v.abs()).sum::<f32>() > 1.0);
}

#[test]
fn fused_gelu_matches_candles_gelu_and_its_gradient() {
    let xs: Vec<f32> = (0..401).map(|i| (i as f32 - 200.0) / 40.0).collect();
    let var = candle_core::Var::from_vec(xs.clone(), 401, &Device::Cpu).unwrap();
    let w = Tensor::from_vec(
        (0..401).map(|i| 1.0 + (i % 7) as f32).collect::<Vec<f32>>(),
        401,
        &Device::Cpu,
    )
    .unwrap();
    let ours = nets::nn::activation(var.as_tensor()).unwrap();
    let theirs = var.as_tensor().gelu().unwrap();
    let g1 = (&ours * &w).unwrap().sum_all().unwrap().backward().unwrap();
    let g2 = (&theirs * &w)
        .unwrap()
        .sum_all()
        .unwrap()
        .backward()
        .unwrap();
    let diff = |a: &Tensor, b: &Tensor| -> f32 {
        let a: Vec<f32> = a.to_vec1().unwrap();
        let b: Vec<f32> = b.to_vec1().unwrap();
        a.iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max)
    };
    assert!(diff(&ours, &theirs) < 1e-5);
    let (a, b) = (
        g1.get(var.as_tensor()).unwrap(),
        g2.get(var.as_tensor()).unwrap(),
    );
    assert!(diff(a, b) < 1e-4, "gradient differs by {}", diff(a, b));
}

#[test]
fn a_clip_moved_and_turned_on_the_floor_reconstructs_with_the_same_error() {
    let clip = random_smooth_motion(21, 96).unwrap();
    moved_and_turned_reconstructs_with_the_same_error(&clip, RootCoding::Absolute);
}

#[test]
fn a_velocity_coded_clip_moved_and_turned_reconstructs_with_the_same_error() {
    let clip = random_smooth_motion(21, 96).unwrap();
    moved_and_turned_reconstructs_with_the_same_error(&clip, RootCoding::Velocity);
}

/// The CMU salsa excerpt committed with its licence in `tests/data` (2.5 s of a held-out
/// take), at 30 fps.
fn real_salsa_excerpt() -> Motion {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/cmu_60_02_excerpt.bvh");
    retarget::bvh::read_bvh(&path).unwrap().resample(30.0)
}

#[test]
fn real_salsa_moved_5_m_and_turned_90_degrees_reconstructs_with_the_same_error() {
    let clip = real_salsa_excerpt();
    assert_eq!(clip.num_frames(), 75);
    for root in [RootCoding::Absolute, RootCoding::Velocity] {
        moved_and_turned_reconstructs_with_the_same_error(&clip, root);
    }
}

fn moved_and_turned_reconstructs_with_the_same_error(clip: &Motion, root: RootCoding) {
    use nets::augment::rotate_about_vertical;
    use nets::tokenizer::Placement;
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config(QuantizerKind::Fsq);
    cfg.root = root;
    let tok = saved_random_tokenizer(dir.path(), &cfg);
    let mut data = clip.data().to_vec();
    rotate_about_vertical(&mut data, std::f32::consts::FRAC_PI_2);
    for f in data.chunks_exact_mut(FRAME_DIMS) {
        f[0] += 5.0;
        f[2] -= 3.0;
    }
    let moved = Motion::new(clip.fps(), data).unwrap();
    let (rec_a, ua, la) = tok.reconstruct_with_codes(clip).unwrap();
    let (rec_b, ub, lb) = tok.reconstruct_with_codes(&moved).unwrap();
    assert_eq!((ua, la), (ub, lb), "the same dance gets the same codes");
    let (ea, eb) = (motion_errors(clip, &rec_a), motion_errors(&moved, &rec_b));
    assert!(
        (ea.mpjpe_mm - eb.mpjpe_mm).abs() <= 1.0,
        "{} vs {} mm",
        ea.mpjpe_mm,
        eb.mpjpe_mm
    );
    // The placement of a turned clip is undone exactly (up to rounding).
    let p = Placement::of(moved.frame(0));
    assert!((p.x_m - (clip.frame(0)[2] + 5.0)).abs() < 1e-4, "{p:?}");
    let mut back = moved.data().to_vec();
    p.to_canonical(&mut back);
    p.restore(&mut back);
    let worst = back
        .iter()
        .zip(moved.data())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "{worst}");
}

#[test]
fn takes_shorter_than_a_window_still_train_with_their_last_frame_held() {
    // window_frames = 64: a 40-frame take gives one window, a 10-frame one (under a
    // quarter of a window) none.
    let cfg = tiny_config(QuantizerKind::Fsq);
    let run = |data: &[Motion]| {
        let dir = tempfile::tempdir().unwrap();
        let opts = TrainOptions {
            out_dir: dir.path().to_path_buf(),
            seed: 1,
            resume: false,
            max_steps: Some(2),
        };
        train_tokenizer(&cfg, data, &opts, &mut |_| {}).map(|s| s.windows)
    };
    assert_eq!(run(&clips(2, 40)).unwrap(), 2);
    let e = run(&clips(2, 10)).unwrap_err().to_string();
    assert!(e.contains("none of the 2 clips has 16 frames"), "{e}");
}
