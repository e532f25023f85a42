//! A compact uniform grid over a point cloud: points sorted by cell key, found by binary search.

use parry3d::glamx::DVec3;

use super::frame::{GraspFrame, LocalBox};
use crate::error::{Error, Location, Result};
use crate::math::Vec3;

/// Default grid cell size, metres: about the size of a finger, which keeps both the number of
/// columns visited per grasp and the number of points tested per column small.
pub const DEFAULT_CELL_SIZE: f64 = 0.01;

/// Largest number of cells along one axis (keeps the linear cell key inside `u64`).
const MAX_CELLS_PER_AXIS: f64 = (1u64 << 21) as f64;

/// Largest `(x, y)` column table kept (entries); beyond it columns are found by binary search.
const MAX_COLUMN_TABLE: u64 = 1 << 22;

/// A uniform grid over a point cloud, stored compactly: the points sorted by the linear key of
/// their cell (`(ix·ny + iy)·nz + iz`) next to the sorted keys, plus the start of each `(ix, iy)`
/// column (CSR offsets) when the column table is small (at most 2²² columns or 2 per point).
///
/// A query walks the `(ix, iy)` columns under the world bounding box of an oriented box, narrows
/// each column to the `z` cells that can meet the box, and finds that run of points with a binary
/// search within the column (or within all keys when there is no column table); memory is
/// `O(points)` whatever the extent of the cloud. Points are kept in
/// `f64`, exactly as given (an `f32` input widens without rounding).
///
/// ```
/// use gtpfa::math::Vec3;
/// use gtpfa::pointcloud::PointCloudIndex;
/// let index = PointCloudIndex::new(&[Vec3::ZERO, Vec3::new(0.1, 0.0, 0.0)], 0.01).unwrap();
/// assert_eq!(index.len(), 2);
/// assert!(PointCloudIndex::new(&[Vec3::new(f32::NAN, 0.0, 0.0)], 0.01).is_err());
/// ```
#[derive(Clone, Debug)]
pub struct PointCloudIndex {
    cell: f64,
    origin: DVec3,
    dims: [u64; 3],
    keys: Vec<u64>,
    points: Vec<DVec3>,
    original: Vec<u32>,
    /// `columns[ix·ny + iy]..columns[ix·ny + iy + 1]`: the points of column `(ix, iy)`.
    columns: Option<Vec<u32>>,
}

