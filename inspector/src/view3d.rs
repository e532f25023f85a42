//! The 3D view: orbit camera, scene geometry built from the session, picking.
//!
//! Candidates are drawn as thin "U"s (fingers, palm bar, approach stem) coloured by verdict and
//! more transparent the more are shown; the picked candidate, g* and the replay [`Overlay`]'s
//! gripper are drawn solid. Only the top [`View3d::max_shown`] by S are drawn.
//!
//! What is rebuilt when: the object's triangles when the object, its pose or the region tint
//! changes; the per-candidate line instances ([`SceneGeometry::grippers`]) when the candidates,
//! the gripper or the candidates' frame change ([`View3d::geometry_builds`] counts them); on a
//! re-score (λ, β, a rule, a prior) only the 4-byte colour of each candidate
//! ([`SceneGeometry::gripper_colors`]) and the few solid boxes.

use std::sync::Arc;

use egui::{Color32, Sense, Vec2};
use glam::{Mat4, Vec3};
use gtpfa::gripper::GripperBody;
use gtpfa::math::Pose;

use gtpfa::prior::GroundedPrior;

use crate::render3d::{BoxInstance, GripperInstance, MeshVertex, SceneGeometry, ViewCallback};
use gtpfa::gripper::Gripper;
use gtpfa::pipeline::Bucket;

use crate::session::{Session, cloud_fails};
use gtpfa::cloud_check::PointCloudReason;

/// Candidate colours (sRGB): raw yellow, kept green, buffer orange, dropped red, geometry
/// failures dark red, g* cyan, the picked candidate white.
pub mod colors {
    use egui::Color32;
    /// A candidate before filtering.
    pub const RAW: Color32 = Color32::from_rgb(235, 200, 40);
    /// Kept by the prior.
    pub const KEEP: Color32 = Color32::from_rgb(40, 200, 70);
    /// In the buffer band.
    pub const BUFFER: Color32 = Color32::from_rgb(240, 140, 30);
    /// Dropped by the prior.
    pub const DROP: Color32 = Color32::from_rgb(220, 40, 40);
    /// Failed the geometry checks.
    pub const GEOMETRY_FAIL: Color32 = Color32::from_rgb(130, 30, 30);
    /// g*, the best eligible candidate.
    pub const BEST: Color32 = Color32::from_rgb(40, 220, 255);
    /// The candidate picked in the table or the view.
    pub const PICKED: Color32 = Color32::from_rgb(255, 255, 255);
    /// The replay overlay's gripper.
    pub const REPLAY: Color32 = Color32::from_rgb(250, 90, 230);
    /// Point-cloud points.
    pub const POINT: Color32 = Color32::from_rgb(150, 160, 175);
    /// The object's surface in a forbidden region of the prior ("show regions").
    pub const REGION_FORBIDDEN: Color32 = Color32::from_rgb(230, 40, 40);
    /// The object's surface in a buffer region (or within the buffer margin of a forbidden one).
    pub const REGION_BUFFER: Color32 = Color32::from_rgb(255, 176, 0);
    /// The object's surface in a preferred region.
    pub const REGION_PREFERRED: Color32 = Color32::from_rgb(40, 210, 80);
}

pub use gtpfa::prior::{RegionField, TintedTriangle, tinted_triangles};

/// The tint colour of a field (sRGB).
pub fn field_color(f: RegionField) -> Color32 {
    match f {
        RegionField::Forbidden => colors::REGION_FORBIDDEN,
        RegionField::Buffer => colors::REGION_BUFFER,
        RegionField::Preferred => colors::REGION_PREFERRED,
    }
}

/// What the region tint was computed for: the object (its address and scene name) and the
/// grounded prior.
#[derive(Clone, Debug, PartialEq)]
struct TintKey {
    object: usize,
    scene: String,
    prior: GroundedPrior,
}

/// At most this many points of a point cloud are drawn; above it every k-th point is (the
/// checks always use them all).
pub const MAX_DRAWN_POINTS: usize = 50_000;

/// How many candidates the view draws by default ([`View3d::max_shown`]).
pub const DEFAULT_MAX_SHOWN: usize = 200;

/// The alpha of the candidates' lines when `shown` of them are drawn: opaque for a few, falling
/// as `√(40 / shown)` down to 0.25.
pub fn line_alpha(shown: usize) -> f32 {
    (40.0 / shown.max(1) as f32).sqrt().clamp(0.25, 1.0)
}

