//! A compact uniform grid over a point cloud: points sorted by cell key (by `z` within a column),
//! found by binary search.

use parry3d::glamx::DVec3;

use super::eval::CropBox;
use super::frame::{GraspFrame, LocalBox};
use crate::error::{Error, Location, Result};
use crate::math::Vec3;

/// Default grid cell size, metres: a little more than a finger's height, which keeps both the
/// number of columns visited per grasp and the number of points tested per column small (of
/// 7.5, 10, 12.5, 15 and 20 mm, 15 mm was the fastest on both benchmark scenes).
pub const DEFAULT_CELL_SIZE: f64 = 0.015;

/// Largest number of cells along one axis (keeps the linear cell key inside `u64`).
const MAX_CELLS_PER_AXIS: f64 = (1u64 << 21) as f64;

/// Largest `(x, y)` column table kept (entries); beyond it columns are found by binary search.
const MAX_COLUMN_TABLE: u64 = 1 << 22;

/// A uniform grid over a point cloud, stored compactly: the points sorted by the linear key of
/// their cell (`(ix·ny + iy)·nz + iz`) (and by `z` within a cell), with the start of each `(ix, iy)`
/// column (CSR offsets) when the column table is small (at most 2²² columns or 2 per point), and
/// the sorted keys themselves when it is not.
///
/// A query walks the `(ix, iy)` columns under the world bounding box of an oriented box, narrows
/// each column to the `z` interval that can meet the box, and finds that run of points with a
/// binary search on `z` within the column (its points are sorted by `z`), or on the keys of the
/// interval's cells when there is no column table; memory is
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
    /// The points' cell keys, when there is no column table (the table finds the runs).
    keys: Vec<u64>,
    /// [`z_key`] of each point's `z`, with the column table (which runs are searched by).
    z_keys: Vec<u64>,
    points: Vec<DVec3>,
    original: Vec<u32>,
    /// The crop box every indexed point lies strictly inside ([`within`](Self::within)).
    cropped: Option<CropBox>,
    /// `columns[ix·ny + iy]..columns[ix·ny + iy + 1]`: the points of column `(ix, iy)`.
    columns: Option<Vec<u32>>,
}

/// An error when `n` points are more than an index holds (their positions are `u32`s).
fn too_many(n: usize) -> Result<()> {
    if u32::try_from(n).is_err() {
        return Err(Error::invalid(Location::default(), format!("{n} points is more than an index holds (2³² − 1)")));
    }
    Ok(())
}

/// Sorts each column's run of `order` (`starts[c]..starts[c + 1]`, offset by `starts[0]`), the two
/// halves of the columns on two threads while they are large (with the `parallel` feature).
fn sort_columns(order: &mut [(u64, u32)], starts: &[u32]) {
    let (base, len) = (starts[0], order.len());
    if len >= 4096 && starts.len() > 2 {
        let m = starts.partition_point(|&s| s - base < (len / 2) as u32).clamp(1, starts.len() - 2);
        let (a, b) = order.split_at_mut((starts[m] - base) as usize);
        crate::check::join(|| sort_columns(a, &starts[..=m]), || sort_columns(b, &starts[m..]));
        return;
    }
    for w in starts.windows(2) {
        order[(w[0] - base) as usize..(w[1] - base) as usize].sort_unstable();
    }
}

/// A `u64` in the order of the `f64` `z` (`−0` taken as `0`), so that runs of `z` are found by
/// integer comparisons, which binary searches do without branches.
#[inline]
fn z_key(z: f64) -> u64 {
    let bits = (z + 0.0).to_bits();
    if bits >> 63 == 1 { !bits } else { bits | (1 << 63) }
}

impl PointCloudIndex {
    /// Indexes `points` with cubic cells of `cell_size` metres.
    ///
    /// Errors name the first point with a NaN or infinite coordinate, or say why the cell size
    /// is unusable (not positive, or so small that the grid would need more than 2²¹ cells along
    /// an axis).
    pub fn new(points: &[Vec3], cell_size: f64) -> Result<Self> {
        Self::from_f64(Self::widen(points)?, cell_size)
    }

