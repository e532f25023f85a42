//! Point clouds from bytes: `.npy` arrays, PCD files ([`super::pcd`]) and PLY vertices.
//!
//! Every reader returns a [`PointsRead`]: the finite points, and how many points had a NaN or
//! infinite coordinate (depth cameras mark missing pixels that way) and were dropped — a count
//! for a warning, not an error. A coordinate beyond the `f32` range counts as infinite. What a
//! file holds besides `x y z` (colours, normals, intensity) is ignored, and [`PointsRead::notes`]
//! says so.
//!
//! `.npy` ([`read_points_npy`]): little- or big-endian `float16/32/64`, C or Fortran order, of
//! shape `(N, C)` with `3 ≤ C ≤ 9` (x, y, z first: `N × 3`, `N × 6` with colours or normals, …),
//! `(H, W, C)` (an organised cloud, e.g. a depth image back-projected) or `(3,)` (one point).

use super::ndarray::{NumDtype, NumKind};
use super::npy::{parse_raw_preamble, shape_str};
use crate::error::{Error, Result};
use crate::math::Vec3;

/// The point-cloud file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointFormat {
    /// numpy `.npy`.
    Npy,
    /// PCL's `.pcd`.
    Pcd,
    /// `.ply` (its vertices).
    Ply,
}

impl PointFormat {
    /// The format of a file name by its extension (any case); `None` for others.
    ///
    /// ```
    /// use gtpfa::io::points::PointFormat;
    /// assert_eq!(PointFormat::from_name("scene.PCD"), Some(PointFormat::Pcd));
    /// assert_eq!(PointFormat::from_name("scene.obj"), None);
    /// ```
    pub fn from_name(name: &str) -> Option<Self> {
        let lower = name.to_ascii_lowercase();
        if lower.ends_with(".npy") {
            Some(Self::Npy)
        } else if lower.ends_with(".pcd") {
            Some(Self::Pcd)
        } else if lower.ends_with(".ply") {
            Some(Self::Ply)
        } else {
            None
        }
    }
}

/// A point cloud as read from a file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointsRead {
    /// The finite points, in file order.
    pub points: Vec<Vec3>,
    /// Points in the file, finite or not.
    pub total: usize,
    /// Points dropped for a NaN or infinite coordinate.
    pub dropped: usize,
    /// The index (row) of the first dropped point.
    pub first_dropped: Option<usize>,
    /// Remarks for people: columns or fields that were ignored.
    pub notes: Vec<String>,
}

impl PointsRead {
    /// An empty cloud expecting `capacity` points.
    pub(crate) fn with_capacity(capacity: usize) -> Self {
        Self { points: Vec::with_capacity(capacity), ..Self::default() }
    }

    /// Adds the point of row `total`, or counts it as dropped.
    #[inline]
    pub(crate) fn push(&mut self, x: f64, y: f64, z: f64) {
        let p = Vec3::new(x as f32, y as f32, z as f32);
        if p.is_finite() {
            self.points.push(p);
        } else {
            self.dropped += 1;
            self.first_dropped.get_or_insert(self.total);
        }
        self.total += 1;
    }

    /// A one-line warning about dropped points, `None` when none were dropped.
    ///
    /// ```
    /// let mut r = gtpfa::io::points::read_points_npy(&gtpfa::io::points::write_points_npy(&[
    ///     [0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0],
    /// ])).unwrap();
    /// assert_eq!(r.points.len(), 1);
    /// assert!(r.dropped_warning().unwrap().contains("1 of 2 points"));
    /// ```
    pub fn dropped_warning(&self) -> Option<String> {
        (self.dropped > 0).then(|| {
            format!(
                "{} of {} points have a NaN or infinite coordinate (the first at row {}) and were dropped",
                self.dropped,
                self.total,
                self.first_dropped.unwrap_or(0)
            )
        })
    }
}

