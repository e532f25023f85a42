//! Contact-GraspNet's predictions (`.npz`) as grasp candidates.
//!
//! Contact-GraspNet's `inference.py` saves its output with
//! `np.savez(path, pred_grasps_cam=…, scores=…, contact_pts=…)`, each a Python dict keyed by
//! segment id (`-1` for the whole scene, else the segmentation map's ids, numpy integers) of
//! arrays: `pred_grasps_cam[k]` `K × 4 × 4` poses in the camera frame (OpenCV axes),
//! `scores[k]` `K`, `contact_pts[k]` `K × 3` (squeezed to `3` when `K = 1`). numpy stores each dict
//! as a pickled object array; [`read_contact_graspnet_npz`] reads those pickles with
//! [`super::pickle`] (nothing is executed). It also reads the same data saved as plain arrays
//! (`pred_grasps_cam` `K × 4 × 4`, `scores` `K`, optional `contact_pts` `K × 3`,
//! `gripper_openings` `K`, `segment_ids` `K`), e.g. after
//! `np.savez(out, **{k: np.concatenate(list(d[k].item().values())) for k in d})`.
//!
//! Each pose is converted with [`Grasp::from_contact_graspnet`] (object id = segment id). The
//! opening width comes, in this order of preference, from
//!
//! 1. `gripper_openings` when the file has it (what `predict_scene_grasps` returns, not saved by
//!    `inference.py`);
//! 2. the contact point: Contact-GraspNet places the hand so that the centre between the pads is
//!    `contact + w/2·x` (`build_6d_grasp`), so `w = 2·(centre − contact)·x`, and opens the
//!    gripper to `min(w + 0.005, 0.08)` (`extra_opening` and the Panda's `gripper_width` in its
//!    `config.yaml`) — the same rule gives the same width;
//! 3. 0.08 m, the Panda's full opening, as its visualisation draws grasps without openings.

use super::npz::{NpyValue, Npz};
use super::pickle::Value;
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;

const FORMAT: &str = "Contact-GraspNet npz";

/// Contact-GraspNet's `TEST.extra_opening`, metres.
pub const EXTRA_OPENING: f64 = 0.005;

/// The Panda's largest opening, Contact-GraspNet's `DATA.gripper_width`, metres.
pub const MAX_OPENING: f64 = 0.08;

/// Where the widths of the grasps came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WidthSource {
    /// The file's `gripper_openings`.
    GripperOpenings,
    /// Derived from `contact_pts` (see the [module docs](self)).
    ContactPoints,
    /// The Panda's full opening, 0.08 m (the file has neither).
    FullOpening,
}

/// The candidates read from a Contact-GraspNet `.npz`.
#[derive(Clone, Debug)]
pub struct ContactGraspnetGrasps {
    /// The grasps in our frame, segment by segment in file order.
    pub grasps: Vec<Grasp>,
    /// `(segment id, number of grasps)` per segment, in file order.
    pub segments: Vec<(i64, usize)>,
    /// Where the widths came from.
    pub width_source: WidthSource,
}

fn perr(msg: impl std::fmt::Display) -> Error {
    Error::parse(FORMAT, msg)
}

/// One per-segment array: (segment id, array).
type Keyed = Vec<(i64, super::ndarray::NdArray)>;

fn key_id(key: &Value, name: &str) -> Result<i64> {
    match key {
        Value::Int(v) => Ok(*v),
        Value::Float(v) if v.fract() == 0.0 && v.abs() < 2f64.powi(53) => Ok(*v as i64),
        Value::Bool(b) => Ok(i64::from(*b)),
        other => Err(perr(format!("`{name}` has a {} key; segment ids are integers", other.type_name()))),
    }
}

