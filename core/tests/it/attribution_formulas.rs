//! Each attribution formula against hand-computed values: weak labels at the thresholds, kNN
//! weights, both fusion rules and scopes, hard-P screening edges, the reshaped start
//! distribution and its importance weights, F1 and ECE.
#![allow(clippy::unwrap_used)]

use gtpfa::attribution::fusion::{FusionConfig, FusionRule, FusionScope, alpha, fuse};
use gtpfa::attribution::knn::{EmbeddingBank, KnnConfig, neighbour_weights};
use gtpfa::attribution::labels::{LabelConfig, LabelKind, MiddleBand, THRESHOLD_SWEEP, threshold_sweep, weak_labels};
use gtpfa::attribution::metrics::{Confusion, confidence_reliability, reliability};
use gtpfa::attribution::routing::{GraspRisk, HardPConfig, hard_p, per_grasp_means, reshape, routing_export};
use gtpfa::attribution::{Mode, responsibility};
use gtpfa::episode::{ContactFeature, EpisodeRecord, EpisodeStatus, PoseRecord, PostGraspFeatures};

/// `k` trials of condition `g`, the first `n_end` successful at the end; `edit` adjusts the
/// failures.
fn condition(g: usize, k: u32, n_end: u32, edit: impl Fn(&mut EpisodeRecord)) -> Vec<EpisodeRecord> {
    (0..k)
        .map(|t| {
            let mut r = EpisodeRecord::failed("pull-cube-tool", "PullCubeTool-v1", g, t, 0, "x");
            r.status = EpisodeStatus::Ok;
            r.error = None;
            r.xi.grasped = true;
            r.success_at_end = t < n_end;
            r.success_once = r.success_at_end;
            if !r.success_at_end {
                edit(&mut r);
            }
            r
        })
        .collect()
}

fn kinds(recs: &[EpisodeRecord], cfg: &LabelConfig) -> Vec<LabelKind> {
    weak_labels(recs, &["hook".to_string()], cfg).unwrap().labels.iter().map(|l| l.kind).collect()
}

#[test]
fn labels_at_the_thresholds() {
    let cfg = LabelConfig::default();
    // q_end = 0.8 exactly: failures are FM-P.
    let k = kinds(&condition(0, 10, 8, |_| {}), &cfg);
    assert_eq!(k[8], LabelKind::Mode(Mode::P), "q_end = θ_high must give FM-P");
    assert_eq!(k.iter().filter(|x| **x == LabelKind::Success).count(), 8, "successes are kept as such");
    // q_end = 0.7: middle band.
    assert_eq!(kinds(&condition(0, 10, 7, |_| {}), &cfg)[9], LabelKind::Ambiguous);
    // q_end = 0.2 exactly with a drop: FM-G2; without any evidence: no label.
    let drop = |r: &mut EpisodeRecord| r.xi.dropped = true;
    assert_eq!(kinds(&condition(0, 10, 2, drop), &cfg)[5], LabelKind::Mode(Mode::G2), "q_end = θ_low with a drop");
    assert_eq!(kinds(&condition(0, 10, 2, |_| {}), &cfg)[5], LabelKind::NoEvidence);
    // Slip, never held, or a high frac_unstable are evidence too.
    let slip = |r: &mut EpisodeRecord| r.xi.slipped = true;
    assert_eq!(kinds(&condition(0, 10, 1, slip), &cfg)[5], LabelKind::Mode(Mode::G2));
    let never = |r: &mut EpisodeRecord| r.xi.grasped = false;
    assert_eq!(kinds(&condition(0, 10, 1, never), &cfg)[5], LabelKind::Mode(Mode::G2));
    let strict = LabelConfig { never_held_is_unstable: false, ..cfg };
    assert_eq!(kinds(&condition(0, 10, 1, never), &strict)[5], LabelKind::NoEvidence);
    // 3 of 10 succeed once but not at the end: frac_unstable 0.3 ≥ 0.25.
    let mut recs = condition(0, 10, 0, |_| {});
    for r in &mut recs[..3] {
        r.success_once = true;
    }
    assert_eq!(kinds(&recs, &cfg)[7], LabelKind::Mode(Mode::G2), "frac_unstable 0.3 is instability evidence");
    // G1 comes first, whatever q_end says.
    let blocked = |r: &mut EpisodeRecord| r.xi.functional_blocked = true;
    assert_eq!(kinds(&condition(0, 10, 9, blocked), &cfg)[9], LabelKind::Mode(Mode::G1));
    let on_hook = |r: &mut EpisodeRecord| {
        r.x_g = Some(PostGraspFeatures {
            tcp_from_object: PoseRecord::IDENTITY,
            finger_opening: 0.02,
            contacts: vec![ContactFeature { part: Some("hook".into()), ..Default::default() }],
        });
    };
    assert_eq!(
        kinds(&condition(0, 10, 1, on_hook), &cfg)[9],
        LabelKind::Mode(Mode::G1),
        "contact on the functional part"
    );
}

