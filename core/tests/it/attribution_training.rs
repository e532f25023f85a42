//! Training reduces the loss and separates a synthetic but non-trivial dataset; models
//! round-trip through safetensors; training is deterministic; the risk head plugs into
//! candidate scoring.
#![allow(clippy::unwrap_used)]
#![cfg(feature = "train")]

use gtpfa::attribution::features::{DFeatures, risk_features, xg_features};
use gtpfa::attribution::fusion::{FusionConfig, FusionScope};
use gtpfa::attribution::knn::KnnConfig;
use gtpfa::attribution::labels::{LabelConfig, LabelKind, weak_labels};
use gtpfa::attribution::metrics::{Confusion, reliability};
use gtpfa::attribution::nn::{Discriminator, Embedder, RiskHead, diagnose};
use gtpfa::attribution::synthetic::pull_tool_run as synthetic_run;
use gtpfa::attribution::train::{
    EClass, EmbedderObjective, TrainConfig, train_discriminator, train_embedder, train_risk_head,
};
use gtpfa::attribution::{Mode, ModeProbs};
use gtpfa::episode::EpisodeRecord;
use gtpfa::pipeline::{NoRisk, RiskModel, SelectionWeights, score_candidates};
use gtpfa::prior::{PriorVerdict, Verdict};

const PARTS: [&str; 1] = ["hook"];

fn parts() -> Vec<String> {
    PARTS.iter().map(|s| (*s).to_string()).collect()
}

/// Rows of the labelled failures: D features, x_g, target, grasp index.
struct Labelled {
    d: Vec<DFeatures>,
    xg: Vec<Vec<f32>>,
    target: Vec<ModeProbs>,
    grasp: Vec<usize>,
}

fn labelled_failures(recs: &[EpisodeRecord]) -> Labelled {
    let set = weak_labels(recs, &parts(), &LabelConfig::default()).unwrap();
    let vocab = vec!["pull-cube-tool".to_string()];
    let mut l = Labelled { d: vec![], xg: vec![], target: vec![], grasp: vec![] };
    for lab in set.labels.iter().filter(|l| matches!(l.kind, LabelKind::Mode(_))) {
        let r = &recs[lab.record];
        l.d.push(DFeatures::of(r, &vocab));
        l.xg.push(xg_features(r, &parts()));
        l.target.push(lab.target.unwrap());
        l.grasp.push(r.grasp_index);
    }
    l
}

fn macro_f1(probs: &[ModeProbs], targets: &[ModeProbs]) -> f32 {
    let pred: Vec<Mode> = probs.iter().map(|p| Mode::argmax(*p)).collect();
    let truth: Vec<Mode> = targets.iter().map(|t| Mode::argmax(*t)).collect();
    Confusion::from_pairs(&truth, &pred).unwrap().macro_f1()
}

fn d_config() -> TrainConfig {
    // The paper's epochs and learning rate; a smaller batch, because this dataset has ~1k rows
    // (batch 1024 would make one step per epoch).
    TrainConfig { batch_size: 64, ..TrainConfig::discriminator() }
}

#[test]
fn discriminator_learns_and_round_trips() {
    let recs = synthetic_run(160, 10, 1);
    let l = labelled_failures(&recs);
    let counts = Mode::ALL.map(|m| l.target.iter().filter(|t| Mode::argmax(**t) == m).count());
    assert!(counts.iter().all(|&c| c >= 40), "every mode needs examples: {counts:?}");
    let (d, hist) = train_discriminator(&l.d, &l.target, vec!["pull-cube-tool".into()], &d_config()).unwrap();
    let (first, last) = (hist.train_loss[0], *hist.train_loss.last().unwrap());
    assert!(last < 0.5 * first, "training loss went from {first} to {last}");
    assert!(*hist.val_accuracy.last().unwrap() > 0.85, "validation accuracy {:?}", hist.val_accuracy.last());
    // Unseen records of a fresh run.
    let test = labelled_failures(&synthetic_run(60, 10, 2));
    let f1 = macro_f1(&d.predict(&test.d).unwrap(), &test.target);
    assert!(f1 > 0.85, "D macro-F1 on a fresh run {f1}");
    // Round trip through safetensors + JSON.
    let back = Discriminator::from_bytes(&d.config_json().unwrap(), &d.to_safetensors().unwrap()).unwrap();
    assert_eq!(back.predict(&test.d).unwrap(), d.predict(&test.d).unwrap(), "reloaded D must predict the same");
    // Deterministic: the same seed gives the same weights.
    let short = TrainConfig { epochs: 3, ..d_config() };
    let a = train_discriminator(&l.d, &l.target, vec!["pull-cube-tool".into()], &short).unwrap().0;
    let b = train_discriminator(&l.d, &l.target, vec!["pull-cube-tool".into()], &short).unwrap().0;
    assert_eq!(a.to_safetensors().unwrap(), b.to_safetensors().unwrap(), "training is not deterministic");
    // Bad input is an error naming the row.
    let mut bad = l.d.clone();
    bad[3].xi[0] = f32::NAN;
    let e = train_discriminator(&bad, &l.target, vec!["pull-cube-tool".into()], &short).unwrap_err().to_string();
    assert!(e.contains("row 3") || e.contains("not finite"), "{e}");
    assert!(Discriminator::from_bytes(&d.config_json().unwrap(), b"not safetensors").is_err());
}

