//! Set-of-Mark images: the object, its candidate grasps and numbered marks, as a PNG.
//!
//! The picture a VLM is shown next to the prompt ([`crate::prior::build_prompt`]): the target
//! object flat-shaded with one colour per part ([`crate::palette`]; functional parts hatched with dark
//! diagonal stripes), the table top as a plane with its outline, every candidate as a small
//! parallel-jaw "U" (palm line and two finger lines, from [`Gripper::boxes`], with a short stem
//! behind the palm showing where the approach comes from) and the marked candidates
//! ([`crate::prior::MarkTable`]) drawn bold, each with its number in a white circle centred on
//! the projected grasp centre. Digits are drawn as seven-segment strokes, so no font is needed.
//!
//! With [`SomOptions::draw_regions`] and a prior ([`SomScene::with_prior`]) the object's surface
//! is tinted by the grounded regions instead of plain part colours: forbidden red
//! ([`REGION_FORBIDDEN`]), buffer amber, preferred green, by the field each triangle's centroid
//! lies in ([`crate::prior::CompiledPrior::region_contains_point`]; large triangles are split
//! first so an interval of a box part shows). Off by default: the VLM's picture shows no prior.
//!
//! Rendering is a small software rasteriser (tiny-skia): triangles are depth-sorted back to front
//! (painter's algorithm), the scene is drawn at twice the output size and averaged down 2×2 for
//! anti-aliasing. Grasps and marks are an overlay on top of the object, never hidden by it. The
//! output depends only on the inputs.
//!
//! # Camera
//!
//! The image is drawn with a [`Camera`] from [`crate::camera`]: the one given in
//! [`SomOptions::camera`], or one that [`Camera::fit`] fits to the object and the candidates
//! from [`SomOptions::view`]. [`SomImage::camera`] returns it, so that pixels can be recomputed.
//!
//! ```
//! use gtpfa::{assets, gripper::Gripper, sampler::AntipodalSampler, prior::{choose_marks, MarkOptions}};
//! use gtpfa::som::{render, SomOptions, SomScene};
//! let task = assets::task("poke-cube").unwrap();
//! let gripper = Gripper::panda();
//! let placed = task.target_object();
//! let grasps = AntipodalSampler::new(&placed.model, &gripper).sample(40, 1);
//! let marks = choose_marks(&placed.model, &grasps, None, &MarkOptions { count: 5, ..Default::default() }).unwrap();
//! let scene = SomScene::new(&placed.model, placed.world_from_object, &gripper, &grasps, &marks)
//!     .with_table(task.scene.table);
//! let image = render(&scene, &SomOptions::default()).unwrap();
//! assert!(image.png.starts_with(b"\x89PNG"));
//! assert_eq!(image.mark_pixels.len(), 5);
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use tiny_skia::{
    Color, FillRule, FilterQuality, LineCap, LineJoin, Paint, PathBuilder, Pattern, Pixmap, PremultipliedColorU8,
    SpreadMode, Stroke, Transform,
};

use crate::camera::{Camera, View, check_image_size};
use crate::check::GraspReport;
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::gripper::{Gripper, GripperBody};
use crate::math::{Pose, Vec3};
use crate::object::ObjectModel;
use crate::palette::part_colour;
use crate::prior::{CompiledPrior, MarkTable, RegionField, tinted_triangles};
use crate::scene::Table;

/// Background colour (RGB).
pub const BACKGROUND: [u8; 3] = [246, 246, 246];
/// Table-top colour (RGB).
pub const TABLE: [u8; 3] = [224, 216, 198];
/// Colour of ordinary candidates that pass (or have no report).
pub const CANDIDATE: [u8; 3] = [235, 190, 20];
/// Colour of candidates whose geometry report fails.
pub const FAILING: [u8; 3] = [150, 150, 150];
/// Colour of marked candidates.
pub const MARKED: [u8; 3] = [225, 30, 30];
/// Fill of the mark label circles.
pub const LABEL_FILL: [u8; 3] = [255, 255, 255];
/// Digits and circle outlines of the labels.
pub const LABEL_INK: [u8; 3] = [0, 0, 0];
/// Tint of the surface in a forbidden region ([`SomOptions::draw_regions`]).
pub const REGION_FORBIDDEN: [u8; 3] = [230, 40, 40];
/// Tint of the surface in a buffer region (or within the buffer margin of a forbidden one).
pub const REGION_BUFFER: [u8; 3] = [255, 176, 0];
/// Tint of the surface in a preferred region.
pub const REGION_PREFERRED: [u8; 3] = [40, 210, 80];

