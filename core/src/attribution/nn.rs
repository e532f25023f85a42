//! The attribution networks on candle (CPU): the discriminator D, the embedding model E with
//! its embedding bank, and the risk head r_φ. Each saves as a safetensors file (weights, plus
//! E's bank) and a JSON config (architecture, feature normalisation, task vocabulary), and
//! loads from those bytes — in the browser too.
//!
//! - **D** (encode–fuse–classify): four encoders, one per input group (task, state, grasp, ξ),
//!   each `Linear → ReLU → Linear → ReLU`; their outputs are concatenated and classified by
//!   `Linear → ReLU → Linear` into three logits; `p_D = softmax(logits)` over (G1, G2, P).
//! - **E**: `x_g → Linear → ReLU → Linear → ReLU → Linear`, L2-normalised to `e`; two linear
//!   auxiliary heads on `e` predict success/failure and the failure mode during training.
//! - **r_φ**: `z(g) → Linear → ReLU → Linear → ReLU → Linear → sigmoid`.
//!
//! Linear layers are stored as `<name>.weight` (out × in) and `<name>.bias`, as in PyTorch.
//!
//! ```
//! use gtpfa::attribution::nn::{Discriminator, DiscriminatorConfig};
//! let d = Discriminator::init(DiscriminatorConfig::new(vec!["pick-cube".into()]), 7).unwrap();
//! let (weights, config) = (d.to_safetensors().unwrap(), d.config_json().unwrap());
//! let back = Discriminator::from_bytes(&config, &weights).unwrap();
//! assert_eq!(back.config, d.config);
//! ```

use std::collections::{BTreeMap, HashMap};

use candle_core::{D, DType, Device, Tensor, Var};
use candle_nn::{Linear, Module};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::ModeProbs;
use super::features::{DFeatures, GRASP_DIM, Normaliser, RISK_DIM, STATE_DIM, XG_DIM, XI_DIM, risk_features};
use super::fusion::{Fused, FusionConfig, fuse};
use super::knn::{EmbeddingBank, KnnConfig, KnnPrior};
use crate::check::GraspReport;
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::pipeline::RiskModel;
use crate::prior::PriorVerdict;

/// Version of the model file pair; bumped on any change an older reader would misread.
pub const MODEL_VERSION: u32 = 1;

pub(crate) fn model_err(what: &str, e: impl std::fmt::Display) -> Error {
    Error::invalid(Location { row: None, field: Some(what.into()) }, e.to_string())
}

fn ce(e: candle_core::Error) -> Error {
    model_err("model", e)
}

/// Named parameters: the tensors, and the variables that own them while training.
#[derive(Debug, Default)]
pub(crate) struct Params {
    pub(crate) tensors: BTreeMap<String, Tensor>,
    pub(crate) vars: Vec<Var>,
}

