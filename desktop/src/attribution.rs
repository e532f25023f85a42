//! Failure attribution on a records file: weak labels, D and E trained and evaluated on a
//! random 0.8 split and on an unseen-grasp split, the final models, the risk head and the
//! routing export — the library behind `gtpfa attribute` and each iteration of `gtpfa loop`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Context;
use gtpfa::attribution::features::{DFeatures, risk_features, xg_features};
use gtpfa::attribution::fusion::{FusionConfig, FusionRule, FusionScope};
use gtpfa::attribution::knn::KnnConfig;
use gtpfa::attribution::labels::{
    LabelConfig, LabelCounts, LabelSet, MiddleBand, SweepRow, THRESHOLD_SWEEP, threshold_sweep, weak_labels,
};
use gtpfa::attribution::metrics::{ClassificationReport, Confusion, Reliability, reliability};
use gtpfa::attribution::nn::{Discriminator, Embedder, diagnose};
use gtpfa::attribution::routing::{HardPConfig, routing_export};
use gtpfa::attribution::train::{
    EClass, EmbedderObjective, TrainConfig, risk_targets, split_indices, train_discriminator, train_embedder,
    train_risk_head,
};
use gtpfa::attribution::{Mode, ModeProbs};
use gtpfa::check::CheckConfig;
use gtpfa::episode::EpisodeRecord;
use gtpfa::grasp::Grasp;
use gtpfa::pipeline::{FilterInput, Filtered};
use gtpfa::prior::TaskPrior;
use serde::{Deserialize, Serialize};

use crate::inputs;

/// Why an attribution run did not produce metrics.
#[derive(Debug, thiserror::Error)]
pub enum AttributionError {
    /// Too few labelled failures or grasp conditions to train and evaluate D and E; more
    /// rollouts are needed. `gtpfa loop` goes on without a new risk head.
    #[error("{0}")]
    NotEnoughData(String),
    /// The labelled data cannot be learnt from (the core refused it, e.g. one class only).
    /// `gtpfa loop` goes on without a new risk head.
    #[error("{what}: {source}")]
    Degenerate {
        /// The step that refused the data.
        what: &'static str,
        /// The core's reason.
        source: gtpfa::Error,
    },
    /// Anything else (reading or writing files, a task of the records that is not built in).
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

/// Wraps any other failure.
fn other(e: impl Into<anyhow::Error>) -> AttributionError {
    AttributionError::Other(e.into())
}

/// Maps a core error of step `what` to [`AttributionError::Degenerate`].
fn degenerate(what: &'static str) -> impl FnOnce(gtpfa::Error) -> AttributionError {
    move |source| AttributionError::Degenerate { what, source }
}

type Result<T, E = AttributionError> = std::result::Result<T, E>;

/// Labelling and training settings (shared by `gtpfa attribute` and `gtpfa loop`).
#[derive(Debug, Clone, clap::Args)]
pub struct Settings {
    /// θ_low of the weak labels.
    #[arg(long, default_value_t = 0.2)]
    pub theta_low: f32,
    /// θ_high of the weak labels.
    #[arg(long, default_value_t = 0.8)]
    pub theta_high: f32,
    /// Soft-label the middle band instead of discarding it.
    #[arg(long)]
    pub soft: bool,
    /// Fraction of the data used for training in both splits.
    #[arg(long, default_value_t = 0.8)]
    pub split: f32,
    /// Seed of splits, initialisation and batch sampling (`gtpfa loop`: of everything random).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// D's epochs.
    #[arg(long, default_value_t = 80)]
    pub epochs_d: usize,
    /// D's batch size.
    #[arg(long, default_value_t = 1024)]
    pub batch_d: usize,
    /// E's epochs.
    #[arg(long, default_value_t = 200)]
    pub epochs_e: usize,
    /// E's batch size.
    #[arg(long, default_value_t = 256)]
    pub batch_e: usize,
    /// Learning rate of D and E.
    #[arg(long, default_value_t = 3e-4)]
    pub lr: f64,
}

impl Settings {
    /// Checks the ranges; the message names the flag.
    pub fn validate(&self) -> anyhow::Result<()> {
        let checks = [
            (
                (0.0..=1.0).contains(&self.theta_low)
                    && (0.0..=1.0).contains(&self.theta_high)
                    && self.theta_low <= self.theta_high,
                "--theta-low/--theta-high: need 0 <= θ_low <= θ_high <= 1",
            ),
            (self.split > 0.0 && self.split < 1.0, "--split: must be strictly between 0 and 1"),
            (self.epochs_d >= 1 && self.epochs_e >= 1, "--epochs-d/--epochs-e: need at least 1"),
            (self.batch_d >= 1 && self.batch_e >= 1, "--batch-d/--batch-e: need at least 1"),
            (self.lr.is_finite() && self.lr > 0.0, "--lr: must be a finite number > 0"),
        ];
        match checks.iter().find(|(ok, _)| !ok) {
            Some((_, msg)) => inputs::bad(*msg),
            None => Ok(()),
        }
    }
}

/// The rows of one labelled failure.
struct Row {
    record: usize,
    grasp: usize,
    target: ModeProbs,
    d: DFeatures,
    xg: Vec<f32>,
}

/// One split's metrics.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SplitMetrics {
    /// What was held out.
    pub split: String,
    /// Labelled failures trained on.
    pub n_train: usize,
    /// Labelled failures tested on.
    pub n_test: usize,
    /// D alone.
    pub d_only: ClassificationReport,
    /// E's kNN prior alone.
    pub e_only: ClassificationReport,
    /// The paper's fusion (switch rule, g2p_top2 scope).
    pub fused_switch_g2p_top2: ClassificationReport,
    /// Linear fusion everywhere.
    pub fused_linear_all: ClassificationReport,
}

