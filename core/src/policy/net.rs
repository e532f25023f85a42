//! The behaviour-cloning post-grasp policy: `a = denorm(MLP(norm(x)))`.
//!
//! `x` is the worker's input row (`gtpfa_sapien.policy.features`: ManiSkill's flat state
//! observation, the requested grasp in the object frame and the realised grasp after closing as
//! position + the first two rotation columns, the control step since the grasp), `a` the action
//! (an end-effector delta pose for ManiSkill's `pd_ee_delta_pose` controller: 3 translation, 3
//! rotation, normalised to [−1, 1]; then the gripper command). Hidden layers use ReLU; the last layer
//! is linear. Layers are stored as `net.<i>.weight` (out × in) and `net.<i>.bias`, as in
//! PyTorch, so the worker's NumPy forward pass reads the same file.
//!
//! ```
//! use gtpfa::policy::net::{Policy, PolicyConfig};
//! let cfg = PolicyConfig::new("pick-cube", "PickCube-v1", 4, 2, vec![8], 50);
//! let p = Policy::init(cfg, 7).unwrap();
//! let back = Policy::from_bytes(&p.config_json().unwrap(), &p.to_safetensors().unwrap()).unwrap();
//! let x = vec![vec![0.1, -0.2, 0.3, 1.0]];
//! assert_eq!(p.act(&x).unwrap(), back.act(&x).unwrap());
//! assert_eq!(p.act(&x).unwrap()[0].len(), 2);
//! ```

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::attribution::features::Normaliser;
use crate::attribution::nn::{MODEL_VERSION, Mlp, Model, ModelConfig, Params, mlp_layers, model_err, model_files};
use crate::error::{Error, Location, Result};

/// The worker's action length: an end-effector delta pose (3 translation, 3 rotation) and the
/// gripper command.
pub const ACTION_DIM: usize = 7;

/// The `format` of a policy's JSON file.
pub const POLICY_FORMAT: &str = "gtpfa.bc-policy";

pub(crate) fn ce(e: candle_core::Error) -> Error {
    model_err("policy", e)
}

/// Architecture, normalisation and what the policy is for (the JSON half of its files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyConfig {
    /// Always [`POLICY_FORMAT`].
    pub format: String,
    /// [`MODEL_VERSION`].
    pub version: u32,
    /// The task it was trained on (our name, e.g. `pull-cube-tool`).
    pub task: String,
    /// ManiSkill's env id of that task; the worker refuses the policy in another env.
    pub env_id: String,
    /// Input row length.
    pub input_dim: usize,
    /// Action length (7: an end-effector delta pose, the gripper).
    pub action_dim: usize,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Control steps the worker runs the policy for after the grasp (then it settles).
    pub horizon: u32,
    /// Normalisation of the inputs.
    pub input_norm: Normaliser,
    /// Normalisation of the actions (the network predicts normalised actions).
    pub action_norm: Normaliser,
}

impl PolicyConfig {
    /// A policy of the given sizes with identity normalisation.
    pub fn new(
        task: &str,
        env_id: &str,
        input_dim: usize,
        action_dim: usize,
        hidden: Vec<usize>,
        horizon: u32,
    ) -> Self {
        Self {
            format: POLICY_FORMAT.into(),
            version: MODEL_VERSION,
            task: task.into(),
            env_id: env_id.into(),
            input_dim,
            action_dim,
            hidden,
            horizon,
            input_norm: Normaliser::identity(input_dim),
            action_norm: Normaliser::identity(action_dim),
        }
    }

    fn sizes(&self) -> Vec<usize> {
        let mut s = vec![self.input_dim];
        s.extend(&self.hidden);
        s.push(self.action_dim);
        s
    }
}

impl ModelConfig for PolicyConfig {
    const FORMAT: &'static str = POLICY_FORMAT;

    fn tag(&self) -> (&str, u32) {
        (&self.format, self.version)
    }

    fn layers(&self) -> Vec<(String, usize, usize)> {
        mlp_layers("net", &self.sizes())
    }
}

/// A behaviour-cloning post-grasp policy.
#[derive(Debug)]
pub struct Policy {
    /// Architecture, normalisation and task.
    pub config: PolicyConfig,
    pub(crate) params: Params,
    net: Mlp,
}

impl Model for Policy {
    type Config = PolicyConfig;

    fn build(config: PolicyConfig, params: Params, _: &HashMap<String, Tensor>) -> Result<Self> {
        let field = |f: &str| Location { row: None, field: Some(f.into()) };
        if config.input_dim == 0 || config.action_dim == 0 || config.hidden.contains(&0) {
            return Err(Error::invalid(field("hidden"), "every layer needs at least one unit"));
        }
        if config.input_norm.dim() != config.input_dim {
            return Err(Error::invalid(
                field("input_norm"),
                format!("{} values, but input_dim is {}", config.input_norm.dim(), config.input_dim),
            ));
        }
        if config.action_norm.dim() != config.action_dim {
            return Err(Error::invalid(
                field("action_norm"),
                format!("{} values, but action_dim is {}", config.action_norm.dim(), config.action_dim),
            ));
        }
        let norms = config.input_norm.mean.iter().chain(&config.input_norm.std);
        let norms = norms.chain(&config.action_norm.mean).chain(&config.action_norm.std);
        if norms.clone().any(|v| !v.is_finite()) || config.input_norm.std.iter().any(|s| *s <= 0.0) {
            return Err(Error::invalid(field("input_norm"), "normalisers must be finite with positive std"));
        }
        if config.horizon == 0 {
            return Err(Error::invalid(field("horizon"), "the policy must run for at least one step"));
        }
        let net = params.mlp("net", config.hidden.len() + 1, false)?;
        Ok(Self { config, params, net })
    }

    fn config(&self) -> &PolicyConfig {
        &self.config
    }

    fn params(&self) -> &Params {
        &self.params
    }
}

model_files!(Policy, PolicyConfig);

impl Policy {
    /// Normalised actions `(batch × action_dim)` of normalised inputs.
    pub(crate) fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.net.forward(x)
    }

    /// The same policy with its parameters as fresh variables, to train it further.
    pub(crate) fn trainable(&self) -> Result<Self> {
        let params = self.params.trainable()?;
        Self::build(self.config.clone(), params, &HashMap::new())
    }

    /// Actions of input rows (denormalised). Errors name the row and value of a bad input.
    pub fn act(&self, rows: &[Vec<f32>]) -> Result<Vec<Vec<f32>>> {
        if rows.is_empty() {
            return Ok(Vec::new());
        }
        let dim = self.config.input_dim;
        let mut flat = Vec::with_capacity(rows.len() * dim);
        for (row, r) in rows.iter().enumerate() {
            flat.extend(self.config.input_norm.apply(r, row)?);
        }
        let x = Tensor::from_vec(flat, (rows.len(), dim), &Device::Cpu).map_err(ce)?;
        let y: Vec<Vec<f32>> = self.forward(&x).and_then(|y| y.to_dtype(DType::F32)?.to_vec2()).map_err(ce)?;
        let n = &self.config.action_norm;
        Ok(y.into_iter()
            .map(|r| r.iter().zip(n.mean.iter().zip(&n.std)).map(|(v, (m, s))| v * s + m).collect())
            .collect())
    }
}