impl Params {
    /// Fresh PyTorch-style initialisation `U(−1/√in, 1/√in)` of the named linear layers.
    pub(crate) fn init(layers: &[(String, usize, usize)], seed: u64) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut p = Self::default();
        for (name, n_in, n_out) in layers {
            #[allow(clippy::cast_precision_loss)]
            let bound = 1.0 / (*n_in as f32).sqrt();
            let mut draw =
                |n: usize| -> Vec<f32> { (0..n).map(|_| (rng.random::<f32>() * 2.0 - 1.0) * bound).collect() };
            let w = Tensor::from_vec(draw(n_in * n_out), (*n_out, *n_in), &Device::Cpu).map_err(ce)?;
            let b = Tensor::from_vec(draw(*n_out), *n_out, &Device::Cpu).map_err(ce)?;
            for (suffix, t) in [("weight", w), ("bias", b)] {
                let v = Var::from_tensor(&t).map_err(ce)?;
                p.tensors.insert(format!("{name}.{suffix}"), v.as_tensor().clone());
                p.vars.push(v);
            }
        }
        Ok(p)
    }

    /// The same parameters as fresh variables (copies), for training a loaded model further.
    pub(crate) fn trainable(&self) -> Result<Self> {
        let mut p = Self::default();
        for (name, t) in &self.tensors {
            // A copy: a trained model's tensors are variables already, and `Var::from_tensor`
            // would hand back the same variable (training would change the original).
            let v = Var::from_tensor(&t.copy().map_err(ce)?).map_err(ce)?;
            p.tensors.insert(name.clone(), v.as_tensor().clone());
            p.vars.push(v);
        }
        Ok(p)
    }

    /// Parameters read from safetensors bytes; shapes of `layers` are checked.
    pub(crate) fn load(bytes: &[u8], layers: &[(String, usize, usize)]) -> Result<(Self, HashMap<String, Tensor>)> {
        let mut all =
            candle_core::safetensors::load_buffer(bytes, &Device::Cpu).map_err(|e| Error::parse("safetensors", e))?;
        let mut p = Self::default();
        for (name, n_in, n_out) in layers {
            for (suffix, shape) in [("weight", vec![*n_out, *n_in]), ("bias", vec![*n_out])] {
                let key = format!("{name}.{suffix}");
                let t = all.remove(&key).ok_or_else(|| model_err(&key, format!("tensor `{key}` is missing")))?;
                if t.dims() != shape.as_slice() {
                    return Err(model_err(
                        &key,
                        format!("tensor `{key}` has shape {:?}, expected {shape:?}", t.dims()),
                    ));
                }
                let t = t.to_dtype(DType::F32).map_err(ce)?;
                p.tensors.insert(key, t);
            }
        }
        Ok((p, all))
    }

    fn linear(&self, name: &str) -> Result<Linear> {
        let get = |s: &str| {
            let key = format!("{name}.{s}");
            self.tensors.get(&key).cloned().ok_or_else(|| model_err(&key, format!("tensor `{key}` is missing")))
        };
        Ok(Linear::new(get("weight")?, Some(get("bias")?)))
    }

    pub(crate) fn mlp(&self, prefix: &str, n_layers: usize, final_relu: bool) -> Result<Mlp> {
        let layers = (0..n_layers).map(|i| self.linear(&format!("{prefix}.{i}"))).collect::<Result<_>>()?;
        Ok(Mlp { layers, final_relu })
    }

    fn to_bytes(&self, extra: &BTreeMap<String, Tensor>) -> Result<Vec<u8>> {
        let all: BTreeMap<&str, &Tensor> =
            self.tensors.iter().chain(extra.iter()).map(|(k, v)| (k.as_str(), v)).collect();
        safetensors::serialize(all, None).map_err(|e| model_err("safetensors", e))
    }
}

/// The linear layers `(name, in, out)` of an MLP with the given sizes `[in, h…, out]`.
pub(crate) fn mlp_layers(prefix: &str, sizes: &[usize]) -> Vec<(String, usize, usize)> {
    sizes.windows(2).enumerate().map(|(i, w)| (format!("{prefix}.{i}"), w[0], w[1])).collect()
}

/// A stack of linear layers with ReLU between them (and after the last with `final_relu`).
#[derive(Clone, Debug)]
pub(crate) struct Mlp {
    layers: Vec<Linear>,
    final_relu: bool,
}

impl Mlp {
    pub(crate) fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        let n = self.layers.len();
        for (i, l) in self.layers.iter().enumerate() {
            h = l.forward(&h)?;
            if i + 1 < n || self.final_relu {
                h = h.relu()?;
            }
        }
        Ok(h)
    }
}

/// A `(rows × dim)` tensor of normalised feature rows.
pub(crate) fn rows_tensor(rows: &[&[f32]], norm: &Normaliser) -> Result<Tensor> {
    let dim = norm.dim();
    let mut flat = Vec::with_capacity(rows.len() * dim);
    for (row, r) in rows.iter().enumerate() {
        flat.extend(norm.apply(r, row)?);
    }
    Tensor::from_vec(flat, (rows.len(), dim), &Device::Cpu).map_err(ce)
}