/// What to draw.
#[derive(Clone, Copy, Debug)]
pub struct SomScene<'a> {
    /// The object.
    pub object: &'a ObjectModel,
    /// Where it stands: `world_from_object`.
    pub world_from_object: Pose,
    /// The table, drawn as a plane under the object.
    pub table: Option<crate::scene::Table>,
    /// The gripper the candidates are drawn with.
    pub gripper: &'a Gripper,
    /// Candidates, object frame.
    pub candidates: &'a [Grasp],
    /// Geometry reports of the candidates (same order); failing ones are drawn grey.
    pub reports: Option<&'a [GraspReport]>,
    /// Marks; their `candidate` indices refer to `candidates`.
    pub marks: &'a MarkTable,
    /// The prior whose regions tint the object when [`SomOptions::draw_regions`] is on.
    pub prior: Option<&'a CompiledPrior>,
}

impl<'a> SomScene<'a> {
    /// A scene without table or reports.
    pub fn new(
        object: &'a ObjectModel,
        world_from_object: Pose,
        gripper: &'a Gripper,
        candidates: &'a [Grasp],
        marks: &'a MarkTable,
    ) -> Self {
        Self { object, world_from_object, table: None, gripper, candidates, reports: None, marks, prior: None }
    }

    /// With a prior, whose grounded regions tint the object when [`SomOptions::draw_regions`]
    /// is on.
    #[must_use]
    pub fn with_prior(mut self, prior: &'a CompiledPrior) -> Self {
        self.prior = Some(prior);
        self
    }

    /// With a table plane.
    #[must_use]
    pub fn with_table(mut self, table: Option<Table>) -> Self {
        self.table = table;
        self
    }

    /// With geometry reports (failing candidates drawn grey).
    #[must_use]
    pub fn with_reports(mut self, reports: &'a [GraspReport]) -> Self {
        self.reports = Some(reports);
        self
    }
}

/// Image settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SomOptions {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The view; ignored when `camera` is given.
    pub view: View,
    /// Use this camera instead of fitting one.
    pub camera: Option<Camera>,
    /// Draw candidates whose geometry report fails (grey); otherwise only passing ones.
    pub draw_failing: bool,
    /// Radius of the mark label circles, pixels.
    pub label_radius: f32,
    /// Tint the object by the grounded regions of [`SomScene::prior`] (forbidden red, buffer
    /// amber, preferred green); off by default, and without a prior nothing changes.
    pub draw_regions: bool,
}

impl Default for SomOptions {
    fn default() -> Self {
        Self {
            width: 768,
            height: 576,
            view: View::default(),
            camera: None,
            draw_failing: false,
            label_radius: 13.0,
            draw_regions: false,
        }
    }
}

/// The tint of the surface point `p` (object frame, on part `part`): the colour of its field
/// ([`CompiledPrior::field_at`]).
pub fn region_tint(prior: &CompiledPrior, object: &ObjectModel, p: Vec3, part: usize) -> Option<[u8; 3]> {
    prior.field_at(object, p, Some(part)).map(field_tint)
}

fn field_tint(f: RegionField) -> [u8; 3] {
    match f {
        RegionField::Forbidden => REGION_FORBIDDEN,
        RegionField::Buffer => REGION_BUFFER,
        RegionField::Preferred => REGION_PREFERRED,
    }
}