/// The arrays of member `name`, keyed by segment id; `None` when absent.
fn keyed(npz: &Npz<'_>, name: &str) -> Result<Option<(Keyed, bool)>> {
    let Some(v) = npz.array(name) else { return Ok(None) };
    match v? {
        NpyValue::Numeric(a) => Ok(Some((vec![(-1, a)], false))),
        NpyValue::Objects(_, items) => {
            let [item] = items.as_slice() else {
                return Err(perr(format!("`{name}` is an object array of {} items; expected one dict", items.len())));
            };
            match item {
                Value::Dict(pairs) => {
                    let mut out = Vec::with_capacity(pairs.len());
                    for (k, v) in pairs {
                        let id = key_id(k, name)?;
                        match v {
                            Value::Array(a) => out.push((id, a.clone())),
                            other => {
                                return Err(perr(format!(
                                    "`{name}[{id}]` is a {}; expected a numeric array",
                                    other.type_name()
                                )));
                            }
                        }
                    }
                    Ok(Some((out, true)))
                }
                Value::Array(a) => Ok(Some((vec![(-1, a.clone())], false))),
                other => Err(perr(format!("`{name}` holds a {}; expected a dict of arrays", other.type_name()))),
            }
        }
    }
}

/// Finds the array of segment `id` in `list`, checking it holds `k` rows of `per_row` values
/// (a `k = 1` array may have been squeezed).
fn rows_for<'a>(list: &'a Keyed, id: i64, name: &str, k: usize, per_row: usize) -> Result<&'a [f64]> {
    let a = list
        .iter()
        .find(|(i, _)| *i == id)
        .map(|(_, a)| a)
        .ok_or_else(|| perr(format!("`{name}` has no entry for segment {id}, which `pred_grasps_cam` has")))?;
    if a.len() != k * per_row {
        return Err(perr(format!(
            "`{name}[{id}]` has shape {}; expected {k} rows of {per_row} for its {k} grasps",
            a.shape_text()
        )));
    }
    Ok(&a.data)
}