/// Reads a point cloud in `format`; for PLY, the vertices of [`super::ply::read`] (a mesh's
/// vertices too, with a note).
pub fn read_points(bytes: &[u8], format: PointFormat) -> Result<PointsRead> {
    match format {
        PointFormat::Npy => read_points_npy(bytes),
        PointFormat::Pcd => super::pcd::read_pcd(bytes),
        PointFormat::Ply => {
            let ply = super::ply::read(bytes)?;
            let mut out = PointsRead::with_capacity(ply.vertices.len());
            for v in &ply.vertices {
                out.push(f64::from(v.x), f64::from(v.y), f64::from(v.z));
            }
            if !ply.faces.is_empty() {
                out.notes.push(format!(
                    "the PLY file is a mesh ({} triangles); its {} vertices are used as the points",
                    ply.faces.len(),
                    ply.vertices.len()
                ));
            }
            Ok(out)
        }
    }
}

/// Reads points from `.npy` bytes (see the [module docs](self) for the shapes and dtypes).
///
/// ```
/// use gtpfa::io::points::{read_points_npy, write_points_npy};
/// let bytes = write_points_npy(&[[0.0, 0.1, 0.2], [1.0, 1.1, 1.2]]);
/// let r = read_points_npy(&bytes).unwrap();
/// assert_eq!(r.points.len(), 2);
/// assert_eq!(r.points[1].z, 1.2);
/// ```
pub fn read_points_npy(bytes: &[u8]) -> Result<PointsRead> {
    const FORMAT: &str = "npy";
    let (h, start) = parse_raw_preamble(bytes)?;
    let data = bytes.get(start..).unwrap_or_default();
    let dtype = NumDtype::parse(&h.descr, true).filter(|d| d.kind == NumKind::Float).ok_or_else(|| {
        Error::parse(
            FORMAT,
            format!("dtype '{}' is not supported for points; save them as float32 or float64", h.descr),
        )
    })?;
    let too_large = || Error::parse(FORMAT, format!("shape {} is too large", shape_str(&h.shape)));
    let dims: Vec<usize> =
        h.shape.iter().map(|&d| usize::try_from(d).map_err(|_| too_large())).collect::<Result<_>>()?;
    let (rows, cols) = match dims.as_slice() {
        [3] => (1, 3),
        [n, c] | [n, _, c] if (3..=9).contains(c) => {
            let rows = if dims.len() == 3 { n.checked_mul(dims[1]).ok_or_else(too_large)? } else { *n };
            (rows, *c)
        }
        [_, 17] => {
            return Err(Error::parse(
                FORMAT,
                "shape (N, 17) is a GraspNet grasp array; --points wants the scene's points, N × 3 (x, y, z)",
            ));
        }
        [_, c] | [_, _, c] => {
            return Err(Error::parse(
                FORMAT,
                format!(
                    "shape {} has {c} columns; points need 3 (x, y, z), or 4 to 9 with x, y, z first",
                    shape_str(&h.shape)
                ),
            ));
        }
        _ => {
            return Err(Error::parse(
                FORMAT,
                format!("shape {} is not a point array; expected (N, 3)", shape_str(&h.shape)),
            ));
        }
    };
    let needed = rows.checked_mul(cols).and_then(|v| v.checked_mul(dtype.size)).ok_or_else(too_large)?;
    if data.len() != needed {
        let what = if data.len() < needed { "truncated data" } else { "unexpected trailing bytes" };
        return Err(Error::parse(
            FORMAT,
            format!(
                "{what}: shape {} of '{}' needs {needed} bytes after the header, found {}",
                shape_str(&h.shape),
                h.descr,
                data.len()
            ),
        ));
    }
    let size = dtype.size;
    let at = |row: usize, col: usize| -> f64 {
        let k = if h.fortran_order { col * rows + row } else { row * cols + col };
        dtype.value(&data[k * size..k * size + size])
    };
    let mut out = PointsRead::with_capacity(rows);
    for r in 0..rows {
        out.push(at(r, 0), at(r, 1), at(r, 2));
    }
    if cols > 3 {
        out.notes.push(format!(
            "{cols} columns per point: x, y, z are the first 3; the other {} (colours, normals, …) are ignored",
            cols - 3
        ));
    }
    Ok(out)
}