/// A rendered Set-of-Mark image.
#[derive(Clone, Debug, PartialEq)]
pub struct SomImage {
    /// The PNG file's bytes (RGBA, 8 bit).
    pub png: Vec<u8>,
    /// The camera it was drawn with.
    pub camera: Camera,
    /// Mark id → pixel `[u, v]` of the label centre (the projected grasp centre).
    pub mark_pixels: BTreeMap<u32, [f32; 2]>,
}

/// Renders the Set-of-Mark image and returns the PNG bytes only.
///
/// # Errors
/// As [`render`].
pub fn render_png(scene: &SomScene<'_>, options: &SomOptions) -> Result<Vec<u8>> {
    render(scene, options).map(|i| i.png)
}

/// Renders the Set-of-Mark image (see the module docs).
///
/// # Errors
/// When the size is outside 16..=4096 pixels, the view is out of range, a mark's candidate
/// index is out of range, the reports do not match the candidates, or a pose is not finite.
pub fn render(scene: &SomScene<'_>, options: &SomOptions) -> Result<SomImage> {
    let field = |f: &str| Location { row: None, field: Some(f.into()) };
    check_image_size(options.width, options.height)?;
    if let Some(r) = scene.reports
        && r.len() != scene.candidates.len()
    {
        return Err(Error::invalid(
            field("reports"),
            format!("{} reports for {} candidates", r.len(), scene.candidates.len()),
        ));
    }
    if let Some(m) = scene.marks.marks.iter().find(|m| m.candidate >= scene.candidates.len()) {
        return Err(Error::invalid(
            field("marks"),
            format!("mark {} refers to candidate {} of {}", m.id, m.candidate, scene.candidates.len()),
        ));
    }
    let wfo = scene.world_from_object;
    if !(wfo.translation.is_finite() && wfo.rotation.is_finite()) {
        return Err(Error::invalid(field("world_from_object"), "object pose is not finite"));
    }
    let marked: BTreeMap<usize, u32> = scene.marks.marks.iter().map(|m| (m.candidate, m.id)).collect();
    let passing = |i: usize| scene.reports.is_none_or(|r| r[i].pass);
    let drawn: Vec<usize> = (0..scene.candidates.len())
        .filter(|&i| options.draw_failing || passing(i) || marked.contains_key(&i))
        .filter(|&i| scene.candidates[i].pose.translation.is_finite() && scene.candidates[i].pose.rotation.is_finite())
        .collect();
    let jaws: BTreeMap<usize, Jaw> =
        drawn.iter().map(|&i| (i, Jaw::new(scene.gripper, &scene.candidates[i], &wfo))).collect();

    let prior = scene.prior.filter(|_| options.draw_regions);
    let triangles = world_triangles(scene.object, &wfo, prior);
    let camera = match options.camera {
        Some(c) => {
            check_image_size(c.width, c.height)?;
            c
        }
        None => {
            let mut pts: Vec<Vec3> = triangles.iter().flat_map(|t| t.corners).collect();
            pts.extend(jaws.values().flat_map(|j| j.points));
            Camera::fit(&options.view, &pts, options.width, options.height)?
        }
    };

    // Draw at twice the size, then average 2×2.
    const SS: f32 = 2.0;
    let mut canvas = Pixmap::new(camera.width * 2, camera.height * 2)
        .ok_or_else(|| Error::invalid(field("size"), "cannot allocate the image"))?;
    canvas.fill(rgb(BACKGROUND, 255));
    let to_px = |p: Vec3| camera.project(p).map(|[u, v, z]| ([u * SS, v * SS], z));

    if let Some(table) = scene.table {
        draw_table(&mut canvas, scene.object, &wfo, table, &to_px);
    }
    draw_object(&mut canvas, scene.object, &triangles, &camera, &to_px);

    let thin = |c: [u8; 3], a: u8, w: f32| (paint(rgb(c, a)), stroke(w * SS));
    for (&i, jaw) in &jaws {
        if marked.contains_key(&i) {
            continue;
        }
        let (p, s) = if passing(i) { thin(CANDIDATE, 210, 1.3) } else { thin(FAILING, 150, 1.0) };
        jaw.draw(&mut canvas, &to_px, &p, &s);
    }
    let mut mark_pixels = BTreeMap::new();
    for m in &scene.marks.marks {
        if let Some(jaw) = jaws.get(&m.candidate) {
            let (p, s) = thin(LABEL_INK, 255, 4.5);
            jaw.draw(&mut canvas, &to_px, &p, &s);
            let (p, s) = thin(MARKED, 255, 2.4);
            jaw.draw(&mut canvas, &to_px, &p, &s);
        }
    }
    for m in &scene.marks.marks {
        let c = wfo.transform_point(Vec3::from(m.centre));
        if let Some([u, v, _]) = camera.project(c) {
            draw_label(&mut canvas, [u * SS, v * SS], options.label_radius * SS, m.id);
            mark_pixels.insert(m.id, [u, v]);
        }
    }
    let out = downsample(&canvas);
    let png = out.encode_png().map_err(|e| Error::invalid(field("png"), format!("PNG encoding failed: {e}")))?;
    Ok(SomImage { png, camera, mark_pixels })
}