/// A replay overlay for a rollout viewer: the target object at another pose and a solid gripper.
///
/// Frames: `world_from_object` is the object frame's pose in the world (the frame of the
/// object's mesh, the one [`Session::world_from_object`] gives for the scene pose). The gripper
/// pose is `world_from_grasp`, the grasp frame (the TCP): origin between the finger pads, `+z`
/// the approach (palm towards finger tips), `+y` the closing axis, the fingers at
/// `y = ±(opening / 2 + finger thickness / 2)` (see [`gtpfa::grasp`] and
/// [`Gripper::boxes`](gtpfa::gripper::Gripper::boxes), with the gripper's `tcp_depth` as the
/// reach of the tips beyond the origin).
///
/// The candidates stay where the session puts them (the scene pose); set
/// [`View3d::max_shown`] to 0 to hide them.
#[derive(Clone, Debug, PartialEq)]
pub struct Overlay {
    /// The target object's pose, `world_from_object`; `None` keeps the scene pose.
    pub world_from_object: Option<Pose>,
    /// A gripper to draw solid: `world_from_grasp` and the finger opening, metres.
    pub gripper: Option<(Pose, f32)>,
    /// Text drawn next to the gripper (or in the view's corner without one).
    pub label: String,
}

/// How the candidates are coloured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMode {
    /// All candidates yellow, as they came in.
    Raw,
    /// By verdict: green kept, orange buffer, red dropped.
    Filtered,
}

/// Which candidates the view shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Visibility {
    /// Kept ones.
    pub keep: bool,
    /// Buffer ones.
    pub buffer: bool,
    /// Prior-dropped ones.
    pub drop: bool,
    /// Geometry failures.
    pub geometry_fail: bool,
}

impl Default for Visibility {
    fn default() -> Self {
        Self { keep: true, buffer: true, drop: true, geometry_fail: false }
    }
}

impl Visibility {
    /// Whether candidates in `bucket` are drawn.
    pub fn shows(&self, bucket: Bucket) -> bool {
        match bucket {
            Bucket::Keep => self.keep,
            Bucket::Buffer => self.buffer,
            Bucket::Drop => self.drop,
            Bucket::GeometryFail => self.geometry_fail,
        }
    }
}

/// An orbit camera around a target point (z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at.
    pub target: Vec3,
    /// Azimuth, radians.
    pub yaw: f32,
    /// Elevation, radians.
    pub pitch: f32,
    /// Distance from the target, metres.
    pub distance: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl OrbitCamera {
    /// A camera framing a ball of `radius` around `centre`.
    pub fn framing(centre: Vec3, radius: f32) -> Self {
        let fov_y = 40f32.to_radians();
        Self { target: centre, yaw: -0.9, pitch: 0.6, distance: (radius / (fov_y * 0.5).sin()).max(0.05), fov_y }
    }

    /// Camera position.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * cy, cp * sy, sp)
    }

    /// `view_from_world`.
    pub fn view_from_world(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye(), self.target, Vec3::Z)
    }

    /// `clip_from_view` for an aspect ratio (wgpu depth range 0..1).
    pub fn clip_from_view(&self, aspect: f32) -> Mat4 {
        let near = (self.distance * 0.01).max(1e-4);
        glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), near, self.distance * 20.0 + 1.0)
    }

    /// Orbit by a mouse drag in points.
    pub fn orbit(&mut self, drag: Vec2) {
        self.yaw -= drag.x * 0.01;
        self.pitch = (self.pitch + drag.y * 0.01).clamp(-1.5, 1.5);
    }

    /// Pan by a mouse drag in points for a view `height` points tall.
    pub fn pan(&mut self, drag: Vec2, height: f32) {
        let view = self.view_from_world();
        let right = Vec3::new(view.x_axis.x, view.y_axis.x, view.z_axis.x);
        let up = Vec3::new(view.x_axis.y, view.y_axis.y, view.z_axis.y);
        let metres_per_point = 2.0 * self.distance * (self.fov_y * 0.5).tan() / height.max(1.0);
        self.target += (-drag.x * right + drag.y * up) * metres_per_point;
    }

    /// Zoom by a factor (> 1 moves closer).
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance / factor).clamp(0.01, 50.0);
        }
    }
}

/// The 3D view's state: camera, display options and cached geometry.
#[derive(Debug)]
pub struct View3d {
    /// The camera.
    pub camera: OrbitCamera,
    /// Colour mode.
    pub color_mode: ColorMode,
    /// Which candidates to draw.
    pub visibility: Visibility,
    /// Tint the object's surface by the prior's regions (forbidden red, buffer amber, preferred
    /// green).
    pub show_regions: bool,
    /// How many candidates to draw: the top N by S among the visible buckets (in raw colours or
    /// point-cloud mode, the first N). The picked candidate and g* are drawn as well.
    pub max_shown: usize,
    /// The replay overlay (desktop rollout viewer); `None` draws the scene as it is.
    pub overlay: Option<Overlay>,
    /// The per-triangle fields, computed once per object and prior.
    tints: Option<(TintKey, Arc<Vec<TintedTriangle>>)>,
    geometry: Arc<SceneGeometry>,
    key: Option<FrameKey>,
    mesh_key: Option<MeshKey>,
    points_key: Option<PointsKey>,
    candidates_key: Option<CandidatesKey>,
    geometry_builds: u64,
    shown: Vec<usize>,
    solid: Vec<usize>,
    framed_for: Option<String>,
    last_rect: Option<egui::Rect>,
    /// Centres of the parts in the world, with name and whether functional (for labels).
    labels: Vec<(Vec3, String, bool, Color32)>,
    points_text: String,
}