/// `metrics.json` (format `gtpfa.attribution_metrics`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MetricsFile {
    /// `gtpfa.attribution_metrics`.
    pub format: String,
    /// Records analysed.
    pub records: usize,
    /// Grasp conditions among them.
    pub conditions: usize,
    /// Label counts.
    pub labels: LabelCounts,
    /// The labelling rule's settings.
    pub label_config: LabelConfig,
    /// Random split first, unseen-grasp split second.
    pub splits: Vec<SplitMetrics>,
    /// The threshold sweep (empty unless asked for): unseen-grasp fused macro-F1 per pair.
    pub sweep: Vec<SweepRow<Option<f32>>>,
    /// The risk head's reliability on its training samples (`None` without a risk head).
    pub risk_reliability: Option<Reliability>,
    /// Hard-P starts found.
    pub hard_p: usize,
}

fn report(probs: &[ModeProbs], targets: &[ModeProbs]) -> Result<ClassificationReport> {
    let pred: Vec<Mode> = probs.iter().map(|p| Mode::argmax(*p)).collect();
    let truth: Vec<Mode> = targets.iter().map(|t| Mode::argmax(*t)).collect();
    Ok(Confusion::from_pairs(&truth, &pred).map_err(degenerate("confusion matrix"))?.into())
}

struct Trained {
    d: Discriminator,
    e: Embedder,
}

fn train(
    a: &Settings,
    recs: &[EpisodeRecord],
    labels: &LabelSet,
    rows: &[&Row],
    vocab: &[String],
    parts: &[String],
    train_records: &BTreeSet<usize>,
) -> Result<Trained> {
    let dcfg = TrainConfig { epochs: a.epochs_d, batch_size: a.batch_d, lr: a.lr, val_fraction: 0.2, seed: a.seed };
    let d_rows: Vec<DFeatures> = rows.iter().map(|r| r.d.clone()).collect();
    let targets: Vec<ModeProbs> = rows.iter().map(|r| r.target).collect();
    let (d, _) = train_discriminator(&d_rows, &targets, vocab.to_vec(), &dcfg).map_err(degenerate("training D"))?;
    // E learns from successes and labelled failures of the training records.
    let (mut xs, mut cs) = (Vec::new(), Vec::new());
    for l in labels.labels.iter().filter(|l| train_records.contains(&l.record)) {
        if let Some(c) = EClass::of(l.kind, l.target) {
            xs.push(xg_features(&recs[l.record], parts));
            cs.push(c);
        }
    }
    let ecfg = TrainConfig { epochs: a.epochs_e, batch_size: a.batch_e, lr: a.lr, val_fraction: 0.0, seed: a.seed };
    let (e, _) = train_embedder(&xs, &cs, parts.to_vec(), &EmbedderObjective::default(), &ecfg)
        .map_err(degenerate("training E"))?;
    Ok(Trained { d, e })
}