fn rgb(c: [u8; 3], a: u8) -> Color {
    Color::from_rgba8(c[0], c[1], c[2], a)
}

fn paint(c: Color) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(c);
    p.anti_alias = true;
    p
}

fn stroke(width: f32) -> Stroke {
    Stroke { width, line_cap: LineCap::Round, line_join: LineJoin::Round, ..Stroke::default() }
}

/// A triangle of the object in the world frame.
struct Tri {
    corners: [Vec3; 3],
    part: usize,
    /// The region tint, when regions are drawn.
    tint: Option<[u8; 3]>,
}

/// The object's triangles in the world frame; with `prior`, large ones split and each tinted by
/// its centroid's field ([`tinted_triangles`]).
fn world_triangles(object: &ObjectModel, wfo: &Pose, prior: Option<&CompiledPrior>) -> Vec<Tri> {
    if let Some(prior) = prior {
        return tinted_triangles(prior, object)
            .into_iter()
            .map(|t| Tri {
                corners: t.corners.map(|v| wfo.transform_point(v)),
                part: t.part,
                tint: t.field.map(field_tint),
            })
            .collect();
    }
    let mut out = Vec::new();
    for (piece, mesh) in object.pieces.iter().zip(object.surfaces.iter()) {
        for t in &mesh.triangles {
            let [Some(a), Some(b), Some(c)] = t.map(|k| mesh.vertices.get(k as usize).copied()) else { continue };
            out.push(Tri { corners: [a, b, c].map(|v| wfo.transform_point(v)), part: piece.part, tint: None });
        }
    }
    out
}

type ToPx<'a> = dyn Fn(Vec3) -> Option<([f32; 2], f32)> + 'a;

fn draw_table(canvas: &mut Pixmap, object: &ObjectModel, wfo: &Pose, table: Table, to_px: &ToPx<'_>) {
    // A square of table around the object's footprint.
    let aabb = &object.aabb;
    let (lo, hi) = (aabb.mins, aabb.maxs);
    let mut x = (f32::MAX, f32::MIN);
    let mut y = (f32::MAX, f32::MIN);
    for i in 0..8 {
        let c = Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        let w = wfo.transform_point(c);
        x = (x.0.min(w.x), x.1.max(w.x));
        y = (y.0.min(w.y), y.1.max(w.y));
    }
    let pad = ((x.1 - x.0).max(y.1 - y.0) * 0.6).max(0.05);
    let z = table.height;
    let corners = [
        Vec3::new(x.0 - pad, y.0 - pad, z),
        Vec3::new(x.1 + pad, y.0 - pad, z),
        Vec3::new(x.1 + pad, y.1 + pad, z),
        Vec3::new(x.0 - pad, y.1 + pad, z),
    ];
    let mut pb = PathBuilder::new();
    for (k, c) in corners.iter().enumerate() {
        let Some(([u, v], _)) = to_px(*c) else { return };
        if k == 0 { pb.move_to(u, v) } else { pb.line_to(u, v) }
    }
    pb.close();
    if let Some(path) = pb.finish() {
        canvas.fill_path(&path, &paint(rgb(TABLE, 255)), FillRule::Winding, Transform::identity(), None);
        canvas.stroke_path(&path, &paint(rgb([150, 140, 120], 255)), &stroke(3.0), Transform::identity(), None);
    }
}