fn check_format(found: &str, version: u32, expected: &str) -> Result<()> {
    if found != expected {
        return Err(model_err("format", format!("config is `{found}`, expected `{expected}`")));
    }
    if version != MODEL_VERSION {
        return Err(model_err("version", format!("model version {version}, this gtpfa reads {MODEL_VERSION}")));
    }
    Ok(())
}

fn probs_of(t: &Tensor) -> Result<Vec<ModeProbs>> {
    let p = candle_nn::ops::softmax(t, D::Minus1).map_err(ce)?;
    let rows: Vec<Vec<f32>> = p.to_vec2().map_err(ce)?;
    Ok(rows.into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

/// The JSON half of a model's files: a `format` tag, a version, and the linear layers it implies.
pub(crate) trait ModelConfig: Serialize + DeserializeOwned {
    /// The `format` value of this kind of config.
    const FORMAT: &'static str;
    /// The `format` and `version` fields.
    fn tag(&self) -> (&str, u32);
    /// The linear layers `(name, in, out)` of the architecture.
    fn layers(&self) -> Vec<(String, usize, usize)>;
}

/// What D, E and r_φ share: a config, the parameters of its layers, and how the model is built
/// from the two. Their `init`, `from_bytes`, `to_safetensors` and `config_json` are these
/// provided methods.
pub(crate) trait Model: Sized {
    type Config: ModelConfig;

    /// Checks the config and builds the model. `extra` holds the tensors of the file beyond the
    /// layers (E's bank); it is empty for a fresh model.
    fn build(config: Self::Config, params: Params, extra: &HashMap<String, Tensor>) -> Result<Self>;
    fn config(&self) -> &Self::Config;
    fn params(&self) -> &Params;

    /// Tensors saved beside the layers.
    fn extra_tensors(&self) -> Result<BTreeMap<String, Tensor>> {
        Ok(BTreeMap::new())
    }

    /// A freshly initialised model (seeded).
    fn fresh(config: Self::Config, seed: u64) -> Result<Self> {
        let params = Params::init(&config.layers(), seed)?;
        Self::build(config, params, &HashMap::new())
    }

    /// The model from its JSON config and safetensors bytes.
    fn load(config_json: &str, safetensors: &[u8]) -> Result<Self> {
        let config: Self::Config = serde_json::from_str(config_json).map_err(|e| Error::parse("JSON", e))?;
        let (format, version) = config.tag();
        check_format(format, version, Self::Config::FORMAT)?;
        let (params, extra) = Params::load(safetensors, &config.layers())?;
        Self::build(config, params, &extra)
    }

    /// Weights (and extra tensors) as safetensors bytes.
    fn weights_bytes(&self) -> Result<Vec<u8>> {
        self.params().to_bytes(&self.extra_tensors()?)
    }

    /// The config as pretty JSON.
    fn config_text(&self) -> Result<String> {
        serde_json::to_string_pretty(self.config()).map_err(|e| model_err("config", e))
    }
}

/// The public file API of a [`Model`]: `init`, `from_bytes`, `to_safetensors`, `config_json`.
macro_rules! model_files {
    ($ty:ident, $cfg:ident) => {
        impl $ty {
            /// A freshly initialised model (seeded; E's bank starts empty).
            pub fn init(config: $cfg, seed: u64) -> Result<Self> {
                Self::fresh(config, seed)
            }

            /// Loads the model from its JSON config and safetensors bytes (E: with its bank).
            pub fn from_bytes(config_json: &str, safetensors: &[u8]) -> Result<Self> {
                Self::load(config_json, safetensors)
            }

            /// The weights (E: and its bank) as safetensors bytes.
            pub fn to_safetensors(&self) -> Result<Vec<u8>> {
                self.weights_bytes()
            }

            /// The config as pretty JSON.
            ///
            /// # Errors
            /// When serde_json cannot serialise the config (rather than writing an empty file).
            pub fn config_json(&self) -> Result<String> {
                self.config_text()
            }
        }
    };
}
pub(crate) use model_files;

// ---------------------------------------------------------------------------------------------
// D

/// Architecture and feature normalisation of D (the JSON half of its model files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiscriminatorConfig {
    /// Always `gtpfa.discriminator`.
    pub format: String,
    /// [`MODEL_VERSION`].
    pub version: u32,
    /// Tasks of the one-hot (plus an unknown slot).
    pub task_vocab: Vec<String>,
    /// Input sizes of the groups task, state, grasp, ξ.
    pub group_dims: [usize; 4],
    /// Hidden width of each encoder (32).
    pub encoder_hidden: usize,
    /// Output width of each encoder (16).
    pub encoder_out: usize,
    /// Hidden width of the classification head (64).
    pub head_hidden: usize,
    /// Normalisation of each group.
    pub normalisers: [Normaliser; 4],
}

impl DiscriminatorConfig {
    /// The default architecture for a task vocabulary, with identity normalisation.
    pub fn new(task_vocab: Vec<String>) -> Self {
        let dims = [task_vocab.len() + 1, STATE_DIM, GRASP_DIM, XI_DIM];
        Self {
            format: Self::FORMAT.into(),
            version: MODEL_VERSION,
            task_vocab,
            group_dims: dims,
            encoder_hidden: 32,
            encoder_out: 16,
            head_hidden: 64,
            normalisers: dims.map(Normaliser::identity),
        }
    }

    fn validate(&self) -> Result<()> {
        for (g, (d, n)) in self.group_dims.iter().zip(&self.normalisers).enumerate() {
            if n.dim() != *d || n.std.len() != *d {
                return Err(model_err(
                    "normalisers",
                    format!("group {g} has {d} inputs but its normaliser {}", n.dim()),
                ));
            }
        }
        if self.group_dims[0] != self.task_vocab.len() + 1 {
            return Err(model_err("task_vocab", "task group size does not match the vocabulary"));
        }
        Ok(())
    }
}

impl ModelConfig for DiscriminatorConfig {
    const FORMAT: &'static str = "gtpfa.discriminator";

    fn tag(&self) -> (&str, u32) {
        (&self.format, self.version)
    }

    fn layers(&self) -> Vec<(String, usize, usize)> {
        let mut v = Vec::new();
        for (g, d) in self.group_dims.iter().enumerate() {
            v.extend(mlp_layers(&format!("enc{g}"), &[*d, self.encoder_hidden, self.encoder_out]));
        }
        v.extend(mlp_layers("head", &[4 * self.encoder_out, self.head_hidden, 3]));
        v
    }
}

/// The failure attribution discriminator D.
#[derive(Debug)]
pub struct Discriminator {
    /// Architecture and normalisation.
    pub config: DiscriminatorConfig,
    pub(crate) params: Params,
    encoders: Vec<Mlp>,
    head: Mlp,
}

impl Model for Discriminator {
    type Config = DiscriminatorConfig;

    fn build(config: DiscriminatorConfig, params: Params, _: &HashMap<String, Tensor>) -> Result<Self> {
        config.validate()?;
        let encoders = (0..4).map(|g| params.mlp(&format!("enc{g}"), 2, true)).collect::<Result<_>>()?;
        let head = params.mlp("head", 2, false)?;
        Ok(Self { config, params, encoders, head })
    }

    fn config(&self) -> &DiscriminatorConfig {
        &self.config
    }

    fn params(&self) -> &Params {
        &self.params
    }
}

model_files!(Discriminator, DiscriminatorConfig);

impl Discriminator {
    /// Normalised input tensors of a batch.
    pub(crate) fn inputs(&self, rows: &[&DFeatures]) -> Result<[Tensor; 4]> {
        let mut out = Vec::with_capacity(4);
        for g in 0..4 {
            let group: Vec<&[f32]> = rows.iter().map(|r| r.groups()[g]).collect();
            out.push(rows_tensor(&group, &self.config.normalisers[g])?);
        }
        out.try_into().map_err(|_| model_err("inputs", "four groups"))
    }

    /// Logits `(batch × 3)` of normalised inputs.
    pub(crate) fn logits(&self, x: &[Tensor; 4]) -> candle_core::Result<Tensor> {
        let enc = self.encoders.iter().zip(x).map(|(e, xi)| e.forward(xi)).collect::<candle_core::Result<Vec<_>>>()?;
        self.head.forward(&Tensor::cat(&enc, 1)?)
    }

    /// `p_D` over (G1, G2, P) for each row. Errors name the row and group of a bad input.
    pub fn predict(&self, rows: &[DFeatures]) -> Result<Vec<ModeProbs>> {
        if rows.is_empty() {
            return Ok(Vec::new());
        }
        let refs: Vec<&DFeatures> = rows.iter().collect();
        let x = self.inputs(&refs)?;
        probs_of(&self.logits(&x).map_err(ce)?)
    }
}

// ---------------------------------------------------------------------------------------------
// E

/// Architecture and normalisation of E (the JSON half of its model files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EmbedderConfig {
    /// Always `gtpfa.embedder`.
    pub format: String,
    /// [`MODEL_VERSION`].
    pub version: u32,
    /// Input size (`x_g`, [`XG_DIM`]).
    pub input_dim: usize,
    /// Hidden width (64).
    pub hidden: usize,
    /// Embedding dimension `d` (16).
    pub dim: usize,
    /// Normalisation of `x_g`.
    pub normaliser: Normaliser,
    /// The functional parts `x_g` was computed with.
    pub functional_parts: Vec<String>,
}