/// Everything the view's geometry depends on, cheap to compare every frame: the session's
/// generation changes with every stage it runs.
#[derive(Clone, Debug, PartialEq)]
struct FrameKey {
    generation: u64,
    scene: String,
    color_mode: ColorMode,
    visibility: Visibility,
    picked: Option<usize>,
    show_regions: bool,
    max_shown: usize,
    overlay: Option<Overlay>,
}

/// What the object's triangles are built from.
#[derive(Clone, Debug, PartialEq)]
struct MeshKey {
    scene: String,
    object: usize,
    cloud: bool,
    world_from_object: Mat4,
    /// The grounded prior, when the regions are shown.
    tint: Option<GroundedPrior>,
}

/// What the point boxes are built from.
#[derive(Clone, Debug, PartialEq)]
struct PointsKey {
    scene: String,
    points: Option<(usize, usize)>,
}

/// What the per-candidate line instances are built from: the candidates (address, length and a
/// hash of their poses and sizes), the gripper and the candidates' frame.
#[derive(Clone, Debug, PartialEq)]
struct CandidatesKey {
    grasps: (usize, usize, u64),
    gripper: Gripper,
    world_from_candidates: Mat4,
}

impl CandidatesKey {
    fn of(session: &Session) -> Self {
        use std::hash::{Hash as _, Hasher as _};
        let grasps = session.grasps();
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for g in grasps {
            let t = g.pose.translation;
            let r = g.pose.rotation;
            for v in [t.x, t.y, t.z, r.x, r.y, r.z, r.w, g.width, g.depth] {
                v.to_bits().hash(&mut h);
            }
        }
        Self {
            grasps: (grasps.as_ptr() as usize, grasps.len(), h.finish()),
            gripper: session.gripper().clone(),
            world_from_candidates: mat4(&session.world_from_candidates()),
        }
    }
}

impl Default for View3d {
    fn default() -> Self {
        Self {
            camera: OrbitCamera::framing(Vec3::ZERO, 0.2),
            color_mode: ColorMode::Filtered,
            visibility: Visibility::default(),
            show_regions: true,
            max_shown: DEFAULT_MAX_SHOWN,
            overlay: None,
            tints: None,
            geometry: Arc::default(),
            key: None,
            mesh_key: None,
            points_key: None,
            candidates_key: None,
            geometry_builds: 0,
            shown: Vec::new(),
            solid: Vec::new(),
            framed_for: None,
            last_rect: None,
            labels: Vec::new(),
            points_text: String::new(),
        }
    }
}

/// A stable colour for a part name (sRGB); functional parts are brighter.
pub fn part_color(name: &str, functional: bool) -> Color32 {
    let hash = name.bytes().fold(0x811c_9dc5u32, |h, b| (h ^ u32::from(b)).wrapping_mul(0x0100_0193));
    let hue = (hash % 360) as f32 / 360.0;
    let (s, v) = if functional { (0.75, 0.95) } else { (0.3, 0.7) };
    egui::ecolor::Hsva::new(hue, s, v, 1.0).into()
}

fn rgba(c: Color32) -> [f32; 4] {
    [f32::from(c.r()) / 255.0, f32::from(c.g()) / 255.0, f32::from(c.b()) / 255.0, 1.0]
}

fn srgba8(c: Color32, alpha: f32) -> [u8; 4] {
    [c.r(), c.g(), c.b(), (alpha.clamp(0.0, 1.0) * 255.0).round() as u8]
}

fn mat4(p: &Pose) -> Mat4 {
    Mat4::from_rotation_translation(p.rotation, p.translation)
}

/// The candidate's colour in the view.
pub fn candidate_color(session: &Session, index: usize, mode: ColorMode, picked: Option<usize>) -> Option<Color32> {
    if picked == Some(index) {
        return Some(colors::PICKED);
    }
    if mode == ColorMode::Raw {
        return Some(colors::RAW);
    }
    if let Some(cloud) = session.cloud() {
        let Some(row) = cloud.rows().get(index) else { return Some(colors::RAW) };
        return Some(if row.pass {
            colors::KEEP
        } else if cloud_fails(row, PointCloudReason::CollisionPoints) {
            colors::DROP
        } else {
            colors::BUFFER
        });
    }
    if session.selected() == Some(index) {
        return Some(colors::BEST);
    }
    let s = session.scored().get(index)?;
    Some(match Bucket::of(s) {
        Bucket::Keep => colors::KEEP,
        Bucket::Buffer => colors::BUFFER,
        Bucket::Drop => colors::DROP,
        Bucket::GeometryFail => colors::GEOMETRY_FAIL,
    })
}