fn hatch_tile() -> Option<Pixmap> {
    let mut tile = Pixmap::new(14, 14)?;
    let ink = PremultipliedColorU8::from_rgba(0, 0, 0, 110)?;
    for (k, px) in tile.pixels_mut().iter_mut().enumerate() {
        let (x, y) = (k % 14, k / 14);
        if (x + y) % 14 < 4 {
            *px = ink;
        }
    }
    Some(tile)
}

fn draw_object(canvas: &mut Pixmap, object: &ObjectModel, tris: &[Tri], camera: &Camera, to_px: &ToPx<'_>) {
    let (right, up, forward) = camera.axes();
    // Light from the viewer's upper left, fixed to the camera so every view is lit.
    let light = (-forward * 0.75 + up * 0.55 - right * 0.35).normalize();
    let mut order: Vec<(f32, usize)> = Vec::with_capacity(tris.len());
    let mut projected: Vec<Option<[[f32; 2]; 3]>> = Vec::with_capacity(tris.len());
    for (i, t) in tris.iter().enumerate() {
        let mut px = [[0.0; 2]; 3];
        let mut depth = 0.0;
        let mut ok = true;
        for (k, c) in t.corners.iter().enumerate() {
            match to_px(*c) {
                Some((p, z)) => {
                    px[k] = p;
                    depth += z / 3.0;
                }
                None => ok = false,
            }
        }
        projected.push(ok.then_some(px));
        if ok {
            order.push((depth, i));
        }
    }
    // Far to near; ties by index for determinism.
    order.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let tile = hatch_tile();
    for (_, i) in order {
        let t = &tris[i];
        let Some(px) = projected[i] else { continue };
        let n = (t.corners[1] - t.corners[0]).cross(t.corners[2] - t.corners[0]);
        if n.length_squared() < 1e-18 {
            continue;
        }
        // Two-sided: face the normal towards the camera.
        let mut n = n.normalize();
        if n.dot(forward) > 0.0 {
            n = -n;
        }
        let shade = 0.45 + 0.55 * n.dot(light).max(0.0);
        let (_, part) = part_colour(t.part);
        // A tinted triangle: mostly the region's colour, a little of the part's.
        let base = t.tint.map_or(part, |c| {
            [0, 1, 2].map(|k| (0.3 * f32::from(part[k]) + 0.7 * f32::from(c[k])).round().clamp(0.0, 255.0) as u8)
        });
        let c = base.map(|v| (f32::from(v) * shade).round().clamp(0.0, 255.0) as u8);
        let mut pb = PathBuilder::new();
        pb.move_to(px[0][0], px[0][1]);
        pb.line_to(px[1][0], px[1][1]);
        pb.line_to(px[2][0], px[2][1]);
        pb.close();
        let Some(path) = pb.finish() else { continue };
        let mut p = paint(rgb(c, 255));
        p.anti_alias = false; // the 2×2 average smooths edges without seams between triangles
        canvas.fill_path(&path, &p, FillRule::Winding, Transform::identity(), None);
        if object.is_functional_index(t.part)
            && let Some(tile) = &tile
        {
            let hatch = Paint {
                shader: Pattern::new(
                    tile.as_ref(),
                    SpreadMode::Repeat,
                    FilterQuality::Nearest,
                    1.0,
                    Transform::identity(),
                ),
                anti_alias: false,
                ..Paint::default()
            };
            canvas.fill_path(&path, &hatch, FillRule::Winding, Transform::identity(), None);
        }
    }
}

/// A candidate's "U" in the world frame: left tip, left base, right base, right tip, stem end.
struct Jaw {
    points: [Vec3; 5],
}

