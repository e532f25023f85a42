//! The planning side of GTP-FA (paper Sec. 4.4): a learned post-grasp policy and the data it is
//! fine-tuned on.
//!
//! - [`net`] (feature `nn`): the behaviour-cloning policy, an MLP from the worker's input
//!   features (ManiSkill's state observation, the requested grasp, the realised grasp, the step)
//!   to an action (an end-effector delta pose and the gripper command), saved as safetensors + JSON
//!   (`gtpfa.bc-policy`).
//! - [`train`] (feature `train`): seeded, sample-weighted behaviour cloning, from scratch or
//!   from a trained policy (fine-tuning).
//! - [`starts`]: the paper's ablation variants (`00`, `01`, `10`, `11`, GTP-FA) and which
//!   starts, with which weights, the planning side of each learns from: every failure with
//!   weight 1 (`01`, `11`), or hard-P starts drawn from the reshaped distribution `μ_ρ` with the
//!   attributed `w_P` (GTP-FA).
//!
//! ```
//! use gtpfa::policy::starts::Variant;
//! let v: Variant = "01".parse().unwrap();
//! assert!(v.fine_tunes() && !v.uses_risk());
//! assert_eq!(Variant::ALL.len(), 5);
//! ```

#[cfg(feature = "nn")]
pub mod net;
pub mod starts;
#[cfg(feature = "train")]
pub mod train;