/// Writes points as an `(N, 3)` little-endian float32 `.npy` (format 1.0, C order).
pub fn write_points_npy(points: &[[f32; 3]]) -> Vec<u8> {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 3), }}", points.len());
    let unpadded = 10 + dict.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let header_len = dict.len() + padding + 1;
    let mut out = Vec::with_capacity(unpadded + padding + points.len() * 12);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&u16::try_from(header_len).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padding));
    out.push(b'\n');
    for p in points {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An npy file written byte by byte: magic, version 1.0, header length, the header padded
    /// with spaces and a newline to a multiple of 64 bytes, then the data.
    fn npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let order = if fortran { "True" } else { "False" };
        let dict = format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}");
        let total = (10 + dict.len() + 1).div_ceil(64) * 64;
        let header_len = total - 10;
        let mut out = vec![0x93, b'N', b'U', b'M', b'P', b'Y', 1, 0];
        out.push((header_len & 0xff) as u8);
        out.push((header_len >> 8) as u8);
        out.extend_from_slice(dict.as_bytes());
        out.resize(total - 1, b' ');
        out.push(b'\n');
        out.extend_from_slice(data);
        out
    }

    fn f64s(v: &[f64]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn float64_with_colours_keeps_xyz_and_drops_nan() {
        let data =
            f64s(&[0.5, 0.25, 1.0, 255.0, 0.0, 0.0, f64::NAN, 0.0, 0.0, 1.0, 1.0, 1.0, -1.0, 2.0, 3.0, 0.0, 0.0, 0.0]);
        let r = read_points_npy(&npy("<f8", false, "(3, 6)", &data)).unwrap();
        assert_eq!(r.points, vec![Vec3::new(0.5, 0.25, 1.0), Vec3::new(-1.0, 2.0, 3.0)]);
        assert_eq!((r.total, r.dropped, r.first_dropped), (3, 1, Some(1)));
        assert!(r.notes[0].contains("6 columns"), "{:?}", r.notes);
    }

    #[test]
    fn fortran_big_endian_and_organised_clouds() {
        // (2, 3) Fortran order: x0 x1 y0 y1 z0 z1, big-endian float32.
        let data: Vec<u8> = [1.0_f32, 4.0, 2.0, 5.0, 3.0, 6.0].iter().flat_map(|v| v.to_be_bytes()).collect();
        let r = read_points_npy(&npy(">f4", true, "(2, 3)", &data)).unwrap();
        assert_eq!(r.points, vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)]);
        // (1, 2, 3): an organised 1 × 2 cloud.
        let data: Vec<u8> = [1.0_f32, 2.0, 3.0, 4.0, 5.0, 6.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(read_points_npy(&npy("<f4", false, "(1, 2, 3)", &data)).unwrap().points.len(), 2);
    }

    #[test]
    fn bad_arrays_say_what_is_wrong() {
        let msg = |b: Vec<u8>| read_points_npy(&b).unwrap_err().to_string();
        let data = f64s(&[0.0; 6]);
        assert!(msg(npy("<f8", false, "(3, 2)", &data)).contains("2 columns"));
        assert!(msg(npy("<f8", false, "(1, 17)", &f64s(&[0.0; 17]))).contains("GraspNet grasp array"));
        assert!(msg(npy("<f8", false, "(3, 3)", &data)).contains("truncated"));
        assert!(msg(npy("<i4", false, "(2, 3)", &[0; 24])).contains("float32 or float64"));
        assert!(msg(npy("<f8", false, "(2, 3)", &f64s(&[0.0; 7]))).contains("trailing"));
        let good = npy("<f8", false, "(2, 3)", &data);
        assert!(msg(good[..good.len() - 1].to_vec()).contains("truncated"));
        assert!(msg(b"\x93NUMPY\x01".to_vec()).contains("truncated"));
    }

    #[test]
    fn writer_round_trips() {
        let pts = [[0.1, -0.2, 0.3], [1.0, 2.0, 3.0]];
        let r = read_points_npy(&write_points_npy(&pts)).unwrap();
        assert_eq!(r.points.iter().map(|p| p.to_array()).collect::<Vec<_>>(), pts.to_vec());
    }
}
