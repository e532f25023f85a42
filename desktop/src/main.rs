//! `gtpfa`: grasp-then-plan with failure attribution, from the command line.

// Everything printed to stdout goes through `stdout::outln!`, which returns write errors.
#![deny(clippy::print_stdout)]

mod attribution;
mod closed_loop;
mod cmd;
mod fuzz_paths;
mod gui;
mod inputs;
mod learn;
mod loop_report;
mod mask_file;
mod output;
mod plots;
mod progress;
mod results;
mod rollout;
mod stdout;
#[cfg(feature = "vlm")]
mod vlm;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

const CONVENTIONS: &str = "\
Conventions:
  Units are metres and radians. Grasps are stored in the *grasp frame*: origin at the grasp
  centre between the finger pads, +z = approach (palm towards finger tips), +y = closing axis,
  +x = y × z. `depth` is how far the finger tips reach beyond the centre along +z, `width` the
  opening before closing (GraspNet's meaning of both). GraspNet .npy files (x approach, y closing,
  z height) and ManiSkill Panda TCP poses (z approach, y closing) are converted on the way in and
  out. Candidates of built-in tasks are in the target object's frame; transforms are named
  `world_from_object` and applied on the left.

Exit codes: 0 success, 1 internal error, 2 bad input (the message names file, row and field).
  Results files are written before anything is printed to stdout: a closed stdout (`gtpfa check |
  head -1`) stops the printing quietly with 0; any other error writing stdout (a full disk) is 1.

Standard streams: `-` as an input (--candidates, --records, --prior, --points) reads standard
  input, once per run, with the format told by its bytes; `-` as an output file (--out, --kept,
  --report, --stats, …) writes it to standard output (candidates as JSON), and the command's own
  lines then go to stderr:  gtpfa sample -n 500 -o - | gtpfa check --candidates - --kept k.npy";

/// Task-oriented grasp-then-plan with failure attribution.
#[derive(Debug, Parser)]
#[command(name = "gtpfa", version, about, long_about = None, after_long_help = CONVENTIONS)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Sample antipodal grasp candidates on a task's object (or your own object file).
    Sample(cmd::sample::Args),
    /// Run the geometry checks on candidates and print per-reason counts.
    Check(cmd::check::Args),
    /// List the built-in tasks, their objects and parts.
    Tasks(cmd::info::TasksArgs),
    /// List the gripper presets, or print one as TOML to start a custom gripper.
    Grippers(cmd::info::GrippersArgs),
    /// Filter candidates with a task prior and rank them by S = s_base + λ·s_prior − β·risk.
    Filter(Box<cmd::filter::Args>),
    /// Run grasp-conditioned SAPIEN rollouts (ManiSkill3) and append episode records.
    Rollout(cmd::rollout::Args),
    /// Attribute failures: weak labels, train D and E on episode records, print macro-F1.
    Attribute(Box<cmd::attribute::Args>),
    /// Write the task-prior prompt, its Set-of-Mark image and the mark table for a VLM.
    Prompt(Box<cmd::prompt::Args>),
    /// Ask an OpenAI-compatible VLM for a task prior (prompt + Set-of-Mark image) and parse it.
    #[cfg(feature = "vlm")]
    Vlm(Box<cmd::vlm::Args>),
    /// The closed loop: sample, check, prior, rollouts, attribution, risk head, re-score, paired
    /// evaluation against s_base, s_base + prior and ManiSkill's OBB grasp, and a report with
    /// plots.
    Loop(Box<cmd::closed_loop::Args>),
    /// The planning side on a learned policy: expert demonstrations, behaviour cloning, a round
    /// of rollouts, attribution, fine-tuning on routed starts, and the paper's 00/01/10/11/GTP-FA
    /// ablation with 95 % intervals, plots and a report.
    Learn(Box<cmd::learn::Args>),
    /// The results section of docs/results.md from many `gtpfa loop` folders: per task and
    /// method rates with 95 % intervals, paired differences, attribution F1, plots.
    Results(Box<cmd::results::Args>),
    /// The desktop tool: the inspector's views plus rollouts, episodes, replay and attribution
    /// in one window.
    Gui(Box<gui::Args>),
    /// Serve the inspector's web page (wasm/web, built by scripts/build-web.sh) on localhost.
    Serve(cmd::serve::Args),
}

fn main() -> ExitCode {
    stdout::init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sample(a) => cmd::sample::run(&a),
        Command::Check(a) => cmd::check::run(&a),
        Command::Tasks(a) => cmd::info::tasks(&a),
        Command::Grippers(a) => cmd::info::grippers(&a),
        Command::Filter(a) => cmd::filter::run(&a),
        Command::Prompt(a) => cmd::prompt::run(&a),
        #[cfg(feature = "vlm")]
        Command::Vlm(a) => cmd::vlm::run(&a),
        Command::Rollout(a) => cmd::rollout::run(&a),
        Command::Serve(a) => cmd::serve::run(&a),
        Command::Gui(a) => gui::run(&a),
        Command::Attribute(a) => cmd::attribute::run(&a),
        Command::Loop(a) => cmd::closed_loop::run(&a),
        Command::Learn(a) => cmd::learn::run(&a),
        Command::Results(a) => cmd::results::run(&a),
    };
    // A local Ray cluster started for this command goes with it.
    rollout::ray::Cluster::stop_local();
    // A last line without a newline is still buffered; an error writing it is an error too.
    let result = result.and_then(|()| stdout::flush().map_err(anyhow::Error::from));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader went away (`| head`): the results files are already written; stop quietly.
        Err(e) if stdout_closed(&e) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = stdout::flush();
            eprintln!("error: {e:#}");
            if e.downcast_ref::<inputs::BadInput>().is_some()
                || e.chain().any(|c| c.downcast_ref::<gtpfa::Error>().is_some())
            {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// Whether `e` is a write to a stdout whose reader has gone away.
fn stdout_closed(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<stdout::StdoutError>().is_some_and(stdout::StdoutError::is_closed))
}
