//! Task priors: the VLM's coarse constraints turned into keep / drop / buffer decisions.
//!
//! A prior has two layers: the VLM's free text ([`PriorText`], the paper's five fields) and a
//! grounded, machine-readable form ([`GroundedPrior`]) that refers to the object's parts,
//! Set-of-Mark ids, primitive regions and geometric rules.

mod reply;
mod region;

pub use region::{Along, GeometricRule, GroundedPrior, Region};
pub use reply::{FIELDS, ParsedReply, PriorText, is_none_value, parse_reply};