impl EmbedderConfig {
    /// The default architecture, identity normalisation.
    pub fn new(functional_parts: Vec<String>) -> Self {
        Self {
            format: Self::FORMAT.into(),
            version: MODEL_VERSION,
            input_dim: XG_DIM,
            hidden: 64,
            dim: 16,
            normaliser: Normaliser::identity(XG_DIM),
            functional_parts,
        }
    }
}

impl ModelConfig for EmbedderConfig {
    const FORMAT: &'static str = "gtpfa.embedder";

    fn tag(&self) -> (&str, u32) {
        (&self.format, self.version)
    }

    fn layers(&self) -> Vec<(String, usize, usize)> {
        let mut v = mlp_layers("body", &[self.input_dim, self.hidden, self.hidden, self.dim]);
        v.push(("success".into(), self.dim, 2));
        v.push(("mode".into(), self.dim, 3));
        v
    }
}

/// The grasp-conditioned embedding model E with its embedding bank.
#[derive(Debug)]
pub struct Embedder {
    /// Architecture and normalisation.
    pub config: EmbedderConfig,
    /// The bank `B = {(e_j, m_j)}` the kNN prior votes over.
    pub bank: EmbeddingBank,
    pub(crate) params: Params,
    body: Mlp,
    /// The training heads: loaded and saved with E, used only by the `train` feature.
    #[cfg_attr(not(feature = "train"), allow(dead_code))]
    pub(crate) success_head: Linear,
    #[cfg_attr(not(feature = "train"), allow(dead_code))]
    pub(crate) mode_head: Linear,
}