fn evaluate(name: &str, m: &Trained, test: &[&Row], n_train: usize) -> Result<SplitMetrics> {
    let d_rows: Vec<DFeatures> = test.iter().map(|r| r.d.clone()).collect();
    let xg: Vec<Vec<f32>> = test.iter().map(|r| r.xg.clone()).collect();
    let targets: Vec<ModeProbs> = test.iter().map(|r| r.target).collect();
    let knn = KnnConfig::default();
    let paper = diagnose(&m.d, &m.e, &d_rows, &xg, &knn, &FusionConfig::default()).map_err(degenerate("diagnosis"))?;
    let linear = FusionConfig { rule: FusionRule::Linear, scope: FusionScope::All, ..Default::default() };
    let lin = diagnose(&m.d, &m.e, &d_rows, &xg, &knn, &linear).map_err(degenerate("diagnosis"))?;
    let p_d: Vec<ModeProbs> = paper.iter().map(|x| x.p_d).collect();
    let p_e: Vec<ModeProbs> = paper.iter().map(|x| x.p_e.unwrap_or([1.0 / 3.0; 3])).collect();
    Ok(SplitMetrics {
        split: name.into(),
        n_train,
        n_test: test.len(),
        d_only: report(&p_d, &targets)?,
        e_only: report(&p_e, &targets)?,
        fused_switch_g2p_top2: report(&paper.iter().map(|x| x.fused.p).collect::<Vec<_>>(), &targets)?,
        fused_linear_all: report(&lin.iter().map(|x| x.fused.p).collect::<Vec<_>>(), &targets)?,
    })
}

fn rows_of(recs: &[EpisodeRecord], labels: &LabelSet, vocab: &[String], parts: &[String]) -> Vec<Row> {
    labels
        .labels
        .iter()
        .filter_map(|l| {
            let target = l.target?;
            let r = &recs[l.record];
            Some(Row {
                record: l.record,
                grasp: r.grasp_index,
                target,
                d: DFeatures::of(r, vocab),
                xg: xg_features(r, parts),
            })
        })
        .collect()
}

