//! `rank_graspnet`: rank GraspNet candidates with a task prior and a risk model written in code.
//!
//! Shows the core's extension points from another crate: a [`GroundedPrior`] built in code
//! (regions on the object's named parts, a part interval, a margin, geometric rules), compiled
//! against the object of a built-in task, and a custom [`RiskModel`] (a lever-arm and friction
//! risk: a grasp whose contact line passes far from the centre of mass, or that needs a lot of
//! friction, lets the tool turn or slip in the hand). Both go through `gtpfa::pipeline`
//! (checks → prior → `S = s_base + λ·s_prior − β·r` → g*), and the ranking is printed:
//! index, s_base, s_prior, risk, S and the overall verdict.
//!
//! The candidates are a GraspNet `GraspGroup` `.npy` (N×17, float32 or float64) in the frame of
//! PullCubeTool's L-shaped tool (`gtpfa sample` writes one):
//!
//! ```sh
//! gtpfa sample --task pull-cube-tool -n 500 -o cands.npy
//! cargo run -p gtpfa-embed --bin rank_graspnet -- cands.npy --top 10 --lambda 1 --beta 1
//! ```
//!
//! A missing file or one that is not a GraspNet `.npy` gives a message naming the file and
//! exit code 2 (1 for other errors).

use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use gtpfa::check::{CheckConfig, GraspReport};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::object::{Axis, ObjectModel};
use gtpfa::pipeline::{FilterInput, Filtered, RiskModel, SelectionWeights};
use gtpfa::prior::{CompiledPrior, GeometricRule, GroundedPrior, PriorVerdict, Region};

/// The built-in task whose target object (the L-shaped tool) the prior below is written for.
const TASK: &str = "pull-cube-tool";

const USAGE: &str = "usage: rank_graspnet CANDIDATES.npy [--top N] [--lambda λ] [--beta β]";

/// A custom risk model: the instability risk grows with the lever arm of the centre of mass
/// about the contact line (the tool turns in the hand) and with the friction the contacts need
/// (it slips). Both terms are scaled to [0, 1] by the object's size and a friction budget.
#[derive(Debug)]
struct LeverArmRisk {
    /// A lever arm of this length (metres) or more counts as full risk.
    max_arm: f32,
    /// A minimum friction coefficient of this or more counts as full risk.
    max_mu: f32,
}

impl LeverArmRisk {
    /// Scaled to the object: the longest lever arm is about half its bounding-box diagonal.
    fn for_object(object: &ObjectModel) -> Self {
        let extent = object.aabb.maxs - object.aabb.mins;
        Self { max_arm: 0.5 * extent.length(), max_mu: 0.8 }
    }
}

impl RiskModel for LeverArmRisk {
    fn risk(&self, _grasp: &Grasp, report: &GraspReport, _prior: &PriorVerdict) -> f32 {
        // A candidate without two contacts fails the geometry checks and is never selected;
        // give it full risk so it never looks good in a table either.
        let (Some(arm), Some(mu)) = (report.torque_arm, report.mu_min) else { return 1.0 };
        0.6 * (arm / self.max_arm).min(1.0) + 0.4 * (mu / self.max_mu).min(1.0)
    }
}

/// The task prior, written in code for the L-shaped tool (parts `handle`, `hook_root`, `hook`;
/// the handle runs along +x from the rear end at x = 0 to the hook at the far end).
fn custom_prior() -> GroundedPrior {
    GroundedPrior {
        // Grasp the rear 60 % of the handle: the hook stays free and the tool stays controllable.
        preferred: vec![Region::part_along("handle", Axis::X, 0.0, 0.6)],
        // Never touch the hook or the bar under it, nor come within 5 mm of them.
        forbidden: vec![Region::Margin {
            around: Box::new(Region::Union { of: vec![Region::part("hook"), Region::part("hook_root")] }),
            margin: 0.005,
        }],
        // The front of the handle is allowed, with a penalty.
        buffer: vec![Region::part_along("handle", Axis::X, 0.8, 1.0)],
        buffer_margin: 0.01,
        rules: vec![
            // Not from below or through the table, and roughly top-down (within 60°).
            GeometricRule::NoApproachFromBelow { max_up: 0.0 },
            GeometricRule::ApproachCone { axis: [0.0, 0.0, -1.0], max_angle_deg: 60.0 },
            // The grasp centre inside the tool's body, not on an empty corner.
            GeometricRule::CentreInsideBody,
        ],
        require_preferred: false,
        marks: Default::default(),
    }
}

