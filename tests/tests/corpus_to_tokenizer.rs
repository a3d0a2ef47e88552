//! The training path end to end: `data synth` writes a corpus, `train tokenizer --data`
//! reads it through the dataset reader (with its split), `eval tokenizer` scores the
//! result on the held-out clips.

use mathdance_e2e::mathdance;

fn run_ok(args: &[&str]) -> String {
    let out = mathdance().args(args).output().expect("run mathdance");
    assert!(
        out.status.success(),
        "mathdance {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn synth_corpus_trains_a_tokenizer_that_eval_scores() {
    let dir = tempfile::tempdir().expect("temp dir");
    let corpus = dir.path().join("corpus");
    let model_dir = dir.path().join("tok");
    let (corpus_s, model_s) = (corpus.to_string_lossy(), model_dir.to_string_lossy());
    run_ok(&[
        "data",
        "synth",
        "--out",
        &corpus_s,
        "--minutes",
        "1.5",
        "--seed",
        "3",
    ]);
    run_ok(&[
        "train",
        "tokenizer",
        "--data",
        &corpus_s,
        "--config",
        "configs/model/edge.toml",
        "--out",
        &model_s,
        "--seed",
        "1",
        "--max-steps",
        "2",
    ]);
    // a run finished at a lower rate: resume continues the log where it stopped
    run_ok(&[
        "train",
        "tokenizer",
        "--data",
        &corpus_s,
        "--out",
        &model_s,
        "--seed",
        "1",
        "--max-steps",
        "3",
        "--resume",
        "--learning-rate",
        "1e-4",
    ]);
    let log = std::fs::read_to_string(model_dir.join("loss_log.csv")).expect("loss log");
    let steps: Vec<&str> = log
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    assert_eq!(steps, ["1", "2", "3"], "{log}");
    for file in [
        "tokenizer.toml",
        "norm.json",
        "tokenizer.safetensors",
        "loss_log.csv",
    ] {
        assert!(
            model_dir.join(file).exists(),
            "{file} missing from the model folder"
        );
    }
    let json = run_ok(&[
        "eval",
        "tokenizer",
        "--model",
        &model_s,
        "--data",
        &corpus_s,
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).expect("eval prints JSON");
    for key in [
        "joints_mae",
        "smpl_mae",
        "mpjpe_mm",
        "cur_t1_upper",
        "cur_t1_lower",
    ] {
        let x = v[key].as_f64().unwrap_or(f64::NAN);
        assert!(x.is_finite() && x >= 0.0, "{key} = {x} in {json}");
    }
    // Two steps cannot have learned much, but the held-out clips were tokenised and the
    // utilisation shares are nested (more than 10 uses ⊂ more than 5 ⊂ more than 1).
    assert!(v["tokens"].as_u64().unwrap_or(0) > 0, "no tokens in {json}");
    for branch in ["upper", "lower"] {
        let cur = |t: u32| v[format!("cur_t{t}_{branch}")].as_f64().unwrap_or(f64::NAN);
        assert!(
            cur(10) <= cur(5) && cur(5) <= cur(1) && cur(1) <= 1.0,
            "{json}"
        );
    }
}

/// Runs mathdance expecting exit code 1 and a one-line error; returns the line.
fn run_err(args: &[&str]) -> String {
    let out = mathdance().args(args).output().expect("run mathdance");
    assert_eq!(out.status.code(), Some(1), "mathdance {args:?}");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    err
}

#[test]
fn train_on_a_missing_dataset_is_one_line_naming_the_folder() {
    let err = run_err(&[
        "train",
        "tokenizer",
        "--data",
        "no/such/corpus",
        "--out",
        "/tmp/x",
    ]);
    assert!(err.contains("no/such/corpus"), "names the folder: {err}");
}

#[test]
fn a_bad_learning_rate_is_one_line_naming_it() {
    for stage in ["tokenizer", "generator"] {
        let mut args = vec![
            "train",
            stage,
            "--data",
            "no/such/corpus",
            "--out",
            "/tmp/x",
        ];
        if stage == "generator" {
            args.extend(["--tokenizer", "no/such/tokenizer"]);
        }
        args.extend(["--learning-rate", "0"]);
        let err = run_err(&args);
        assert!(
            err.contains("learning_rate"),
            "{stage}: names the rate: {err}"
        );
    }
}