#[test]
fn soft_middle_band_and_equal_thresholds() {
    let soft = LabelConfig { middle: MiddleBand::Soft, ..Default::default() };
    // q_end = 0.5: t = (0.5 − 0.2)/0.6 = 0.5.
    let set = weak_labels(&condition(0, 10, 5, |r| r.xi.dropped = true), &[], &soft).unwrap();
    let l = &set.labels[9];
    assert_eq!(l.kind, LabelKind::Soft);
    let t = l.target.unwrap();
    assert!((t[1] - 0.5).abs() < 1e-6 && (t[2] - 0.5).abs() < 1e-6, "soft target {t:?}");
    // No instability evidence: all on P.
    let set = weak_labels(&condition(0, 10, 5, |_| {}), &[], &soft).unwrap();
    assert_eq!(set.labels[9].target.unwrap(), [0.0, 0.0, 1.0]);
    // θ_low = θ_high = 0.45: q = 0.45 is P, q = 0.4 with a drop is G2, nothing is ambiguous.
    let eq = LabelConfig::default().with_thresholds(0.45, 0.45);
    let mut recs = condition(0, 20, 9, |r| r.xi.dropped = true);
    recs.extend(condition(1, 10, 4, |r| r.xi.dropped = true));
    let set = weak_labels(&recs, &[], &eq).unwrap();
    assert_eq!(set.counts.ambiguous, 0);
    assert_eq!(set.counts.p, 11);
    assert_eq!(set.counts.g2, 6);
    assert!(weak_labels(&recs, &[], &LabelConfig::default().with_thresholds(0.6, 0.4)).is_err());
    let e = weak_labels(&recs, &[], &LabelConfig::default().with_thresholds(-0.1, 0.4)).unwrap_err().to_string();
    assert!(e.contains("theta_low"), "error names the field: {e}");
}

#[test]
fn error_records_are_skipped_and_sweep_covers_eight_pairs() {
    let mut recs = condition(0, 5, 4, |_| {});
    recs.push(EpisodeRecord::failed("pull-cube-tool", "PullCubeTool-v1", 0, 5, 0, "crashed"));
    let set = weak_labels(&recs, &[], &LabelConfig::default()).unwrap();
    assert_eq!((set.labels.len(), set.counts.skipped), (5, 1));
    let rows = threshold_sweep(&recs, &[], &LabelConfig::default(), &THRESHOLD_SWEEP, |s| s.counts.p).unwrap();
    assert_eq!(rows.len(), 8);
    assert_eq!((rows[0].theta_low, rows[0].theta_high), (0.2, 0.8));
    assert!(rows.iter().all(|r| r.value == 1), "q_end 0.8 ≥ every θ_high of the sweep");
}

#[test]
fn knn_weights_by_hand() {
    // sims 0.9, 0.5, 0.1 at t = 0.2: weights ∝ e^4.5, e^2.5, e^0.5.
    let w = neighbour_weights(&[0.9, 0.5, 0.1], 0.2);
    let (a, b, c) = (4.5f32.exp(), 2.5f32.exp(), 0.5f32.exp());
    let z = a + b + c;
    for (got, want) in w.iter().zip([a / z, b / z, c / z]) {
        assert!((got - want).abs() < 1e-6, "weights {w:?}");
    }
    // A bank with 4 entries, k = 2: the two most similar vote.
    let mut bank = EmbeddingBank::new(2);
    let at = |deg: f32| [deg.to_radians().cos(), deg.to_radians().sin()];
    bank.push(&at(0.0), Mode::P.one_hot()).unwrap();
    bank.push(&at(60.0), Mode::G2.one_hot()).unwrap();
    bank.push(&at(180.0), Mode::G1.one_hot()).unwrap();
    bank.push(&[2.0, 0.0], Mode::G2.one_hot()).unwrap(); // same direction as entry 0, scaled
    let prior = bank.prior(&at(20.0), &KnnConfig { k: 2, temperature: 0.2 }).unwrap().unwrap();
    // Entries 0 and 3 both have sim cos 20° (a tie, lower index first), entry 1 cos 40°.
    let idx: Vec<usize> = prior.neighbours.iter().map(|n| n.index).collect();
    assert_eq!(idx, [0, 3], "the two most similar, ties to the lower index");
    assert!((prior.p[2] - 0.5).abs() < 1e-5 && (prior.p[1] - 0.5).abs() < 1e-5, "{:?}", prior.p);
    // Default k = 25 over a 4-entry bank uses all four.
    let all = bank.prior(&at(0.0), &KnnConfig::default()).unwrap().unwrap();
    assert_eq!(all.neighbours.len(), 4);
    let s = [1.0, 0.5, -1.0, 1.0].map(|x: f32| (x / 0.2).exp());
    let z: f32 = s.iter().sum();
    assert!((all.p[2] - s[0] / z).abs() < 1e-5);
    assert!((all.p[1] - (s[1] + s[3]) / z).abs() < 1e-5);
    assert!((all.p[0] - s[2] / z).abs() < 1e-5);
    // Bad input is an error, not a panic.
    assert!(bank.prior(&[1.0], &KnnConfig::default()).is_err());
    assert!(bank.push(&[0.0, 0.0], Mode::P.one_hot()).is_err());
    assert!(bank.push(&[1.0, 0.0], [0.5, 0.0, 0.0]).is_err());
    assert!(EmbeddingBank::new(2).prior(&[1.0, 0.0], &KnnConfig::default()).unwrap().is_none());
}

