//! Prior files: a VLM reply (text) with an optional grounded form, and the built-in priors.
//!
//! A prior file is TOML or JSON:
//!
//! ```toml
//! task = "pull-cube-tool"
//! reply = """
//! preferred_grasp_region: middle-to-rear of the straight handle
//! forbidden_grasp_region: hook, hook root
//! optional_buffer_region: none
//! geometric_rule: no grasps from below
//! explanation: the hook must stay free to catch the cube
//! """
//! [grounded]            # optional; without it the reply text is grounded
//! forbidden = [{ kind = "part", part = "hook" }]
//! ```
//!
//! A plain reply (`.txt`, `.md`, `.yaml`: the five `key: value` lines) is a prior file too.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::grounding::{FieldGrounding, Grounding, explain_fields, ground_reply};
use super::mask::CompiledPrior;
use super::region::{GroundedPrior, Region};
use super::reply::{PriorText, parse_reply};
use crate::error::{Error, Result};
use crate::object::ObjectModel;

/// A prior file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorFile {
    /// The task it is for (informational).
    #[serde(default)]
    pub task: Option<String>,
    /// The VLM reply, as the VLM wrote it.
    pub reply: String,
    /// The grounded form; when absent the reply is grounded from its text.
    #[serde(default)]
    pub grounded: Option<GroundedPrior>,
}

/// A prior ready to evaluate: text, grounded form, warnings.
#[derive(Clone, Debug)]
pub struct TaskPrior {
    /// The five fields.
    pub text: PriorText,
    /// The compiled grounded form.
    pub compiled: CompiledPrior,
    /// Non-fatal problems met while parsing and grounding.
    pub warnings: Vec<String>,
    /// How each field was grounded (words → regions), for `--explain` and the inspector.
    pub grounding: Vec<FieldGrounding>,
}

impl TaskPrior {
    /// Builds a prior from a reply text and an optional grounded form (which wins over the
    /// text); `marks` resolve Set-of-Mark ids of the text.
    pub fn new(
        reply: &str,
        grounded: Option<GroundedPrior>,
        object: &ObjectModel,
        marks: &BTreeMap<u32, Region>,
    ) -> Result<Self> {
        let parsed = parse_reply(reply)?;
        let mut warnings = parsed.warnings.clone();
        let g = match grounded.or_else(|| parsed.grounded.clone()) {
            Some(mut g) => {
                for (k, v) in marks {
                    g.marks.entry(*k).or_insert_with(|| v.clone());
                }
                Grounding::given(g, object, &parsed.text)
            }
            None => ground_reply(&parsed, object, marks)?,
        };
        warnings.extend(g.warnings);
        Ok(Self { text: parsed.text, compiled: CompiledPrior::new(g.prior, object)?, warnings, grounding: g.fields })
    }

    /// How the reply was grounded, a line per field (see [`Grounding::explain`]).
    pub fn explain(&self) -> String {
        explain_fields(&self.grounding)
    }

    /// Parses a prior file: TOML/JSON [`PriorFile`], or a bare reply when `name` ends in
    /// `.txt`, `.md`, `.yaml` or `.yml`.
    pub fn from_file_text(name: &str, text: &str, object: &ObjectModel, marks: &BTreeMap<u32, Region>) -> Result<Self> {
        let lower = name.to_ascii_lowercase();
        let text = crate::io::strip_bom(text);
        let file: PriorFile = if lower.ends_with(".toml") {
            toml::from_str(text).map_err(|e| Error::parse("TOML", e))?
        } else if lower.ends_with(".json") && !text.contains("preferred_grasp_region\":") {
            serde_json::from_str(text).map_err(|e| Error::parse("JSON", e))?
        } else {
            PriorFile { task: None, reply: text.to_owned(), grounded: None }
        };
        Self::new(&file.reply, file.grounded, object, marks)
    }

    /// A prior with no regions and no rules: every geometry-passing candidate is kept with
    /// `s_prior` = 0 (for objects without a task prior).
    ///
    /// # Errors
    /// Never for a valid object; the result type is that of [`TaskPrior::new`].
    pub fn neutral(object: &ObjectModel) -> Result<Self> {
        let reply = "preferred_grasp_region: none\nforbidden_grasp_region: none\noptional_buffer_region: none\ngeometric_rule: none\nexplanation: no task prior for this object\n";
        Self::new(reply, Some(GroundedPrior::default()), object, &BTreeMap::new())
    }

    /// The built-in prior of a task (`assets/priors/<task>.toml`).
    pub fn builtin(task: &str, object: &ObjectModel) -> Result<Self> {
        let spec = crate::assets::task_spec(task)?;
        let text = crate::assets::prior_text(&spec.name)?;
        Self::from_file_text(&format!("{}.toml", spec.name), text, object, &BTreeMap::new())
    }
}