impl Jaw {
    fn new(gripper: &Gripper, g: &Grasp, wfo: &Pose) -> Self {
        let boxes = gripper.boxes(g.width, g.depth);
        let finger = |body: GripperBody| {
            boxes.iter().find(|b| b.body == body).map(|b| {
                let c = b.pose.translation;
                (c - Vec3::Z * b.half_extents.z, c + Vec3::Z * b.half_extents.z)
            })
        };
        let half = g.width * 0.5 + gripper.finger.thickness * 0.5;
        let base_z = g.depth - gripper.finger.length;
        let (lb, lt) =
            finger(GripperBody::LeftFinger).unwrap_or((Vec3::new(0.0, -half, base_z), Vec3::new(0.0, -half, g.depth)));
        let (rb, rt) =
            finger(GripperBody::RightFinger).unwrap_or((Vec3::new(0.0, half, base_z), Vec3::new(0.0, half, g.depth)));
        let stem = Vec3::new(0.0, 0.0, base_z - gripper.finger.length * 0.5);
        let world_from_grasp = *wfo * g.pose;
        Self { points: [lt, lb, rb, rt, stem].map(|p| world_from_grasp.transform_point(p)) }
    }

    fn draw(&self, canvas: &mut Pixmap, to_px: &ToPx<'_>, paint: &Paint<'_>, stroke: &Stroke) {
        let Some(px) = self.points.iter().map(|p| to_px(*p).map(|(q, _)| q)).collect::<Option<Vec<_>>>() else {
            return;
        };
        let mut pb = PathBuilder::new();
        pb.move_to(px[0][0], px[0][1]);
        pb.line_to(px[1][0], px[1][1]);
        pb.line_to(px[2][0], px[2][1]);
        pb.line_to(px[3][0], px[3][1]);
        let mid = [(px[1][0] + px[2][0]) * 0.5, (px[1][1] + px[2][1]) * 0.5];
        pb.move_to(mid[0], mid[1]);
        pb.line_to(px[4][0], px[4][1]);
        if let Some(path) = pb.finish() {
            canvas.stroke_path(&path, paint, stroke, Transform::identity(), None);
        }
    }
}

/// Seven-segment digits: bit k set = segment k lit, segments `a b c d e f g` = bits 0..7.
const SEGMENTS: [u8; 10] = [0x3f, 0x06, 0x5b, 0x4f, 0x66, 0x6d, 0x7d, 0x07, 0x7f, 0x6f];

/// Segment end points in a unit cell: x in [−0.5, 0.5] · aspect, y in [−0.5, 0.5] (y down).
fn segment(k: usize) -> ([f32; 2], [f32; 2]) {
    let (l, r, t, m, b) = (-0.5, 0.5, -0.5, 0.0, 0.5);
    match k {
        0 => ([l, t], [r, t]), // a: top
        1 => ([r, t], [r, m]), // b: upper right
        2 => ([r, m], [r, b]), // c: lower right
        3 => ([l, b], [r, b]), // d: bottom
        4 => ([l, m], [l, b]), // e: lower left
        5 => ([l, t], [l, m]), // f: upper left
        _ => ([l, m], [r, m]), // g: middle
    }
}

/// Draws `id` in a white circle of radius `r` centred at `c` (pixels).
fn draw_label(canvas: &mut Pixmap, c: [f32; 2], r: f32, id: u32) {
    if let Some(circle) = PathBuilder::from_circle(c[0], c[1], r) {
        canvas.fill_path(&circle, &paint(rgb(LABEL_FILL, 255)), FillRule::Winding, Transform::identity(), None);
        canvas.stroke_path(&circle, &paint(rgb(LABEL_INK, 255)), &stroke(r * 0.14), Transform::identity(), None);
    }
    let digits: Vec<usize> = id.to_string().bytes().map(|b| usize::from(b - b'0')).collect();
    let n = digits.len() as f32;
    let h = r * if n > 2.0 { 0.7 } else { 1.05 };
    let w = h * if n > 1.0 { 0.42 } else { 0.5 };
    let gap = w * 0.55;
    let total = n * w + (n - 1.0) * gap;
    let mut pb = PathBuilder::new();
    for (k, d) in digits.iter().enumerate() {
        let cx = c[0] - total * 0.5 + w * 0.5 + k as f32 * (w + gap);
        if *d == 1 {
            // A centred bar reads better than the right-hand segments of a 7-segment "1".
            pb.move_to(cx, c[1] - h * 0.5);
            pb.line_to(cx, c[1] + h * 0.5);
            continue;
        }
        for s in 0..7 {
            if SEGMENTS[*d] & (1 << s) != 0 {
                let (a, b) = segment(s);
                pb.move_to(cx + a[0] * w, c[1] + a[1] * h);
                pb.line_to(cx + b[0] * w, c[1] + b[1] * h);
            }
        }
    }
    if let Some(path) = pb.finish() {
        canvas.stroke_path(&path, &paint(rgb(LABEL_INK, 255)), &stroke(r * 0.2), Transform::identity(), None);
    }
}