impl PointCloudIndex {
    /// Indexes `points` with cubic cells of `cell_size` metres.
    ///
    /// Errors name the first point with a NaN or infinite coordinate, or say why the cell size
    /// is unusable (not positive, or so small that the grid would need more than 2²¹ cells along
    /// an axis).
    pub fn new(points: &[Vec3], cell_size: f64) -> Result<Self> {
        let wide = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if p.is_finite() {
                    Ok(DVec3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)))
                } else {
                    Err(Error::invalid(
                        Location::field(i, "point"),
                        format!("point {p} has a NaN or infinite coordinate"),
                    ))
                }
            })
            .collect::<Result<Vec<_>>>()?;
        Self::from_f64(wide, cell_size)
    }

    /// Indexes points given in `f64` (for example the output of
    /// [`voxel_downsample`](super::voxel_downsample)).
    pub fn from_f64(points: Vec<DVec3>, cell_size: f64) -> Result<Self> {
        if !(cell_size.is_finite() && cell_size > 0.0) {
            return Err(Error::invalid(
                Location { row: None, field: Some("cell_size".into()) },
                format!("cell size must be a positive length, got {cell_size}"),
            ));
        }
        if u32::try_from(points.len()).is_err() {
            return Err(Error::invalid(
                Location::default(),
                format!("{} points is more than an index holds (2³² − 1)", points.len()),
            ));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(
                Location::field(i, "point"),
                format!("point {} has a NaN or infinite coordinate", points[i]),
            ));
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &points {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if points.is_empty() {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        let extent = (hi - lo) / cell_size;
        let mut dims = [0u64; 3];
        for (axis, e) in extent.to_array().into_iter().enumerate() {
            let n = e.floor() + 1.0;
            if n > MAX_CELLS_PER_AXIS {
                return Err(Error::invalid(
                    Location { row: None, field: Some("cell_size".into()) },
                    format!(
                        "cell size {cell_size} m is too small for the cloud's extent of {} m along {}",
                        (hi - lo)[axis],
                        ["x", "y", "z"][axis]
                    ),
                ));
            }
            dims[axis] = n as u64;
        }
        let mut index = Self {
            cell: cell_size,
            origin: lo,
            dims,
            keys: Vec::new(),
            points: Vec::new(),
            original: Vec::new(),
            columns: None,
        };
        let mut order: Vec<(u64, u32)> = points.iter().enumerate().map(|(i, p)| (index.key_of(*p), i as u32)).collect();
        order.sort_unstable();
        index.keys = order.iter().map(|&(k, _)| k).collect();
        index.points = order.iter().map(|&(_, i)| points[i as usize]).collect();
        index.original = order.into_iter().map(|(_, i)| i).collect();
        let n_columns = dims[0].saturating_mul(dims[1]);
        if n_columns <= MAX_COLUMN_TABLE.max(2 * points.len() as u64) {
            let mut starts = Vec::with_capacity(n_columns as usize + 1);
            let mut at = 0usize;
            for column in 0..n_columns {
                starts.push(at as u32);
                while at < index.keys.len() && index.keys[at] / dims[2] == column {
                    at += 1;
                }
            }
            starts.push(at as u32);
            index.columns = Some(starts);
        }
        Ok(index)
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the index holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The cell size, metres.
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    /// The points in the index's (cell) order.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// For each point of [`points`](Self::points), its index in the input.
    pub fn original_indices(&self) -> &[u32] {
        &self.original
    }

    fn cell_coord(&self, v: f64, axis: usize) -> f64 {
        ((v - self.origin[axis]) / self.cell).floor()
    }

    fn key_of(&self, p: DVec3) -> u64 {
        let c = |axis: usize| -> u64 {
            let f = self.cell_coord(p[axis], axis);
            f.clamp(0.0, (self.dims[axis] - 1) as f64) as u64
        };
        self.key(c(0), c(1), c(2))
    }

    #[inline]
    fn key(&self, ix: u64, iy: u64, iz: u64) -> u64 {
        (ix * self.dims[1] + iy) * self.dims[2] + iz
    }

    /// Cell range `[lo, hi]` along `axis` covering coordinates `[a, b]`, or `None` when it misses
    /// the grid.
    fn cell_range(&self, a: f64, b: f64, axis: usize) -> Option<(u64, u64)> {
        let max = (self.dims[axis] - 1) as f64;
        let (fa, fb) = (self.cell_coord(a, axis), self.cell_coord(b, axis));
        if !(fa <= max && fb >= 0.0) {
            return None;
        }
        Some((fa.max(0.0) as u64, fb.min(max) as u64))
    }

    /// Calls `visit` with every indexed point that may lie in the box `local` of the grasp frame
    /// `frame` (a superset: the caller classifies exactly). Deterministic order.
    pub(crate) fn for_each_candidate(&self, frame: &GraspFrame, local: &LocalBox, mut visit: impl FnMut(DVec3)) {
        if self.points.is_empty() || local.is_empty() {
            return;
        }
        let centre_local = (local.lo + local.hi) * 0.5;
        let centre = frame.to_cloud(centre_local);
        // Rounding between this culling and the exact classification is ~1e-16 relative; pad by
        // far more than that so that culling never drops a point the classifier would keep.
        let pad = 1e-9 + 1e-12 * (centre.abs().max_element() + (local.hi - local.lo).max_element());
        let half = (local.hi - local.lo) * 0.5 + DVec3::splat(pad);
        let axes = [frame.axes.x_axis, frame.axes.y_axis, frame.axes.z_axis];
        let world_half = axes[0].abs() * half.x + axes[1].abs() * half.y + axes[2].abs() * half.z;
        let (lo, hi) = (centre - world_half, centre + world_half);
        let Some((ix0, ix1)) = self.cell_range(lo.x, hi.x, 0) else { return };
        let Some((iy0, iy1)) = self.cell_range(lo.y, hi.y, 1) else { return };
        let cell_half = self.cell * (0.5 + 1e-9) + pad;
        let h = [half.x, half.y, half.z];
        let mut from = 0usize;
        for ix in ix0..=ix1 {
            let rx = self.origin.x + (ix as f64 + 0.5) * self.cell;
            for iy in iy0..=iy1 {
                let ry = self.origin.y + (iy as f64 + 0.5) * self.cell;
                // z interval of the oriented box over this column: intersect its three slabs,
                // each widened by the column's cross-section.
                let (mut z0, mut z1) = (lo.z, hi.z);
                let mut hit = true;
                for (a, &hi_) in axes.iter().zip(&h) {
                    let m = a.x * (rx - centre.x) + a.y * (ry - centre.y);
                    let r = (a.x.abs() + a.y.abs()) * cell_half;
                    if a.z.abs() <= 1e-12 {
                        if m.abs() > hi_ + r + a.z.abs() * world_half.z {
                            hit = false;
                            break;
                        }
                        continue;
                    }
                    let (mut s0, mut s1) = ((-hi_ - m - r) / a.z, (hi_ - m + r) / a.z);
                    if s0 > s1 {
                        std::mem::swap(&mut s0, &mut s1);
                    }
                    z0 = z0.max(centre.z + s0 - pad);
                    z1 = z1.min(centre.z + s1 + pad);
                    if z0 > z1 {
                        hit = false;
                        break;
                    }
                }
                if !hit {
                    continue;
                }
                let Some((iz0, iz1)) = self.cell_range(z0, z1, 2) else { continue };
                let (k0, k1) = (self.key(ix, iy, iz0), self.key(ix, iy, iz1));
                let (lo_at, hi_at) = match &self.columns {
                    Some(c) => {
                        let col = (ix * self.dims[1] + iy) as usize;
                        (c[col] as usize, c[col + 1] as usize)
                    }
                    None => (from, self.keys.len()),
                };
                let run = &self.keys[lo_at..hi_at];
                let start = lo_at + run.partition_point(|&k| k < k0);
                let end = start + self.keys[start..hi_at].partition_point(|&k| k <= k1);
                for p in &self.points[start..end] {
                    visit(*p);
                }
                from = end;
            }
        }
    }
}