/// `world_from_box` matrices of candidate `index`'s gripper bodies (unit cube → box).
fn gripper_boxes(session: &Session, index: usize) -> Vec<Mat4> {
    let g = &session.grasps()[index];
    let world_from_grasp = mat4(&session.world_from_candidates()) * mat4(&g.pose);
    boxes_at(session.gripper(), world_from_grasp, g.width, g.depth)
}

/// `world_from_box` matrices of `gripper`'s bodies at `world_from_grasp`, opened to `width`, the
/// tips `depth` beyond the grasp origin.
fn boxes_at(gripper: &Gripper, world_from_grasp: Mat4, width: f32, depth: f32) -> Vec<Mat4> {
    gripper
        .boxes(width, depth)
        .iter()
        .map(|b| world_from_grasp * mat4(&b.pose) * Mat4::from_scale(b.half_extents))
        .collect()
}

/// The "U" of `gripper` opened to `width` with the tips `depth` beyond the grasp origin, as a
/// [`GripperInstance`] shape: the fingers on the centre lines of the finger boxes, from the tips
/// to the finger base (the palm's front face), the palm bar joining them there, and the approach
/// stem half a finger length behind it.
pub fn u_shape(gripper: &Gripper, width: f32, depth: f32) -> [f32; 4] {
    let boxes = gripper.boxes(width, depth);
    let body = |b: GripperBody| boxes.iter().find(|x| x.body == b);
    let (Some(finger), Some(palm)) = (body(GripperBody::RightFinger), body(GripperBody::Palm)) else {
        return [width * 0.5, depth, 0.0, -0.05];
    };
    let finger_y = finger.pose.translation.y.abs();
    let tip = finger.pose.translation.z + finger.half_extents.z;
    // The finger base, where the fingers meet the palm's front face.
    let base = finger.pose.translation.z - finger.half_extents.z;
    let palm_front = palm.pose.translation.z + palm.half_extents.z;
    let bar = base.min(palm_front);
    [finger_y, tip, bar, bar - finger.half_extents.z]
}

/// One line instance per candidate of the session, in candidate order.
fn gripper_instances(session: &Session) -> Vec<GripperInstance> {
    let world_from_candidates = mat4(&session.world_from_candidates());
    let gripper = session.gripper();
    session
        .grasps()
        .iter()
        .map(|g| GripperInstance {
            world_from_grasp: (world_from_candidates * mat4(&g.pose)).to_cols_array_2d(),
            shape: u_shape(gripper, g.width, g.depth),
        })
        .collect()
}

/// The candidates the view shows, best first: the top `max_shown` by S among the buckets
/// `visibility` shows; in raw colours, in point-cloud mode or before scoring, the first
/// `max_shown` in candidate order. They are drawn as lines, except those drawn solid (the picked
/// candidate and g*, which are drawn whether shown here or not).
pub fn shown_candidates(session: &Session, mode: ColorMode, visibility: Visibility, max_shown: usize) -> Vec<usize> {
    let n = session.grasps().len();
    let scored = session.scored();
    if mode == ColorMode::Raw || session.is_cloud() || scored.len() != n {
        return (0..n.min(max_shown)).collect();
    }
    let mut shown: Vec<usize> =
        scored.iter().enumerate().filter(|(_, s)| visibility.shows(Bucket::of(s))).map(|(i, _)| i).collect();
    shown.sort_by(|&a, &b| scored[b].score.total_cmp(&scored[a].score).then(a.cmp(&b)));
    shown.truncate(max_shown);
    shown
}

impl View3d {
    /// What the view draws (as of the last frame).
    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    /// The triangles "show regions" draws, with their fields (as of the last frame that drew
    /// regions; empty before).
    pub fn region_triangles(&self) -> &[TintedTriangle] {
        self.tints.as_ref().map_or(&[], |(_, t)| t.as_slice())
    }

    /// The tinted triangles for the session's object and prior, from the cache when neither
    /// changed.
    fn tints_for(&mut self, session: &Session) -> Arc<Vec<TintedTriangle>> {
        let key = TintKey {
            object: std::ptr::from_ref(session.object()) as usize,
            scene: session.scene_name().to_owned(),
            prior: session.prior().compiled.prior().clone(),
        };
        if let Some((k, t)) = &self.tints
            && *k == key
        {
            return Arc::clone(t);
        }
        let t = Arc::new(tinted_triangles(&session.prior().compiled, session.object()));
        self.tints = Some((key, Arc::clone(&t)));
        t
    }

    /// How many times the per-candidate line instances were built (once per candidate set,
    /// gripper and candidate frame; a re-score does not build them).
    pub fn geometry_builds(&self) -> u64 {
        self.geometry_builds
    }