struct Args {
    candidates: String,
    top: usize,
    weights: SelectionWeights,
}

fn parse_args() -> Result<Args> {
    let mut args = std::env::args().skip(1);
    let (mut candidates, mut top, mut weights) = (None, 10, SelectionWeights::default());
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().with_context(|| format!("{name} needs a value\n{USAGE}"));
        match a.as_str() {
            "--top" => top = value("--top")?.parse().context("--top: not a whole number")?,
            "--lambda" => weights.lambda = number(&value("--lambda")?, "--lambda")?,
            "--beta" => weights.beta = number(&value("--beta")?, "--beta")?,
            "-h" | "--help" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            s if s.starts_with('-') => bail!("unknown option `{s}`\n{USAGE}"),
            s if candidates.is_none() => candidates = Some(s.to_owned()),
            s => bail!("unexpected argument `{s}`\n{USAGE}"),
        }
    }
    Ok(Args { candidates: candidates.context(USAGE)?, top, weights })
}

fn number(text: &str, name: &str) -> Result<f32> {
    match text.parse::<f32>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => bail!("{name}: `{text}` is not a finite number"),
    }
}

/// Reads the candidates; every error names the file.
fn read_candidates(path: &str) -> Result<Vec<Grasp>> {
    let bytes = std::fs::read(path).with_context(|| format!("{path}: cannot read"))?;
    let grasps = gtpfa::io::npy::read_graspnet_npy(&bytes).with_context(|| format!("{path}: bad GraspNet .npy"))?;
    if grasps.is_empty() {
        bail!("{path}: no candidates in the file");
    }
    Ok(grasps)
}

fn run(a: &Args, grasps: &[Grasp]) -> Result<()> {
    let task = gtpfa::assets::task(TASK)?;
    let object = &task.target_object().model;
    let gripper = Gripper::panda();
    let check = CheckConfig::default();
    // Compiling checks every part name against the object.
    let prior = CompiledPrior::new(custom_prior(), object).context("the custom prior")?;
    let risk = LeverArmRisk::for_object(object);

    let input = FilterInput::new(&task.scene, task.target, &gripper, &prior, &check);
    let f = Filtered::run(&input, grasps, a.weights, &risk);

    let c = f.counts;
    println!(
        "{} candidates of {} on `{}` ({}), gripper {}; custom prior, lever-arm risk; λ = {}, β = {}",
        c.total, a.candidates, object.name, task.spec.env_id, gripper.name, a.weights.lambda, a.weights.beta
    );
    println!("counts: keep {}, buffer {}, drop {}, geometry_fail {}", c.keep, c.buffer, c.drop, c.geometry_fail);
    if !f.reasons.is_empty() {
        let why: Vec<String> = f.reasons.iter().map(|(k, n)| format!("{k} {n}")).collect();
        println!("not kept by the prior: {}", why.join(", "));
    }
    for (rank, &i) in f.ranked.iter().take(a.top).enumerate() {
        let s = &f.scored[i];
        let terms = format!("s_base {:.3} + λ·s_prior {:.3} − β·risk {:.3}", s.s_base, s.s_prior, s.risk);
        println!("#{:<3} candidate {:>5}: S = {:.3} ({terms}), {}", rank + 1, s.index, s.score, s.verdict().name());
    }
    match f.selected() {
        Some(g) => println!("g* = candidate {g}: {}", f.scored[g].reason),
        None => println!("g*: none (no candidate passes the checks and the prior)"),
    }
    Ok(())
}

fn main() -> ExitCode {
    // Bad arguments or a bad candidates file: exit 2, as the gtpfa CLI does for bad input.
    let input = parse_args().and_then(|a| read_candidates(&a.candidates).map(|g| (a, g)));
    let (args, grasps) = match input {
        Ok(x) => x,
        Err(e) => {
            eprintln!("rank_graspnet: {e:#}");
            return ExitCode::from(2);
        }
    };
    match run(&args, &grasps) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rank_graspnet: {e:#}");
            ExitCode::FAILURE
        }
    }
}