impl Model for Embedder {
    type Config = EmbedderConfig;

    /// The bank is read from `extra` (`bank.embeddings`, `bank.targets`); empty without them.
    fn build(config: EmbedderConfig, params: Params, extra: &HashMap<String, Tensor>) -> Result<Self> {
        let mut bank = EmbeddingBank::new(config.dim);
        if let (Some(e), Some(t)) = (extra.get("bank.embeddings"), extra.get("bank.targets")) {
            let e: Vec<Vec<f32>> = e.to_dtype(DType::F32).and_then(|e| e.to_vec2()).map_err(ce)?;
            let t: Vec<Vec<f32>> = t.to_dtype(DType::F32).and_then(|t| t.to_vec2()).map_err(ce)?;
            if e.len() != t.len() {
                return Err(model_err("bank.targets", "bank embeddings and targets differ in number"));
            }
            for (ei, ti) in e.iter().zip(&t) {
                let target =
                    <[f32; 3]>::try_from(ti.as_slice()).map_err(|_| model_err("bank.targets", "need 3 columns"))?;
                bank.push(ei, target)?;
            }
        }
        if config.normaliser.dim() != config.input_dim {
            return Err(model_err("normaliser", "normaliser size does not match input_dim"));
        }
        let body = params.mlp("body", 3, false)?;
        let success_head = params.linear("success")?;
        let mode_head = params.linear("mode")?;
        Ok(Self { config, bank, params, body, success_head, mode_head })
    }

