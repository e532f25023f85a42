//! Candidate I/O: GraspNet `.npy` and JSON.
//!
//! - [`npy`]: GraspNet `GraspGroup` arrays (`N × 17`, float32/float64) —
//!   [`read_graspnet_npy`], [`write_graspnet_npy`];
//! - [`ply`]: PLY meshes and point clouds (ASCII and binary) — [`ply::read`];
//! - [`json`]: the versioned `gtpfa.grasps` JSON document (or a bare array of grasps) —
//!   [`read_grasps_json`], [`write_grasps_json`].
//! - [`contact_graspnet`]: Contact-GraspNet's `.npz` predictions as candidates, read through
//!   [`npz`] (zip of `.npy` members), [`pickle`] (numpy's pickled object arrays, read without
//!   executing anything) and [`ndarray`] (numeric arrays of any dtype);
//! - [`points`]: point clouds (`.npy`, [`pcd`], PLY vertices), NaN points dropped and counted.
//!
//! Both readers validate every grasp and name the row and field of the first bad one; neither
//! panics on malformed input. Bytes and strings in, bytes and strings out: the core never touches
//! files.
//!
//! ```
//! use gtpfa::io::{read_graspnet_npy, write_graspnet_npy, read_grasps_json, write_grasps_json, GraspFrame};
//! use gtpfa::grasp::Grasp;
//! use gtpfa::math::{Pose, Vec3};
//! let grasps = vec![Grasp::new(Pose::from_translation(Vec3::new(0.0, 0.0, 0.1)), 0.06)];
//! // GraspNet npy → JSON.
//! let from_npy = read_graspnet_npy(&write_graspnet_npy(&grasps)).unwrap();
//! let text = write_grasps_json(&from_npy, GraspFrame::Object);
//! assert_eq!(read_grasps_json(&text).unwrap().grasps.len(), 1);
//! ```

pub mod contact_graspnet;
pub mod json;
pub mod jsonl;
pub mod ndarray;
pub mod npy;
pub mod npz;
pub mod pcd;
pub mod pickle;
pub mod ply;
pub mod points;

pub use json::{GRASPS_FORMAT, GRASPS_VERSION, GraspFrame, GraspList, read_grasps_json, write_grasps_json};
pub use npy::{GRASPNET_COLUMN_FIELDS, GRASPNET_COLUMNS, read_graspnet_npy, write_graspnet_npy};

/// The UTF-8 byte order mark some editors (Notepad, Excel exports) put before text.
pub const UTF8_BOM: &str = "\u{feff}";

/// `text` without a leading UTF-8 byte order mark. Every text parser of the core calls it, so a
/// file saved "with BOM" reads like the same file without.
///
/// ```
/// assert_eq!(gtpfa::io::strip_bom("\u{feff}name = 1"), "name = 1");
/// assert_eq!(gtpfa::io::strip_bom("name = 1"), "name = 1");
/// ```
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix(UTF8_BOM).unwrap_or(text)
}

/// [`strip_bom`] for bytes.
pub fn strip_bom_bytes(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(UTF8_BOM.as_bytes()).unwrap_or(bytes)
}