/// Both splits of the labelled failures: random (by episode) and unseen-grasp (by condition).
fn run_splits(
    a: &Settings,
    recs: &[EpisodeRecord],
    labels: &LabelSet,
    vocab: &[String],
    parts: &[String],
) -> Result<Vec<SplitMetrics>> {
    let rows = rows_of(recs, labels, vocab, parts);
    if rows.len() < 10 {
        return Err(AttributionError::NotEnoughData(format!(
            "only {} labelled failures (labels: {}); attribution needs at least 10: run more rollouts",
            rows.len(),
            labels.counts
        )));
    }
    let mut out = Vec::new();
    // Random 0.8 split of the labelled failures; E sees the training records (and all successes
    // of the training conditions' records that are not test rows).
    let (tr, te) = split_indices(rows.len(), 1.0 - a.split, a.seed);
    let test_records: BTreeSet<usize> = te.iter().map(|&i| rows[i].record).collect();
    let train_records: BTreeSet<usize> = (0..recs.len()).filter(|i| !test_records.contains(i)).collect();
    let trained =
        train(a, recs, labels, &tr.iter().map(|&i| &rows[i]).collect::<Vec<_>>(), vocab, parts, &train_records)?;
    out.push(evaluate(
        &format!("random {:.1} (seed {})", a.split, a.seed),
        &trained,
        &te.iter().map(|&i| &rows[i]).collect::<Vec<_>>(),
        tr.len(),
    )?);
    // Unseen-grasp split: whole grasp conditions held out.
    let grasps: Vec<usize> = rows.iter().map(|r| r.grasp).collect::<BTreeSet<_>>().into_iter().collect();
    let (_, gte) = split_indices(grasps.len(), 1.0 - a.split, a.seed);
    let held: BTreeSet<usize> = gte.iter().map(|&i| grasps[i]).collect();
    let (tr, te): (Vec<&Row>, Vec<&Row>) = rows.iter().partition(|r| !held.contains(&r.grasp));
    if tr.is_empty() || te.is_empty() {
        return Err(AttributionError::NotEnoughData(
            "too few grasp conditions with labelled failures for an unseen-grasp split".into(),
        ));
    }
    let train_records: BTreeSet<usize> = (0..recs.len()).filter(|&i| !held.contains(&recs[i].grasp_index)).collect();
    let trained = train(a, recs, labels, &tr, vocab, parts, &train_records)?;
    out.push(evaluate(
        &format!("unseen grasps ({} of {} held out)", held.len(), grasps.len()),
        &trained,
        &te,
        tr.len(),
    )?);
    Ok(out)
}

/// The macro-F1 table of the splits (Markdown).
pub fn splits_markdown(m: &[SplitMetrics]) -> String {
    let mut t = String::from(
        "| split | train | test | D only | E only | fused (switch, g2p_top2) | fused (linear, all) |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for s in m {
        t.push_str(&format!(
            "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            s.split,
            s.n_train,
            s.n_test,
            s.d_only.macro_f1,
            s.e_only.macro_f1,
            s.fused_switch_g2p_top2.macro_f1,
            s.fused_linear_all.macro_f1
        ));
    }
    t
}

/// The threshold sweep's table (Markdown).
pub fn sweep_markdown(rows: &[SweepRow<Option<f32>>]) -> String {
    let mut t = String::from(
        "| θ_low | θ_high | G1 | G2 | P | coverage | unseen-grasp fused macro-F1 |\n|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let f1 = r.value.map_or("—".to_string(), |v| format!("{v:.3}"));
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} | {f1} |\n",
            r.theta_low,
            r.theta_high,
            r.counts.g1,
            r.counts.g2,
            r.counts.p,
            r.counts.coverage()
        ));
    }
    t
}

/// The records with a grasp (finished episodes) and each one's `z(g)`: every grasp condition
/// once through the pipeline's checks and the task's built-in prior.
fn grasp_risk_rows(
    name: &str,
    task: &gtpfa::task::Task,
    recs: &[EpisodeRecord],
    parts: &[String],
) -> Result<(Vec<usize>, Vec<Vec<f32>>)> {
    let gripper = gtpfa::gripper::Gripper::panda();
    let placed = &task.scene.objects[task.target];
    let prior = TaskPrior::builtin(name, &placed.model).with_context(|| format!("built-in prior of `{name}`"))?;
    let check = CheckConfig::default();
    let input = FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
    let mut conditions: BTreeMap<usize, Grasp> = BTreeMap::new();
    for r in recs.iter().filter(|r| r.is_ok()) {
        if let Some(gc) = &r.grasp {
            conditions.entry(r.grasp_index).or_insert_with(|| {
                let mut g = Grasp::new(gc.object_from_grasp.to_pose(), gc.width);
                g.depth = gc.depth;
                g
            });
        }
    }
    let grasps: Vec<Grasp> = conditions.values().copied().collect();
    let mut f = Filtered::default();
    f.check(&input, &grasps);
    f.evaluate_prior(&input, &grasps);
    let z_of: BTreeMap<usize, Vec<f32>> = conditions
        .keys()
        .enumerate()
        .map(|(k, &row)| (row, risk_features(&grasps[k], &f.reports[k], &f.verdicts[k], parts)))
        .collect();
    let rows: Vec<usize> = (0..recs.len()).filter(|&i| recs[i].is_ok() && recs[i].grasp.is_some()).collect();
    let z = rows.iter().map(|&i| z_of[&recs[i].grasp_index].clone()).collect();
    Ok((rows, z))
}