    /// The candidates drawn as lines or solid, best first (as of the last frame): the top
    /// [`View3d::max_shown`] (see [`shown_candidates`]).
    pub fn shown(&self) -> &[usize] {
        &self.shown
    }

    /// The candidates drawn solid (as of the last frame): the picked one and g*.
    pub fn solid(&self) -> &[usize] {
        &self.solid
    }

    /// The object's pose the view draws: the overlay's, else the scene's.
    pub fn world_from_object(&self, session: &Session) -> Pose {
        self.overlay.as_ref().and_then(|o| o.world_from_object).unwrap_or_else(|| session.world_from_object())
    }

    /// Where a world point appears on screen (as of the last frame's camera and rect).
    pub fn project(&self, world: Vec3) -> Option<egui::Pos2> {
        let rect = self.last_rect?;
        let clip_from_world =
            self.camera.clip_from_view(rect.width() / rect.height().max(1.0)) * self.camera.view_from_world();
        let clip = clip_from_world * world.extend(1.0);
        (clip.w > 0.0).then(|| {
            let ndc = clip.truncate() / clip.w;
            egui::pos2(
                rect.left() + (ndc.x + 1.0) * 0.5 * rect.width(),
                rect.top() + (1.0 - ndc.y) * 0.5 * rect.height(),
            )
        })
    }

    /// What the view says about the points it draws (point-cloud mode; empty otherwise).
    pub fn points_drawn_text(&self) -> &str {
        &self.points_text
    }

    /// Where the centre of candidate `index`'s palm appears on screen (as of the last frame).
    pub fn screen_point_of(&self, session: &Session, index: usize) -> Option<egui::Pos2> {
        let g = session.grasps().get(index)?;
        let palm = session.gripper().boxes(g.width, g.depth).into_iter().find(|b| b.body == GripperBody::Palm)?;
        self.project(session.world_from_candidates().transform_point(g.pose.transform_point(palm.pose.translation)))
    }

    fn rebuild(&mut self, session: &Session, picked: Option<usize>) {
        let key = FrameKey {
            generation: session.generation(),
            scene: session.scene_name().to_owned(),
            color_mode: self.color_mode,
            visibility: self.visibility,
            picked,
            show_regions: self.show_regions,
            max_shown: self.max_shown,
            overlay: self.overlay.clone(),
        };
        if self.key.as_ref() == Some(&key) {
            return;
        }
        // The parts are `Arc`s: this copies versions and pointers, not the vectors.
        let mut g = (*self.geometry).clone();
        let world_from_object = self.world_from_object(session);
        let mesh_key = MeshKey {
            scene: session.scene_name().to_owned(),
            object: std::ptr::from_ref(session.object()) as usize,
            cloud: session.is_cloud(),
            world_from_object: mat4(&world_from_object),
            tint: (self.show_regions && !session.is_cloud()).then(|| session.prior().compiled.prior().clone()),
        };
        if self.mesh_key.as_ref() != Some(&mesh_key) {
            g.mesh_version += 1;
            if session.is_cloud() {
                g.triangles = Arc::default();
                self.labels.clear();
            } else {
                let tints = self.show_regions.then(|| self.tints_for(session));
                g.triangles =
                    Arc::new(scene_triangles(session, world_from_object, tints.as_deref().map(Vec::as_slice)));
                self.labels = part_labels(session, world_from_object);
            }
            self.mesh_key = Some(mesh_key);
        }
        let points_key = PointsKey {
            scene: session.scene_name().to_owned(),
            points: session.cloud().map(|c| (c.points().as_ptr() as usize, c.points().len())),
        };
        if self.points_key.as_ref() != Some(&points_key) {
            g.points_version += 1;
            let mut points = Vec::new();
            self.points_text = cloud_points(session, &mut points);
            g.points = Arc::new(points);
            self.points_key = Some(points_key);
        }
        let candidates_key = CandidatesKey::of(session);
        if self.candidates_key.as_ref() != Some(&candidates_key) {
            g.grippers_version += 1;
            g.grippers = Arc::new(gripper_instances(session));
            self.geometry_builds += 1;
            self.candidates_key = Some(candidates_key);
        }

        // Colours: every frame key change, a few bytes per candidate.
        let n = session.grasps().len();
        let mut solid: Vec<usize> = picked.into_iter().chain(session.selected()).filter(|&i| i < n).collect();
        solid.dedup();
        let shown = shown_candidates(session, self.color_mode, self.visibility, self.max_shown);
        let lines = shown.iter().filter(|i| !solid.contains(i)).count();
        let alpha = line_alpha(lines);
        let mut colors = vec![[0u8; 4]; n];
        for &i in shown.iter().filter(|i| !solid.contains(i)) {
            if let Some(c) = candidate_color(session, i, self.color_mode, None) {
                colors[i] = srgba8(c, alpha);
            }
        }
        g.colors_version += 1;
        g.gripper_colors = Arc::new(colors);
        let mut boxes = Vec::new();
        for &i in &solid {
            let Some(color) = candidate_color(session, i, self.color_mode, picked) else { continue };
            boxes.extend(gripper_boxes(session, i).into_iter().map(|world_from_box| BoxInstance {
                world_from_box: world_from_box.to_cols_array_2d(),
                color: rgba(color),
            }));
        }
        if let Some((world_from_grasp, opening)) = self.overlay.as_ref().and_then(|o| o.gripper) {
            let gripper = session.gripper();
            let world_from_grasp = mat4(&world_from_grasp);
            boxes.extend(boxes_at(gripper, world_from_grasp, opening, gripper.tcp_depth).into_iter().map(
                |world_from_box| BoxInstance {
                    world_from_box: world_from_box.to_cols_array_2d(),
                    color: rgba(colors::REPLAY),
                },
            ));
        }
        g.boxes_version += 1;
        g.boxes = Arc::new(boxes);
        self.shown = shown;
        self.solid = solid;
        self.geometry = Arc::new(g);
        self.key = Some(key);
    }