    /// Indexes only the points of `points` strictly inside `crop`, as graspnetAPI's evaluation
    /// crops the scene before its checks: [`check_graspnet_eval`](super::check_graspnet_eval)
    /// with that crop box gives the same verdicts on it as on the whole cloud, with less work.
    /// [`original_indices`](Self::original_indices) still index `points`.
    ///
    /// ```
    /// use gtpfa::math::Vec3;
    /// use gtpfa::pointcloud::{CropBox, PointCloudIndex};
    /// let points = [Vec3::ZERO, Vec3::new(0.5, 0.0, 0.0), Vec3::new(0.01, 0.0, 0.0)];
    /// let crop = CropBox::around(&[Vec3::ZERO], 0.05).unwrap();
    /// let index = PointCloudIndex::within(&points, 0.01, &crop).unwrap();
    /// assert_eq!(index.len(), 2);
    /// let mut kept = index.original_indices().to_vec();
    /// kept.sort();
    /// assert_eq!(kept, [0, 2]);
    /// ```
    pub fn within(points: &[Vec3], cell_size: f64, crop: &CropBox) -> Result<Self> {
        too_many(points.len())?;
        let (kept, ids): (Vec<DVec3>, Vec<u32>) =
            Self::widen(points)?.into_iter().zip(0u32..).filter(|(p, _)| crop.contains(*p)).unzip();
        let mut index = Self::from_f64(kept, cell_size)?;
        for i in &mut index.original {
            *i = ids[*i as usize];
        }
        index.cropped = Some(*crop);
        Ok(index)
    }

    /// The points in `f64`; an error names the first with a NaN or infinite coordinate.
    fn widen(points: &[Vec3]) -> Result<Vec<DVec3>> {
        points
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
            .collect::<Result<Vec<_>>>()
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
        too_many(points.len())?;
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
            z_keys: Vec::new(),
            points: Vec::new(),
            original: Vec::new(),
            columns: None,
            cropped: None,
        };
        // By cell, then (with the column table) by `z` within a cell, then by input order: a
        // total, deterministic order.
        let n_columns = dims[0].saturating_mul(dims[1]);
        if n_columns <= MAX_COLUMN_TABLE.max(2 * points.len() as u64) {
            // A counting sort by column (the counts are the column table), then each column's
            // run sorted by `z` (and input order): `z` orders a column's cells as it orders their
            // points. The cell keys are not kept: the column table finds every run.
            let cells = crate::check::map_in_order(&points, |_, p| (index.key_of(*p) / dims[2], z_key(p.z)));
            let mut starts = vec![0u32; n_columns as usize + 1];
            for &(c, _) in &cells {
                starts[c as usize + 1] += 1;
            }
            for c in 0..n_columns as usize {
                starts[c + 1] += starts[c];
            }
            let mut next = starts.clone();
            let mut order = vec![(0, 0); points.len()];
            for (i, &(c, z)) in cells.iter().enumerate() {
                let at = &mut next[c as usize];
                order[*at as usize] = (z, i as u32);
                *at += 1;
            }
            sort_columns(&mut order, &starts);
            let n = order.len();
            let (mut z_keys, mut sorted, mut original) =
                (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
            for (z, i) in order {
                z_keys.push(z);
                sorted.push(points[i as usize]);
                original.push(i);
            }
            (index.z_keys, index.points, index.original) = (z_keys, sorted, original);
            index.columns = Some(starts);
        } else {
            let mut order: Vec<(u64, u32)> =
                points.iter().enumerate().map(|(i, p)| (index.key_of(*p), i as u32)).collect();
            order.sort_unstable();
            index.keys = order.iter().map(|&(k, _)| k).collect();
            index.points = order.iter().map(|&(_, i)| points[i as usize]).collect();
            index.original = order.into_iter().map(|(_, i)| i).collect();
        }
        Ok(index)
    }