    fn config(&self) -> &EmbedderConfig {
        &self.config
    }

    fn params(&self) -> &Params {
        &self.params
    }

    /// The bank, when it is not empty.
    fn extra_tensors(&self) -> Result<BTreeMap<String, Tensor>> {
        let mut extra = BTreeMap::new();
        if !self.bank.is_empty() {
            let (n, d) = (self.bank.len(), self.bank.dim());
            let e: Vec<f32> = (0..n).flat_map(|j| self.bank.embedding(j).unwrap_or(&[]).to_vec()).collect();
            let t: Vec<f32> = (0..n).flat_map(|j| self.bank.target(j).unwrap_or([0.0; 3])).collect();
            extra.insert("bank.embeddings".into(), Tensor::from_vec(e, (n, d), &Device::Cpu).map_err(ce)?);
            extra.insert("bank.targets".into(), Tensor::from_vec(t, (n, 3), &Device::Cpu).map_err(ce)?);
        }
        Ok(extra)
    }
}

model_files!(Embedder, EmbedderConfig);

impl Embedder {
    /// Unit-length embeddings of normalised inputs.
    pub(crate) fn embed_tensor(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let h = self.body.forward(x)?;
        let n = h.sqr()?.sum_keepdim(1)?.sqrt()?.clamp(1e-12, f64::MAX)?;
        h.broadcast_div(&n)
    }

    /// `e = f_θ(x_g)` for each row of `x_g` features, unit length.
    pub fn embed(&self, rows: &[Vec<f32>]) -> Result<Vec<Vec<f32>>> {
        if rows.is_empty() {
            return Ok(Vec::new());
        }
        let refs: Vec<&[f32]> = rows.iter().map(Vec::as_slice).collect();
        let x = rows_tensor(&refs, &self.config.normaliser)?;
        self.embed_tensor(&x).and_then(|e| e.to_vec2()).map_err(ce)
    }

    /// Replaces the bank with the given embeddings and mode targets.
    pub fn set_bank(&mut self, embeddings: &[Vec<f32>], targets: &[ModeProbs]) -> Result<()> {
        let mut bank = EmbeddingBank::new(self.config.dim);
        for (e, t) in embeddings.iter().zip(targets) {
            bank.push(e, *t)?;
        }
        self.bank = bank;
        Ok(())
    }

    /// The kNN prior `p̃_E` of each `x_g` row (`None` with an empty bank).
    pub fn priors(&self, rows: &[Vec<f32>], knn: &KnnConfig) -> Result<Vec<Option<KnnPrior>>> {
        self.embed(rows)?.iter().map(|e| self.bank.prior(e, knn)).collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Fused diagnosis

/// The diagnosis of one episode: D's output, E's prior and their fusion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Diagnosis {
    /// `p_D`.
    pub p_d: ModeProbs,
    /// `p̃_E` (`None` with an empty bank).
    pub p_e: Option<ModeProbs>,
    /// `p_fuse` and how it was formed.
    pub fused: Fused,
}

/// Diagnoses episodes with D, E's kNN prior and fusion. `d_rows[i]` and `xg_rows[i]` describe
/// the same episode.
pub fn diagnose(
    d: &Discriminator,
    e: &Embedder,
    d_rows: &[DFeatures],
    xg_rows: &[Vec<f32>],
    knn: &KnnConfig,
    fusion: &FusionConfig,
) -> Result<Vec<Diagnosis>> {
    if d_rows.len() != xg_rows.len() {
        return Err(model_err("x_g", format!("{} D rows but {} x_g rows", d_rows.len(), xg_rows.len())));
    }
    let p_d = d.predict(d_rows)?;
    let priors = e.priors(xg_rows, knn)?;
    Ok(p_d
        .into_iter()
        .zip(priors)
        .map(|(p_d, prior)| {
            let p_e = prior.map(|k| k.p);
            Diagnosis { p_d, p_e, fused: fuse(p_d, p_e, fusion) }
        })
        .collect())
}

// ---------------------------------------------------------------------------------------------
// r_φ

/// Architecture and normalisation of the risk head (the JSON half of its model files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RiskHeadConfig {
    /// Always `gtpfa.risk`.
    pub format: String,
    /// [`MODEL_VERSION`].
    pub version: u32,
    /// Input size (`z(g)`, [`RISK_DIM`]).
    pub input_dim: usize,
    /// Hidden width (32).
    pub hidden: usize,
    /// Normalisation of `z(g)`.
    pub normaliser: Normaliser,
    /// The target object's functional parts, for [`risk_features`].
    pub functional_parts: Vec<String>,
}