    /// Frames the camera on the object when the scene changed.
    fn frame_scene(&mut self, session: &Session) {
        if self.framed_for.as_deref() == Some(session.scene_name()) {
            return;
        }
        let (centre, radius) = if let Some(cloud) = session.cloud() {
            let (lo, hi) = cloud.bounds();
            ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(0.03) + 0.02)
        } else {
            let aabb = session.object().aabb;
            let w = session.world_from_object();
            let centre = w.transform_point((aabb.mins + aabb.maxs) * 0.5);
            (centre, ((aabb.maxs - aabb.mins).length() * 0.5).max(0.03) + 0.08)
        };
        self.camera = OrbitCamera::framing(centre, radius);
        self.framed_for = Some(session.scene_name().to_owned());
    }

    /// The candidate whose gripper is nearest along the ray through `pos` (in `rect`), among those
    /// drawn in the last frame.
    pub fn pick(&self, session: &Session, rect: egui::Rect, pos: egui::Pos2) -> Option<usize> {
        let aspect = rect.width() / rect.height().max(1.0);
        let clip_from_world = self.camera.clip_from_view(aspect) * self.camera.view_from_world();
        let world_from_clip = clip_from_world.inverse();
        let ndc_x = (pos.x - rect.left()) / rect.width() * 2.0 - 1.0;
        let ndc_y = 1.0 - (pos.y - rect.top()) / rect.height() * 2.0;
        let near = world_from_clip.project_point3(Vec3::new(ndc_x, ndc_y, 0.0));
        let far = world_from_clip.project_point3(Vec3::new(ndc_x, ndc_y, 1.0));
        let dir = (far - near).normalize_or_zero();
        let mut best: Option<(f32, usize)> = None;
        let n = session.grasps().len();
        let drawn = self.shown.iter().chain(&self.solid).copied().filter(|&i| i < n);
        for i in drawn {
            for world_from_box in gripper_boxes(session, i) {
                if let Some(t) = ray_unit_cube(world_from_box, near, dir)
                    && best.is_none_or(|(bt, _)| t < bt)
                {
                    best = Some((t, i));
                }
            }
        }
        best.map(|(_, i)| i)
    }

    /// Draws the view and handles orbit (drag), pan (right/middle drag or shift-drag), zoom
    /// (scroll/pinch) and picking (click). Returns the clicked candidate, if any.
    pub fn ui(
        &mut self,
        ui: &mut egui::Ui,
        session: &Session,
        picked: Option<usize>,
        target_format: Option<egui_wgpu::wgpu::TextureFormat>,
    ) -> Option<usize> {
        self.frame_scene(session);
        let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
        self.last_rect = Some(rect);
        let shift = ui.input(|i| i.modifiers.shift);
        if response.dragged_by(egui::PointerButton::Primary) && !shift {
            self.camera.orbit(response.drag_delta());
        } else if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
            || (response.dragged_by(egui::PointerButton::Primary) && shift)
        {
            self.camera.pan(response.drag_delta(), rect.height());
        }
        if response.hovered() {
            let (scroll, pinch) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            self.camera.zoom(pinch * (scroll * 0.003).exp());
        }
        let mut clicked = None;
        if response.clicked()
            && let Some(pos) = response.interact_pointer_pos()
        {
            clicked = self.pick(session, rect, pos);
        }
        self.rebuild(session, picked);

        let bg = ui.visuals().extreme_bg_color;
        let Some(format) = target_format else {
            ui.painter().rect_filled(rect, 0.0, bg);
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "3D view needs the wgpu renderer",
                egui::FontId::proportional(14.0),
                ui.visuals().weak_text_color(),
            );
            return clicked;
        };
        let ppp = ui.ctx().pixels_per_point();
        let size_px = [(rect.width() * ppp).round() as u32, (rect.height() * ppp).round() as u32];
        let aspect = rect.width() / rect.height().max(1.0);
        let clip_from_world = self.camera.clip_from_view(aspect) * self.camera.view_from_world();
        let light = (self.camera.eye() - self.camera.target).normalize_or(Vec3::Z) + Vec3::new(0.0, 0.0, 0.6);
        let background = rgba(bg);
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            ViewCallback {
                target_format: format,
                geometry: self.geometry.clone(),
                clip_from_world,
                light,
                size_px,
                background,
            },
        ));
        // Part labels, functional parts marked with *.
        for (p, name, functional, color) in &self.labels {
            let clip = clip_from_world * p.extend(1.0);
            if clip.w <= 0.0 {
                continue;
            }
            let ndc = clip.truncate() / clip.w;
            let pos = egui::pos2(
                rect.left() + (ndc.x + 1.0) * 0.5 * rect.width(),
                rect.top() + (1.0 - ndc.y) * 0.5 * rect.height(),
            );
            if rect.contains(pos) {
                let text = if *functional { format!("* {name} (functional)") } else { name.clone() };
                ui.painter().text(pos, egui::Align2::CENTER_CENTER, text, egui::FontId::proportional(12.0), *color);
            }
        }
        if let Some(overlay) = self.overlay.as_ref().filter(|o| !o.label.is_empty()) {
            let at = overlay.gripper.and_then(|(p, _)| self.project(p.translation)).filter(|p| rect.contains(*p));
            let (pos, align) = match at {
                Some(p) => (p + egui::vec2(12.0, -12.0), egui::Align2::LEFT_BOTTOM),
                None => (rect.left_top() + egui::vec2(8.0, 8.0), egui::Align2::LEFT_TOP),
            };
            let font = egui::FontId::proportional(13.0);
            ui.painter().text(pos, align, &overlay.label, font, colors::REPLAY);
        }
        clicked
    }
}