#[test]
fn fusion_rules_by_hand() {
    let p_e = [0.1, 0.1, 0.8];
    // Linear, scope all: α = 1.5·(1 − 0.5) = 0.75.
    let lin = FusionConfig { rule: FusionRule::Linear, scope: FusionScope::All, ..Default::default() };
    let f = fuse([0.5, 0.3, 0.2], Some(p_e), &lin);
    assert!((f.alpha - 0.75).abs() < 1e-6);
    for (got, want) in f.p.iter().zip([0.25 * 0.5 + 0.75 * 0.1, 0.25 * 0.3 + 0.75 * 0.1, 0.25 * 0.2 + 0.75 * 0.8]) {
        assert!((got - want).abs() < 1e-6, "linear p_fuse {:?}", f.p);
    }
    assert_eq!(alpha([1.0, 0.0, 0.0], &lin), 0.0);
    assert!((alpha([1.0 / 3.0; 3], &lin) - 1.0).abs() < 1e-6);
    // Switch at 0.97: just below the threshold switches to E, at it keeps D.
    let sw = FusionConfig { scope: FusionScope::All, ..Default::default() };
    assert_eq!(fuse([0.02, 0.01, 0.969], Some(p_e), &sw).p, p_e);
    assert_eq!(fuse([0.02, 0.01, 0.97], Some(p_e), &sw).p, [0.02, 0.01, 0.97]);
    // Scope g2p_top2: only where D's top two are G2 and P.
    let paper = FusionConfig::default();
    assert_eq!(fuse([0.2, 0.3, 0.5], Some(p_e), &paper).p, p_e, "top two P, G2: fused");
    let f = fuse([0.4, 0.35, 0.25], Some(p_e), &paper);
    assert!(!f.in_scope && f.p == [0.4, 0.35, 0.25], "top two G1, G2: D kept");
    assert!(!fuse([0.3, 0.2, 0.5], Some(p_e), &paper).in_scope, "top two P, G1: D kept");
    // No bank: D kept.
    assert_eq!(fuse([0.2, 0.3, 0.5], None, &paper).alpha, 0.0);
    // Responsibility.
    let (w_g, w_p) = responsibility([0.2, 0.3, 0.5]);
    assert!((w_g - 0.5).abs() < 1e-6 && (w_p - 0.5).abs() < 1e-6);
}

#[test]
fn hard_p_screening_edges() {
    let r = |g, n, p_g1, p_g2, p_p| GraspRisk { grasp_index: g, n, p_g1, p_g2, p_p };
    let cfg = HardPConfig::default();
    let pool = [
        r(0, 5, 0.20, 0.15, 0.65), // every bound met with equality where it can be: in
        r(1, 5, 0.10, 0.25, 0.65), // p̄_G2 = δ_G2: in
        r(2, 4, 0.0, 0.0, 0.99),   // n < n_min: out
        r(3, 9, 0.201, 0.0, 0.79), // p̄_G1 just above δ_G1: out
        r(4, 9, 0.0, 0.251, 0.74), // p̄_G2 just above δ_G2: out
        r(5, 9, 0.0, 0.0, 0.649),  // p̄_P just below δ_P: out
        r(6, 9, 0.0, 0.0, 0.90),   // in, first
    ];
    let got: Vec<usize> = hard_p(&pool, &cfg).iter().map(|h| h.grasp_index).collect();
    assert_eq!(got, [6, 0, 1], "ordered by p̄_P, ties by index");
    let capped = hard_p(&pool, &HardPConfig { max_starts: 2, ..cfg });
    assert_eq!(capped.len(), 2);
    // Per-grasp means feed the screen.
    let mut samples = vec![(7, [0.0, 0.1, 0.9]); 4];
    samples.push((7, [0.1, 0.1, 0.8]));
    let m = per_grasp_means(&samples);
    assert_eq!(m[0].n, 5);
    assert!((m[0].p_p - 0.88).abs() < 1e-6 && (m[0].p_g1 - 0.02).abs() < 1e-6 && (m[0].p_g2 - 0.1).abs() < 1e-6);
    assert_eq!(hard_p(&m, &cfg).len(), 1);
}

