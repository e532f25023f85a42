//! The part palette: one named colour per object part.
//!
//! The Set-of-Mark image ([`crate::som`]) paints part `k` in [`part_colour`]`(k)`, and the prompt
//! ([`crate::prior::build_prompt`]) tells the VLM that colour by name, so both take it from here.
//! Parts beyond the eighth reuse the palette from the start.
//!
//! ```
//! use gtpfa::palette::{PALETTE, part_colour};
//! assert_eq!(part_colour(0), ("blue", [60, 110, 200]));
//! assert_eq!(part_colour(PALETTE.len() + 1), part_colour(1));
//! // The names are distinct, so the prompt can tell every part apart by colour.
//! let mut names: Vec<&str> = PALETTE.iter().map(|(name, _)| *name).collect();
//! names.dedup();
//! assert_eq!(names.len(), PALETTE.len());
//! ```

/// Part colours, in part order (part `k` gets entry `k % 8`), with the names the prompt uses.
/// None is yellow, red, white or black: those are kept for candidates, marks and labels.
pub const PALETTE: [(&str, [u8; 3]); 8] = [
    ("blue", [60, 110, 200]),
    ("orange", [235, 130, 40]),
    ("green", [60, 165, 85]),
    ("purple", [140, 90, 190]),
    ("teal", [40, 165, 165]),
    ("pink", [220, 100, 160]),
    ("brown", [150, 100, 60]),
    ("grey", [125, 125, 125]),
];

/// The colour name and RGB of part `k`.
pub fn part_colour(k: usize) -> (&'static str, [u8; 3]) {
    PALETTE[k % PALETTE.len()]
}