/// The points of the session's cloud as small boxes (every k-th above [`MAX_DRAWN_POINTS`]) into
/// `out`; returns what the view says about them (empty outside point-cloud mode).
fn cloud_points(session: &Session, out: &mut Vec<BoxInstance>) -> String {
    out.clear();
    let Some(cloud) = session.cloud() else { return String::new() };
    let points = cloud.points();
    let step = points.len().div_ceil(MAX_DRAWN_POINTS).max(1);
    let (lo, hi) = cloud.bounds();
    let half = ((hi - lo).length() * 0.0015).clamp(0.0004, 0.01);
    let color = rgba(colors::POINT);
    out.extend(points.iter().step_by(step).map(|p| BoxInstance {
        world_from_box: (Mat4::from_translation(*p) * Mat4::from_scale(Vec3::splat(half))).to_cols_array_2d(),
        color,
    }));
    if step > 1 {
        format!("drawing every {step}th point: {} of {} (the checks use all)", out.len(), points.len())
    } else {
        format!("{} points drawn", points.len())
    }
}

/// `base` tinted towards `tint` (a region colour): mostly the tint, with a little of the part
/// colour left so parts stay apart.
fn tinted(base: [f32; 4], tint: Color32) -> [f32; 4] {
    let t = rgba(tint);
    [0.3 * base[0] + 0.7 * t[0], 0.3 * base[1] + 0.7 * t[1], 0.3 * base[2] + 0.7 * t[2], 1.0]
}

/// Object triangles (shaded by part; with `tinted`, those triangles instead, tinted by their
/// field, see [`tinted_triangles`]) at `world_from_object`, and the table, world frame.
fn scene_triangles(session: &Session, world_from_object: Pose, tints: Option<&[TintedTriangle]>) -> Vec<MeshVertex> {
    let object = session.object();
    let mut out = Vec::new();
    let mut push = |corners: [Vec3; 3], color: [f32; 4]| {
        let p = corners.map(|v| world_from_object.transform_point(v));
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or(Vec3::Z);
        for v in p {
            out.push(MeshVertex { position: v.into(), normal: n.into(), color });
        }
    };
    let part_rgba = |k: usize| rgba(part_color(object.part_name(k), object.is_functional_index(k)));
    match tints {
        Some(tints) => {
            for t in tints {
                let base = part_rgba(t.part);
                push(t.corners, t.field.map_or(base, |f| tinted(base, field_color(f))));
            }
        }
        None => {
            for (piece, mesh) in object.pieces.iter().zip(object.surfaces.iter()) {
                let color = part_rgba(piece.part);
                for t in &mesh.triangles {
                    push(t.map(|k| mesh.vertices[k as usize]), color);
                }
            }
        }
    }
    if let Some(table) = session.scene().table {
        let aabb = object.aabb;
        let c = world_from_object.transform_point((aabb.mins + aabb.maxs) * 0.5);
        let r = ((aabb.maxs - aabb.mins).length() * 2.0).max(0.3);
        let z = table.height - 1e-4;
        let corners = [
            Vec3::new(c.x - r, c.y - r, z),
            Vec3::new(c.x + r, c.y - r, z),
            Vec3::new(c.x + r, c.y + r, z),
            Vec3::new(c.x - r, c.y + r, z),
        ];
        let color = [0.55, 0.5, 0.45, 1.0];
        for k in [0, 1, 2, 0, 2, 3] {
            out.push(MeshVertex { position: corners[k].into(), normal: [0.0, 0.0, 1.0], color });
        }
    }
    out
}

