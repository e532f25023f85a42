//! What a loop folder was made with (`loop.json`), and how two such settings differ.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

/// What a folder was made with (`loop.json`); a rerun must match it. Worker count, Python and
/// timeout may change between runs: they do not change the numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct LoopConfig {
    pub format: String,
    pub task: String,
    pub iters: usize,
    pub candidates: usize,
    pub pool: usize,
    pub trials: u32,
    pub top_k: usize,
    pub eval_trials: u32,
    pub lambda: f32,
    pub beta: f32,
    pub seed: u64,
    pub theta_low: f32,
    pub theta_high: f32,
    pub soft: bool,
    pub split: f32,
    pub epochs_d: usize,
    pub batch_d: usize,
    pub epochs_e: usize,
    pub batch_e: usize,
    pub lr: f64,
    pub sweep: bool,
    pub sim: serde_json::Map<String, serde_json::Value>,
}

/// Which settings differ between two configs, e.g. `pool 8 → 4`.
pub fn config_diff(old: &serde_json::Value, new: &serde_json::Value) -> String {
    let (Some(o), Some(n)) = (old.as_object(), new.as_object()) else { return "different format".into() };
    let keys: BTreeSet<&String> = o.keys().chain(n.keys()).collect();
    let diffs: Vec<String> = keys
        .into_iter()
        .filter(|k| o.get(*k) != n.get(*k))
        .map(|k| {
            let show = |v: Option<&serde_json::Value>| v.map_or("—".into(), ToString::to_string);
            format!("{k} {} → {}", show(o.get(k)), show(n.get(k)))
        })
        .collect();
    diffs.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_diff_names_what_changed() {
        let a = serde_json::json!({"pool": 8, "seed": 0});
        let b = serde_json::json!({"pool": 4, "seed": 0});
        assert_eq!(config_diff(&a, &b), "pool 8 → 4");
    }
}