/// Averages 2×2 blocks (the canvas is opaque, so premultiplied = straight colour).
fn downsample(src: &Pixmap) -> Pixmap {
    let (w, h) = (src.width() / 2, src.height() / 2);
    let Some(mut out) = Pixmap::new(w, h) else { return src.clone() };
    let s = src.data();
    let sw = src.width() as usize;
    let d = out.data_mut();
    for y in 0..h as usize {
        for x in 0..w as usize {
            for ch in 0..4 {
                let at = |dx: usize, dy: usize| u32::from(s[((2 * y + dy) * sw + 2 * x + dx) * 4 + ch]);
                let sum = at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1);
                d[(y * w as usize + x) * 4 + ch] = u8::try_from((sum + 2) / 4).unwrap_or(255);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Pixels close to `c` (a tint over the part colour, shaded).
    fn count_near(png: &[u8], c: [u8; 3]) -> usize {
        let img = Pixmap::decode_png(png).unwrap();
        img.pixels()
            .iter()
            .filter(|p| {
                let (r, g, b) = (p.red(), p.green(), p.blue());
                // Hue-like test: the dominant channel of the tint dominates.
                match c {
                    REGION_FORBIDDEN => r > 120 && u16::from(r) > 2 * u16::from(g) && u16::from(r) > 2 * u16::from(b),
                    REGION_PREFERRED => g > 100 && u16::from(g) > u16::from(r) + 60 && u16::from(g) > u16::from(b) + 30,
                    _ => false,
                }
            })
            .count()
    }

    #[test]
    fn regions_tint_the_object_only_when_asked() {
        let task = crate::assets::task("pull-cube-tool").unwrap();
        let placed = task.target_object();
        let prior = crate::prior::TaskPrior::builtin("pull-cube-tool", &placed.model).unwrap();
        let gripper = Gripper::panda();
        let marks = MarkTable::default();
        let scene = SomScene::new(&placed.model, placed.world_from_object, &gripper, &[], &marks)
            .with_table(task.scene.table)
            .with_prior(&prior.compiled);
        let plain = render(&scene, &SomOptions::default()).unwrap();
        let tinted = render(&scene, &SomOptions { draw_regions: true, ..SomOptions::default() }).unwrap();
        assert_ne!(plain.png, tinted.png);
        if let Ok(dir) = std::env::var("GTPFA_SOM_TEST_OUT") {
            std::fs::write(format!("{dir}/som_regions.png"), &tinted.png).unwrap();
        }
        // The hook is forbidden (red), the rear of the handle preferred (green).
        let (red0, red1) = (count_near(&plain.png, REGION_FORBIDDEN), count_near(&tinted.png, REGION_FORBIDDEN));
        let (green0, green1) = (count_near(&plain.png, REGION_PREFERRED), count_near(&tinted.png, REGION_PREFERRED));
        assert!(red1 > red0 + 500, "red pixels: {red0} plain, {red1} tinted");
        assert!(green1 > green0 + 500, "green pixels: {green0} plain, {green1} tinted");
        // Without a prior, the flag changes nothing.
        let bare = SomScene { prior: None, ..scene };
        assert_eq!(render(&bare, &SomOptions { draw_regions: true, ..SomOptions::default() }).unwrap().png, plain.png);
    }
}