fn part_labels(session: &Session, w: Pose) -> Vec<(Vec3, String, bool, Color32)> {
    let object = session.object();
    object
        .parts()
        .iter()
        .enumerate()
        .filter_map(|(k, name)| {
            let pieces: Vec<_> = object.pieces.iter().filter(|p| p.part == k).collect();
            if pieces.is_empty() {
                return None;
            }
            let centre = pieces.iter().map(|p| (p.aabb.mins + p.aabb.maxs) * 0.5).sum::<Vec3>() / pieces.len() as f32;
            let functional = object.is_functional_index(k);
            let color = if functional { Color32::from_rgb(255, 230, 120) } else { Color32::from_gray(230) };
            Some((w.transform_point(centre), name.clone(), functional, color))
        })
        .collect()
}

/// Distance along `dir` at which the ray from `origin` enters the box `world_from_box` · [−1, 1]³.
fn ray_unit_cube(world_from_box: Mat4, origin: Vec3, dir: Vec3) -> Option<f32> {
    let box_from_world = world_from_box.inverse();
    let o = box_from_world.transform_point3(origin);
    let d = box_from_world.transform_vector3(dir);
    let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k].abs() > 1.0 {
                return None;
            }
            continue;
        }
        let (a, b) = ((-1.0 - o[k]) / d[k], (1.0 - o[k]) / d[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    // `t` is in box units along the transformed ray, which is proportional to world distance
    // for the same direction, and the same for every box only up to scale: use world distance.
    (t0 <= t1 && t1 >= 0.0).then(|| (world_from_box.transform_point3(o + d * t0.max(0.0)) - origin).length())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_through_a_box_hits_it_at_its_face() {
        let world_from_box = Mat4::from_translation(Vec3::new(0.0, 0.0, 5.0)) * Mat4::from_scale(Vec3::splat(0.5));
        let t = ray_unit_cube(world_from_box, Vec3::ZERO, Vec3::Z).unwrap();
        assert!((t - 4.5).abs() < 1e-4, "entered at {t}, expected 4.5");
        assert!(ray_unit_cube(world_from_box, Vec3::new(2.0, 0.0, 0.0), Vec3::Z).is_none(), "missed ray hit");
    }

    #[test]
    fn the_lines_fade_as_more_are_shown() {
        assert_eq!(line_alpha(0), 1.0);
        assert_eq!(line_alpha(10), 1.0, "a few lines are not opaque");
        let alphas: Vec<f32> = [40, 100, 200, 1000, 10_000].map(line_alpha).to_vec();
        assert!(alphas.windows(2).all(|w| w[1] <= w[0]), "alpha rises with the number shown: {alphas:?}");
        assert!(alphas[2] < 0.6 && alphas[4] >= 0.25, "{alphas:?}");
    }

    #[test]
    fn the_u_follows_each_presets_fingers_and_opening() {
        for name in gtpfa::gripper::PRESETS {
            let gripper = Gripper::preset(name).unwrap();
            for (width, depth) in [(0.02, 0.01), (0.06, 0.03)] {
                let [finger_y, tip, bar, stem] = u_shape(&gripper, width, depth);
                let f = gripper.finger;
                assert!((finger_y - (width * 0.5 + f.thickness * 0.5)).abs() < 1e-6, "{name}: finger at {finger_y}");
                assert!((tip - depth).abs() < 1e-6, "{name}: tips at z = {tip}, not the depth {depth}");
                assert!((tip - bar - f.length).abs() < 1e-6, "{name}: fingers {} long, not {}", tip - bar, f.length);
                assert!(stem < bar, "{name}: the stem does not point back from the palm");
            }
        }
    }

    #[test]
    fn orbit_keeps_the_distance() {
        let mut c = OrbitCamera::framing(Vec3::new(0.1, 0.0, 0.0), 0.2);
        let d = c.distance;
        c.orbit(Vec2::new(40.0, -20.0));
        assert!(((c.eye() - c.target).length() - d).abs() < 1e-4);
        c.zoom(2.0);
        assert!((c.distance - d / 2.0).abs() < 1e-5);
    }
}
