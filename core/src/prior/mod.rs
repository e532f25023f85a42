//! Task priors: the VLM's coarse constraints turned into keep / drop / buffer decisions.
//!
//! A prior has two layers: the VLM's free text ([`PriorText`], the paper's five fields) and a
//! grounded, machine-readable form ([`GroundedPrior`]) that refers to the object's parts,
//! Set-of-Mark ids, primitive regions and geometric rules.

mod grounding;
mod parts;
mod region;
mod reply;
mod structured;
mod tint;
mod words;

pub use grounding::{FIELD_NAMES, FieldGrounding, Grounding, Phrase, explain_fields, ground_reply, ground_text};
pub use parts::{End, PartFrame, PartFrames, part_range};
pub use region::{Along, GeometricRule, GroundedPrior, Region, SurfaceSide};
pub use reply::{FIELDS, ParsedReply, PriorText, is_none_value, parse_reply};
pub use structured::{
    RULE_CODES, RegionRef, RuleRef, STRUCTURED_KEYS, StructuredAnswer, StructuredRegions, answer_schema,
};
pub use tint::{RegionField, TintedTriangle, tinted_triangles};
mod mask;

pub use mask::{CompiledPrior, PriorScene, PriorVerdict, Verdict};
mod file;

pub use file::{PriorFile, TaskPrior};
mod marks;
mod prompt;

pub use marks::{MARK_FILE_FORMAT, Mark, MarkFile, MarkOptions, MarkTable, choose_marks};
pub use prompt::{PromptOptions, QUALIFIERS, SYSTEM_PROMPT, approach_words, build_prompt, part_aabb};
mod image_mask;

pub use image_mask::{CameraIntrinsics, ImageMaskPrior, MaskRole};