impl RiskHeadConfig {
    /// The default architecture, identity normalisation.
    pub fn new(functional_parts: Vec<String>) -> Self {
        Self {
            format: Self::FORMAT.into(),
            version: MODEL_VERSION,
            input_dim: RISK_DIM,
            hidden: 32,
            normaliser: Normaliser::identity(RISK_DIM),
            functional_parts,
        }
    }
}

impl ModelConfig for RiskHeadConfig {
    const FORMAT: &'static str = "gtpfa.risk";

    fn tag(&self) -> (&str, u32) {
        (&self.format, self.version)
    }

    fn layers(&self) -> Vec<(String, usize, usize)> {
        mlp_layers("risk", &[self.input_dim, self.hidden, self.hidden, 1])
    }
}

/// The risk head `r_φ(z(g)) ≈ p_fuse(G2)`: scores candidates before execution. Implements
/// [`RiskModel`] for [`crate::pipeline::score_candidates`].
#[derive(Debug)]
pub struct RiskHead {
    /// Architecture and normalisation.
    pub config: RiskHeadConfig,
    pub(crate) params: Params,
    net: Mlp,
}

impl Model for RiskHead {
    type Config = RiskHeadConfig;

    fn build(config: RiskHeadConfig, params: Params, _: &HashMap<String, Tensor>) -> Result<Self> {
        if config.normaliser.dim() != config.input_dim {
            return Err(model_err("normaliser", "normaliser size does not match input_dim"));
        }
        let net = params.mlp("risk", 3, false)?;
        Ok(Self { config, params, net })
    }

    fn config(&self) -> &RiskHeadConfig {
        &self.config
    }

    fn params(&self) -> &Params {
        &self.params
    }
}

model_files!(RiskHead, RiskHeadConfig);

impl RiskHead {
    /// Logits `(batch × 1)` of normalised inputs.
    pub(crate) fn logits(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.net.forward(x)
    }

    /// Risks in [0, 1] of `z(g)` rows.
    pub fn predict(&self, rows: &[Vec<f32>]) -> Result<Vec<f32>> {
        if rows.is_empty() {
            return Ok(Vec::new());
        }
        let refs: Vec<&[f32]> = rows.iter().map(Vec::as_slice).collect();
        let x = rows_tensor(&refs, &self.config.normaliser)?;
        let p = candle_nn::ops::sigmoid(&self.logits(&x).map_err(ce)?).map_err(ce)?;
        p.flatten_all().and_then(|p| p.to_vec1()).map_err(ce)
    }
}

impl RiskModel for RiskHead {
    /// `r_φ(z(g))`; 0 if the features cannot be evaluated (they are always finite and of the
    /// right length, and the head's input size is checked when it is built).
    fn risk(&self, grasp: &Grasp, report: &GraspReport, prior: &PriorVerdict) -> f32 {
        let z = risk_features(grasp, report, prior, &self.config.functional_parts);
        self.predict(&[z]).ok().and_then(|v| v.first().copied()).unwrap_or(0.0)
    }
}