    /// The crop box the index was built [`within`](Self::within), if any.
    pub fn cropped_to(&self) -> Option<&CropBox> {
        self.cropped.as_ref()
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

    /// The cell key of an indexed point. Its coordinates are at least the origin's, so the
    /// truncating cast is the floor (and saturates at 0 for a rounding below).
    fn key_of(&self, p: DVec3) -> u64 {
        let c = |axis: usize| -> u64 { (((p[axis] - self.origin[axis]) / self.cell) as u64).min(self.dims[axis] - 1) };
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

    /// Calls `visit` with runs of indexed points that hold every point that may lie in the box
    /// `local` of the grasp frame `frame` (a superset: the caller classifies exactly), in a
    /// deterministic order. Runs, not points: the caller's loop over a run keeps its counts in
    /// registers.
    #[inline(always)]
    pub(crate) fn for_each_candidate(&self, frame: &GraspFrame, local: &LocalBox, mut visit: impl FnMut(&[DVec3])) {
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
        // Per slab of the oriented box (one per axis `a`): its half width, the column's
        // cross-section seen along `a`, and `1 / a.z` (`None` for a slab parallel to `z`).
        let slabs = [(axes[0], half.x), (axes[1], half.y), (axes[2], half.z)].map(|(a, h)| {
            let r = (a.x.abs() + a.y.abs()) * cell_half;
            let inv_z = (a.z.abs() > 1e-12).then(|| 1.0 / a.z);
            (a, h, r, inv_z)
        });
        let mut from = 0usize;
        for ix in ix0..=ix1 {
            let rx = self.origin.x + (ix as f64 + 0.5) * self.cell;
            let mx = slabs.map(|(a, ..)| a.x * (rx - centre.x));
            'columns: for iy in iy0..=iy1 {
                let ry = self.origin.y + (iy as f64 + 0.5) * self.cell;
                // z interval of the oriented box over this column: intersect its three slabs,
                // each widened by the column's cross-section.
                let (mut z0, mut z1) = (lo.z, hi.z);
                for (&(a, h, r, inv_z), mx) in slabs.iter().zip(mx) {
                    let m = mx + a.y * (ry - centre.y);
                    let Some(inv_z) = inv_z else {
                        if m.abs() > h + r + a.z.abs() * world_half.z {
                            continue 'columns;
                        }
                        continue;
                    };
                    let (mut s0, mut s1) = ((-h - m - r) * inv_z, (h - m + r) * inv_z);
                    if s0 > s1 {
                        std::mem::swap(&mut s0, &mut s1);
                    }
                    z0 = z0.max(centre.z + s0 - pad);
                    z1 = z1.min(centre.z + s1 + pad);
                    if z0 > z1 {
                        continue 'columns;
                    }
                }
                let (start, end) = match &self.columns {
                    // A column's points are sorted by `z`: the run with `z0 ≤ z ≤ z1`.
                    Some(c) => {
                        let col = (ix * self.dims[1] + iy) as usize;
                        let (lo_at, hi_at) = (c[col] as usize, c[col + 1] as usize);
                        let (k0, k1) = (z_key(z0), z_key(z1));
                        let start = lo_at + self.z_keys[lo_at..hi_at].partition_point(|&k| k < k0);
                        // The run is short (a few points): a scan finds its end sooner.
                        (start, start + self.z_keys[start..hi_at].iter().take_while(|&&k| k <= k1).count())
                    }
                    // The run of the column's cells from `iz0` to `iz1`.
                    None => {
                        let Some((iz0, iz1)) = self.cell_range(z0, z1, 2) else { continue };
                        let (k0, k1) = (self.key(ix, iy, iz0), self.key(ix, iy, iz1));
                        let start = from + self.keys[from..].partition_point(|&k| k < k0);
                        (start, start + self.keys[start..].partition_point(|&k| k <= k1))
                    }
                };
                if start < end {
                    visit(&self.points[start..end]);
                }
                from = end;
            }
        }
    }
}