/// Trains the risk head on `z` and `y` and writes `risk.json` + `risk.safetensors` into `out`;
/// returns its reliability on the training rows (`None` without rows).
fn write_risk_head(
    z: &[Vec<f32>],
    y: &[f32],
    parts: &[String],
    seed: u64,
    out: &Path,
) -> Result<Option<gtpfa::attribution::metrics::Reliability>> {
    if z.is_empty() {
        return Ok(None);
    }
    let cfg = TrainConfig { seed, ..TrainConfig::risk_head() };
    let (head, _) =
        train_risk_head(z, y, parts.to_vec(), 200_000, &cfg).map_err(degenerate("training the risk head"))?;
    let pred = head.predict(z).map_err(degenerate("risk head"))?;
    let rel = reliability(&pred, y, 10).map_err(degenerate("risk head calibration"))?;
    crate::output::write_file(&out.join("risk.safetensors"), &head.to_safetensors().map_err(other)?)?;
    crate::output::write_file(&out.join("risk.json"), head.config_json().map_err(other)?.as_bytes())?;
    Ok(Some(rel))
}

/// A risk head without attribution (the `11` row of the planning-side ablation): every failed
/// episode counts as the grasp's (target 1), every success 0. Written as `risk.json` +
/// `risk.safetensors` into `out`; `false` when the records hold no finished episode.
pub fn every_failure_risk_head(recs: &[EpisodeRecord], seed: u64, out: &Path) -> Result<bool> {
    let mut sorted = recs.to_vec();
    sorted.sort_by_key(EpisodeRecord::key);
    let names: BTreeSet<&str> = sorted.iter().map(|r| r.task.as_str()).collect();
    let [name] = names.into_iter().collect::<Vec<_>>()[..] else {
        return Err(AttributionError::Other(anyhow::anyhow!("the risk head needs the records of one task")));
    };
    let task = inputs::task(name, None).context("task of the records")?;
    let parts = task.target_object().model.spec.functional_parts.clone();
    let (rows, z) = grasp_risk_rows(name, &task, &sorted, &parts)?;
    let y: Vec<f32> = rows.iter().map(|&i| if sorted[i].success_at_end { 0.0 } else { 1.0 }).collect();
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    Ok(write_risk_head(&z, &y, &parts, seed, out)?.is_some())
}

