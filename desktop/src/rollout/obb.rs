//! ManiSkill's own scripted grasp of a task (the OBB grasp of its motion-planning solutions),
//! asked of a rollout worker, as a grasp gtpfa can check, score and roll out like a candidate.
//! The worker side is `gtpfa_sapien/obb.py`.

use std::time::Duration;

use anyhow::{Result, anyhow};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::task::Task;
use serde::{Deserialize, Serialize};

use super::settings::SimArgs;
use super::worker::{Event, Message, ObbRequest, Worker};

/// ManiSkill's grasp of a task, in the target object's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObbGrasp {
    /// The grasp (object frame; depth is the Panda's tip depth, width the open hand).
    pub grasp: Grasp,
    /// Where it comes from, in words (solution, actor, seed).
    pub source: String,
}

/// Starts one worker and asks it for ManiSkill's OBB grasp of `task` at the reset of `seed`.
/// `Ok(Err(reason))`, the worker's words, when the task has none (its solution does not grasp,
/// or ManiSkill has no solution for it).
pub fn maniskill_obb_grasp(sim: &SimArgs, task: &Task, seed: u64) -> Result<Result<ObbGrasp, String>> {
    let mut w = Worker::start(&sim.worker_spec(), sim.startup()).map_err(super::start_error)?;
    let answer = ask(&mut w, task, seed, sim.timeout());
    w.shutdown();
    answer
}

fn ask(w: &mut Worker, task: &Task, seed: u64, timeout: Duration) -> Result<Result<ObbGrasp, String>> {
    w.send(&ObbRequest::new(&task.spec.name, seed)).map_err(|e| anyhow!("cannot send to the worker: {e}"))?;
    loop {
        match w.next(timeout) {
            Ok(Event::Msg(Message::ObbGrasp { object_from_tcp, width, source })) => {
                let pose = object_from_tcp.to_pose();
                let grasp = Grasp::from_maniskill_tcp(pose, width, Gripper::panda().tcp_depth);
                grasp.validate(0).map_err(|e| anyhow!("the worker's OBB grasp is not a grasp: {e}"))?;
                return Ok(Ok(ObbGrasp { grasp, source }));
            }
            Ok(Event::Msg(Message::Error { message, code })) => {
                return if code.as_deref() == Some("no_obb_grasp") {
                    Ok(Err(message))
                } else {
                    Err(anyhow!("the worker rejected the OBB-grasp request: {message}"))
                };
            }
            Ok(Event::Msg(_)) => {}
            Ok(Event::Garbage(line)) => eprintln!("warning: worker wrote a non-protocol line: {line}"),
            Ok(Event::Eof) => {
                return Err(anyhow!("the worker exited while computing the OBB grasp:\n{}", w.stderr_tail(8)));
            }
            Err(_) => return Err(anyhow!("the worker sent nothing for {} s (OBB grasp)", timeout.as_secs())),
        }
    }
}