#[test]
fn embedding_prior_generalises_to_unseen_grasps_and_fusion_uses_it() {
    let recs = synthetic_run(160, 10, 3);
    let set = weak_labels(&recs, &parts(), &LabelConfig::default()).unwrap();
    let (mut rows, mut classes) = (vec![], vec![]);
    for lab in &set.labels {
        if let Some(c) = EClass::of(lab.kind, lab.target) {
            rows.push(xg_features(&recs[lab.record], &parts()));
            classes.push(c);
        }
    }
    let cfg = TrainConfig { epochs: 60, ..TrainConfig::embedder() };
    let (e, hist) = train_embedder(&rows, &classes, parts(), &EmbedderObjective::default(), &cfg).unwrap();
    let (first, last) = (hist.train_loss[0], *hist.train_loss.last().unwrap());
    // The contrastive term has a floor well above 0 (many positives per anchor).
    assert!(last < 0.9 * first, "E loss went from {first} to {last}");
    assert!(!e.bank.is_empty());
    // Unseen grasp conditions (a fresh run): the kNN prior alone separates the modes.
    let test = labelled_failures(&synthetic_run(60, 10, 4));
    let priors = e.priors(&test.xg, &KnnConfig::default()).unwrap();
    let p_e: Vec<ModeProbs> = priors.iter().map(|p| p.as_ref().unwrap().p).collect();
    let f1 = macro_f1(&p_e, &test.target);
    assert!(f1 > 0.75, "E-only macro-F1 on unseen grasps {f1}");
    // Round trip keeps the bank.
    let back = Embedder::from_bytes(&e.config_json().unwrap(), &e.to_safetensors().unwrap()).unwrap();
    assert_eq!(back.bank.len(), e.bank.len());
    assert_eq!(back.embed(&test.xg[..5]).unwrap(), e.embed(&test.xg[..5]).unwrap());
    // Fusion with a weak D: an untrained D is unsure, so the prior decides in scope.
    let d = Discriminator::init(gtpfa::attribution::nn::DiscriminatorConfig::new(vec!["pull-cube-tool".into()]), 0)
        .unwrap();
    let all = FusionConfig { scope: FusionScope::All, ..Default::default() };
    let diag = diagnose(&d, &e, &test.d, &test.xg, &KnnConfig::default(), &all).unwrap();
    let fused: Vec<ModeProbs> = diag.iter().map(|x| x.fused.p).collect();
    let d_only: Vec<ModeProbs> = diag.iter().map(|x| x.p_d).collect();
    assert!(macro_f1(&fused, &test.target) > macro_f1(&d_only, &test.target) + 0.2, "fusion must help an unsure D");
}

#[test]
fn risk_head_regresses_and_scores_candidates() {
    use gtpfa::check::{CheckConfig, check_grasps};
    use gtpfa::sampler::AntipodalSampler;
    let task = gtpfa::assets::task("pull-cube-tool").unwrap();
    let gripper = gtpfa::gripper::Gripper::panda();
    let target = task.target_object();
    let grasps = AntipodalSampler::new(&target.model, &gripper).sample(400, 5);
    let reports = check_grasps(&task.scene, task.target, &gripper, &grasps, &CheckConfig::default());
    let verdict = PriorVerdict { verdict: Verdict::Keep, s_prior: 0.0, code: "neutral".into(), reason: String::new() };
    let z: Vec<Vec<f32>> = grasps.iter().zip(&reports).map(|(g, r)| risk_features(g, r, &verdict, &parts())).collect();
    // A synthetic G2 risk: grasps far along the handle from the hook (large x) are unstable.
    let targets: Vec<f32> = grasps.iter().map(|g| if g.pose.translation.x > 0.1 { 0.8 } else { 0.1 }).collect();
    let cfg = TrainConfig { epochs: 60, batch_size: 64, ..TrainConfig::risk_head() };
    let (head, hist) = train_risk_head(&z, &targets, parts(), 200_000, &cfg).unwrap();
    assert!(hist.train_loss.last().unwrap() < &hist.train_loss[0]);
    let pred = head.predict(&z).unwrap();
    let err: f32 = pred.iter().zip(&targets).map(|(p, t)| (p - t).abs()).sum::<f32>() / pred.len() as f32;
    assert!(err < 0.15, "mean absolute risk error {err}");
    let rel = reliability(&pred, &targets, 10).unwrap();
    assert!(rel.ece < 0.1, "ECE {}", rel.ece);
    // It is a RiskModel: a high-risk candidate scores lower with the head than without.
    let verdicts = vec![verdict.clone(); grasps.len()];
    let with = score_candidates(&grasps, &reports, &verdicts, SelectionWeights::default(), &head);
    let without = score_candidates(&grasps, &reports, &verdicts, SelectionWeights::default(), &NoRisk);
    let i = (0..grasps.len()).find(|&i| targets[i] > 0.5).unwrap();
    assert!(with[i].score < without[i].score - 0.3, "risk {} should lower the score", with[i].risk);
    assert!((head.risk(&grasps[i], &reports[i], &verdict) - pred[i]).abs() < 1e-5);
    let back = RiskHead::from_bytes(&head.config_json().unwrap(), &head.to_safetensors().unwrap()).unwrap();
    assert_eq!(back.predict(&z[..8]).unwrap(), head.predict(&z[..8]).unwrap());
}