/// Labels `recs`, trains and evaluates D and E on both splits (and the threshold sweep with
/// `sweep`); with `out`, trains the final models and the risk head on everything and writes
/// them (the risk head as `risk.json` + `risk.safetensors`), `routing.json` and `metrics.json` there. Errors: records of an unknown task, too few
/// labelled failures for the splits (bad input).
pub fn analyse(a: &Settings, recs: &[EpisodeRecord], sweep: bool, out: Option<&Path>) -> Result<MetricsFile> {
    // Work in (grasp, trial) order, so that the splits and the training do not depend on the
    // order in which the workers happened to finish; `order` maps back to the caller's indices.
    let mut order: Vec<usize> = (0..recs.len()).collect();
    order.sort_by_key(|&i| recs[i].key());
    let sorted: Vec<EpisodeRecord> = order.iter().map(|&i| recs[i].clone()).collect();
    let recs = &sorted[..];
    let vocab: Vec<String> = recs.iter().map(|r| r.task.clone()).collect::<BTreeSet<_>>().into_iter().collect();
    let mut tasks = BTreeMap::new();
    for name in &vocab {
        tasks.insert(name.clone(), inputs::task(name, None).context("task of the records")?);
    }
    let parts: Vec<String> = tasks
        .values()
        .flat_map(|t| t.target_object().model.spec.functional_parts.clone())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let cfg = LabelConfig {
        middle: if a.soft { MiddleBand::Soft } else { MiddleBand::Discard },
        ..LabelConfig::default().with_thresholds(a.theta_low, a.theta_high)
    };
    let labels = weak_labels(recs, &parts, &cfg).map_err(degenerate("weak labels"))?;
    let metrics = run_splits(a, recs, &labels, &vocab, &parts)?;
    let mut metrics = MetricsFile {
        format: "gtpfa.attribution_metrics".into(),
        records: recs.len(),
        conditions: labels.stats.len(),
        labels: labels.counts,
        label_config: cfg,
        splits: metrics,
        sweep: Vec::new(),
        risk_reliability: None,
        hard_p: 0,
    };
    if sweep {
        metrics.sweep = threshold_sweep(recs, &parts, &cfg, &THRESHOLD_SWEEP, |set| {
            run_splits(a, recs, set, &vocab, &parts).ok().map(|m| m[1].fused_switch_g2p_top2.macro_f1)
        })
        .map_err(degenerate("threshold sweep"))?;
    }
    let Some(out) = out else { return Ok(metrics) };
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    // Final models on all labelled data.
    let rows = rows_of(recs, &labels, &vocab, &parts);
    let all: BTreeSet<usize> = (0..recs.len()).collect();
    let m = train(a, recs, &labels, &rows.iter().collect::<Vec<_>>(), &vocab, &parts, &all)?;
    let failed: Vec<usize> = (0..recs.len()).filter(|&i| recs[i].is_ok() && !recs[i].success_at_end).collect();
    let diag = diagnose(
        &m.d,
        &m.e,
        &failed.iter().map(|&i| DFeatures::of(&recs[i], &vocab)).collect::<Vec<_>>(),
        &failed.iter().map(|&i| xg_features(&recs[i], &parts)).collect::<Vec<_>>(),
        &KnnConfig::default(),
        &FusionConfig::default(),
    )
    .map_err(degenerate("diagnosis"))?;
    let samples: Vec<(usize, usize, u32, ModeProbs)> =
        failed.iter().zip(&diag).map(|(&i, x)| (order[i], recs[i].grasp_index, recs[i].trial, x.fused.p)).collect();
    let pool: Vec<usize> = labels.stats.iter().map(|s| s.grasp_index).collect();
    let routing = routing_export(&samples, &pool, &HardPConfig::default(), 0.2).map_err(degenerate("routing"))?;
    metrics.hard_p = routing.hard_p.len();

    // Risk head on pre-execution features of each episode's grasp (single-task files).
    if let [name] = vocab.as_slice() {
        let fused: BTreeMap<usize, ModeProbs> = failed.iter().zip(&diag).map(|(&i, x)| (i, x.fused.p)).collect();
        let (rows, z) = grasp_risk_rows(name, &tasks[name], recs, &parts)?;
        let y: Vec<f32> =
            rows.iter().map(|&i| risk_targets(&[(recs[i].success_at_end, fused.get(&i).copied())])[0]).collect();
        if let Some(rel) = write_risk_head(&z, &y, &parts, a.seed, out)? {
            metrics.risk_reliability = Some(rel);
        }
    }
    crate::output::write_file(&out.join("d.safetensors"), &m.d.to_safetensors().map_err(other)?)?;
    crate::output::write_file(&out.join("d.json"), m.d.config_json().map_err(other)?.as_bytes())?;
    crate::output::write_file(&out.join("e.safetensors"), &m.e.to_safetensors().map_err(other)?)?;
    crate::output::write_file(&out.join("e.json"), m.e.config_json().map_err(other)?.as_bytes())?;
    crate::output::write_file(
        &out.join("routing.json"),
        serde_json::to_string_pretty(&routing).map_err(other)?.as_bytes(),
    )?;
    // metrics.json last: its presence means the folder is complete.
    crate::output::write_file(
        &out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics).map_err(other)?.as_bytes(),
    )?;
    Ok(metrics)
}