/// Reads Contact-GraspNet predictions from `.npz` bytes (see the [module docs](self)).
///
/// Errors name the member, the segment and, for a bad pose, the row (the grasp's index in the
/// output) and the field `pred_grasps_cam`.
pub fn read_contact_graspnet_npz(bytes: &[u8]) -> Result<ContactGraspnetGrasps> {
    let npz = Npz::parse(bytes)?;
    let (poses, dict) = keyed(&npz, "pred_grasps_cam")?.ok_or_else(|| {
        perr(format!(
            "no `pred_grasps_cam` array (the archive has: {}); Contact-GraspNet's inference.py saves \
             pred_grasps_cam, scores and contact_pts",
            npz.names().join(", ")
        ))
    })?;
    let scores = keyed(&npz, "scores")?;
    let contacts = keyed(&npz, "contact_pts")?;
    let openings = keyed(&npz, "gripper_openings")?;
    // Plain arrays may come with one segment id per grasp.
    let flat_ids = if dict {
        None
    } else {
        match npz.array("segment_ids") {
            None => None,
            Some(v) => match v? {
                NpyValue::Numeric(a) => Some(a.data),
                NpyValue::Objects(..) => return Err(perr("`segment_ids` must be a numeric array")),
            },
        }
    };
    let width_source = if openings.is_some() {
        WidthSource::GripperOpenings
    } else if contacts.is_some() {
        WidthSource::ContactPoints
    } else {
        WidthSource::FullOpening
    };
    let mut grasps = Vec::new();
    let mut segments = Vec::with_capacity(poses.len());
    for (id, a) in &poses {
        let ok_shape = matches!(a.shape.as_slice(), [_, 4, 4] | [4, 4]);
        if !ok_shape {
            return Err(perr(format!("`pred_grasps_cam[{id}]` has shape {}; expected (K, 4, 4)", a.shape_text())));
        }
        let k = a.len() / 16;
        let score = match &scores {
            Some((s, _)) => Some(rows_for(s, *id, "scores", k, 1)?),
            None => None,
        };
        let contact = match &contacts {
            Some((c, _)) => Some(rows_for(c, *id, "contact_pts", k, 3)?),
            None => None,
        };
        let opening = match &openings {
            Some((o, _)) => Some(rows_for(o, *id, "gripper_openings", k, 1)?),
            None => None,
        };
        if let Some(ids) = &flat_ids
            && ids.len() != k
        {
            return Err(perr(format!("`segment_ids` has {} values for {k} grasps", ids.len())));
        }
        for i in 0..k {
            let row = grasps.len();
            let m = &a.data[16 * i..16 * i + 16];
            let pose = [
                [m[0], m[1], m[2], m[3]],
                [m[4], m[5], m[6], m[7]],
                [m[8], m[9], m[10], m[11]],
                [m[12], m[13], m[14], m[15]],
            ];
            let width = match (opening, contact) {
                (Some(o), _) => o[i],
                (None, Some(c)) => {
                    // centre − contact along the closing (x) column, twice: the predicted width.
                    let b = f64::from(crate::grasp::CONTACT_GRASPNET_BASELINE);
                    let centre = [m[3] + b * m[2], m[7] + b * m[6], m[11] + b * m[10]];
                    let off = [centre[0] - c[3 * i], centre[1] - c[3 * i + 1], centre[2] - c[3 * i + 2]];
                    let w = 2.0 * (off[0] * m[0] + off[1] * m[4] + off[2] * m[8]);
                    if !w.is_finite() {
                        return Err(Error::invalid(Location::field(row, "contact_pts"), "contact point is not finite"));
                    }
                    (w.max(0.0) + EXTRA_OPENING).min(MAX_OPENING)
                }
                (None, None) => MAX_OPENING,
            };
            let score = score.map_or(0.0, |s| s[i]);
            let object_id = match &flat_ids {
                Some(ids) => ids[i],
                None => *id as f64,
            };
            if object_id.fract() != 0.0 || object_id.abs() > f64::from(i32::MAX) {
                return Err(Error::invalid(
                    Location::field(row, "segment_ids"),
                    format!("segment id {object_id} is not a 32-bit integer"),
                ));
            }
            let g = Grasp::from_contact_graspnet(&pose, width as f32, score as f32, object_id as i32, row).map_err(
                |e| match e {
                    Error::Invalid { location, message } => {
                        Error::invalid(location, format!("segment {id}, grasp {i}: {message}"))
                    }
                    other => other,
                },
            )?;
            grasps.push(g);
        }
        segments.push((*id, k));
    }
    Ok(ContactGraspnetGrasps { grasps, segments, width_source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    const PREDICTIONS: &[u8] = include_bytes!("../../tests/data/cgn_predictions.npz");
    const COMPRESSED: &[u8] = include_bytes!("../../tests/data/cgn_scene_compressed.npz");
    const FLAT: &[u8] = include_bytes!("../../tests/data/cgn_flat.npz");

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-5
    }

    /// The pad-line centres, approach and closing axes the fixtures were built around
    /// (`core/tests/data/make_cgn_fixtures.py`), and the widths Contact-GraspNet would open to.
    fn check_fixture_grasps(g: &[Grasp], widths: &[f32], ids: &[i32]) {
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let expected = [
            (Vec3::new(0.1, 0.2, 0.3966), -Vec3::Z, Vec3::X),
            (Vec3::new(-0.0966, 0.0, 0.1), Vec3::X, Vec3::Y),
            (Vec3::new(0.0, 0.0, 0.2966), -Vec3::Z, Vec3::new(s, s, 0.0)),
        ];
        assert_eq!(g.len(), widths.len());
        for (i, grasp) in g.iter().enumerate() {
            let (centre, approach, closing) = expected[i];
            assert!(close(grasp.centre(), centre), "grasp {i}: centre {}", grasp.centre());
            assert!(close(grasp.approach(), approach), "grasp {i}: approach {}", grasp.approach());
            assert!(close(grasp.closing_axis(), closing), "grasp {i}: closing {}", grasp.closing_axis());
            assert!((grasp.width - widths[i]).abs() < 1e-6, "grasp {i}: width {}", grasp.width);
            assert_eq!(grasp.object_id, ids[i]);
            // The finger tips end where Contact-GraspNet's tip control points are: 0.112204 m
            // along the approach from the hand's base, which is 0.1034 m behind the centre.
            let base = centre - approach * 0.1034;
            let tips = grasp.centre() + grasp.approach() * grasp.depth;
            assert!(close(tips, base + approach * 0.112_204), "grasp {i}: tips {tips}");
        }
    }

    #[test]
    fn reads_inference_py_output_with_numpy_integer_segment_ids() {
        let r = read_contact_graspnet_npz(PREDICTIONS).unwrap();
        assert_eq!(r.segments, vec![(1, 2), (4, 1)]);
        assert_eq!(r.width_source, WidthSource::ContactPoints);
        // Widths from the contacts: min(w + 0.005, 0.08) for w = 0.03, 0.1, 0.05.
        check_fixture_grasps(&r.grasps, &[0.035, 0.08, 0.055], &[1, 1, 4]);
        let scores: Vec<f32> = r.grasps.iter().map(|g| g.score).collect();
        assert_eq!(scores, vec![0.9, 0.4, 0.7]);
    }

    #[test]
    fn reads_compressed_whole_scene_with_openings_and_plain_arrays() {
        let r = read_contact_graspnet_npz(COMPRESSED).unwrap();
        assert_eq!(r.segments, vec![(-1, 2)]);
        assert_eq!(r.width_source, WidthSource::GripperOpenings);
        check_fixture_grasps(&r.grasps, &[0.045, 0.06], &[-1, -1]);
        let r = read_contact_graspnet_npz(FLAT).unwrap();
        check_fixture_grasps(&r.grasps, &[0.035, 0.08, 0.055], &[1, 1, 4]);
    }

    #[test]
    fn numpy_1_pickles_read_too() {
        // numpy 1 names its module `numpy.core.multiarray`: rewrite the (length-prefixed) name
        // in the pickle of a member and read it directly.
        let npz = Npz::parse(PREDICTIONS).unwrap();
        let raw = npz.member_bytes("scores").unwrap().unwrap().into_owned();
        let (new, old) = (b"\x8c\x15numpy.core.multiarray".as_slice(), b"\x8c\x16numpy._core.multiarray".as_slice());
        let at = raw.windows(old.len()).position(|w| w == old).unwrap();
        let patched = [&raw[..at], new, &raw[at + old.len()..]].concat();
        let NpyValue::Objects(shape, items) = super::super::npz::read_npy_value(&patched).unwrap() else {
            panic!("not an object array")
        };
        assert!(shape.is_empty());
        let Value::Dict(d) = &items[0] else { panic!("not a dict") };
        assert_eq!(d[0].0, Value::Int(1));
    }

    #[test]
    fn damaged_archives_and_poses_are_errors() {
        let mut bad = PREDICTIONS.to_vec();
        // Flip a byte inside the first member's data: the CRC catches it.
        bad[200] ^= 0x55;
        let e = read_contact_graspnet_npz(&bad).unwrap_err().to_string();
        assert!(e.contains("CRC") || e.contains("pickle"), "{e}");
        assert!(read_contact_graspnet_npz(&PREDICTIONS[..PREDICTIONS.len() - 30]).is_err());
        assert!(read_contact_graspnet_npz(b"PK not really").is_err());
        // A reflection is not a gripper pose.
        let flip = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        let e = Grasp::from_contact_graspnet(&flip, 0.04, 0.0, -1, 7).unwrap_err().to_string();
        assert!(e.contains("row 7") && e.contains("pred_grasps_cam") && e.contains("reflection"), "{e}");
    }

    #[test]
    fn conversion_of_a_hand_made_pose() {
        // Hand base at (0.3, −0.1, 0.6), approach along world +y, closing along world −z:
        // x_c = (0, 0, −1), z_c = (0, 1, 0), y_c = z_c × x_c = (−1, 0, 0).
        let pose = [[0.0, -1.0, 0.0, 0.3], [0.0, 0.0, 1.0, -0.1], [-1.0, 0.0, 0.0, 0.6], [0.0, 0.0, 0.0, 1.0]];
        let g = Grasp::from_contact_graspnet(&pose, 0.05, 0.5, 2, 0).unwrap();
        // Centre 0.1034 m along +y from the base; our binormal = −y_c = (1, 0, 0).
        assert!(close(g.centre(), Vec3::new(0.3, 0.0034, 0.6)), "{}", g.centre());
        assert!(close(g.approach(), Vec3::Y));
        assert!(close(g.closing_axis(), -Vec3::Z));
        assert!(close(g.binormal(), Vec3::X));
        // The fingers at ±w/2 along the closing axis: Contact-GraspNet's x = ±0.025.
        let finger = g.centre() + g.closing_axis() * 0.025;
        assert!(close(finger, Vec3::new(0.3, 0.0034, 0.575)));
        assert!((g.depth - 0.008_804).abs() < 1e-6);
    }
}