#[test]
fn reshaped_distribution_and_importance_weights() {
    // N = 10, H = 2, ρ = 0.2: μ = 0.08 + 0.1 on hard, 0.08 elsewhere; ω = 0.8 + 0.2·10/2 = 1.8 and 0.8.
    let pool: Vec<usize> = (0..10).collect();
    let d = reshape(&pool, &[3, 7], 0.2).unwrap();
    assert!((d.mu[3] - 0.18).abs() < 1e-12 && (d.mu[0] - 0.08).abs() < 1e-12);
    assert!((d.weight[7] - 1.8).abs() < 1e-12 && (d.weight[0] - 0.8).abs() < 1e-12);
    assert!((d.mu.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // E_μρ[f] = E_μfull[ω f] for any f.
    let f: Vec<f64> = (0..10).map(|i| f64::from(i) * 0.3 + 1.0).collect();
    let lhs: f64 = d.mu.iter().zip(&f).map(|(m, x)| m * x).sum();
    let rhs: f64 = d.mu_full.iter().zip(&d.weight).zip(&f).map(|((m, w), x)| m * w * x).sum();
    assert!((lhs - rhs).abs() < 1e-12);
    // ρ = 0 (evaluation) and an empty hard set give μ_full.
    assert!(reshape(&pool, &[3], 0.0).unwrap().weight.iter().all(|w| (w - 1.0).abs() < 1e-12));
    assert!(reshape(&pool, &[], 0.2).unwrap().weight.iter().all(|w| (w - 1.0).abs() < 1e-12));
    // Sampling follows μ_ρ.
    let n = 20_000;
    #[allow(clippy::cast_precision_loss)]
    let hits = (0..n).filter(|i| [3, 7].contains(&d.sample((f64::from(*i) + 0.5) / f64::from(n)))).count() as f64;
    assert!((hits / f64::from(n) - 0.36).abs() < 1e-3, "hard-P share {}", hits / f64::from(n));
    // Errors.
    assert!(reshape(&pool, &[42], 0.2).unwrap_err().to_string().contains("42"));
    assert!(reshape(&pool, &[3], 1.5).is_err());
    assert!(reshape(&[], &[], 0.2).is_err());
    // The export ties them together.
    let samples: Vec<(usize, usize, u32, [f32; 3])> = (0..5).map(|t| (t, 3, t as u32, [0.0, 0.1, 0.9])).collect();
    let x = routing_export(&samples, &pool, &HardPConfig::default(), 0.2).unwrap();
    assert_eq!(x.hard_p.len(), 1);
    assert!((x.samples[0].w_p - 0.9).abs() < 1e-6);
    assert!((x.start_distribution.weight[3] - (0.8 + 0.2 * 10.0)).abs() < 1e-9);
}

#[test]
fn f1_and_calibration_by_hand() {
    use Mode::*;
    let labels = [G1, G1, G2, G2, G2, P, P, P];
    let preds = [G1, G2, G2, G2, P, P, P, G1];
    let c = Confusion::from_pairs(&labels, &preds).unwrap();
    // G1: P = 1/2, R = 1/2 → 0.5; G2: P = 2/3, R = 2/3; P: P = 2/3, R = 2/3.
    assert!((c.f1(G1) - 0.5).abs() < 1e-6);
    assert!((c.f1(G2) - 2.0 / 3.0).abs() < 1e-6);
    assert!((c.macro_f1() - (0.5 + 4.0 / 3.0) / 3.0).abs() < 1e-6);
    assert!((c.accuracy() - 5.0 / 8.0).abs() < 1e-6);
    assert!(Confusion::from_pairs(&labels, &preds[..3]).is_err());
    // ECE with two occupied bins.
    let r = reliability(&[0.25, 0.25, 0.75, 0.75], &[0.0, 0.0, 1.0, 0.0], 4).unwrap();
    assert!((r.ece - (0.5 * 0.25 + 0.5 * 0.25)).abs() < 1e-6, "ece {}", r.ece);
    assert_eq!(r.bins[1].count, 2);
    assert!(reliability(&[1.5], &[0.0], 4).unwrap_err().to_string().contains("row 0"));
    let cr = confidence_reliability(&[[0.9, 0.05, 0.05], [0.1, 0.8, 0.1]], &[G1, P], 10).unwrap();
    assert!((cr.ece - (0.5 * 0.1 + 0.5 * 0.8)).abs() < 1e-6);
}
