#![allow(clippy::unwrap_used)]
//! The Set-of-Mark image: size, part colours, and mark numbers where the camera maths puts them.

use gtpfa::camera::{Camera, Projection, View};
use gtpfa::check::{CheckConfig, GraspReport, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::math::Vec3;
use gtpfa::palette::part_colour;
use gtpfa::prior::{MarkOptions, MarkTable, choose_marks};
use gtpfa::sampler::AntipodalSampler;
use gtpfa::som::{self, SomOptions, SomScene};
use gtpfa::task::Task;
use tiny_skia::Pixmap;

struct Fixture {
    task: Task,
    gripper: Gripper,
    grasps: Vec<Grasp>,
    reports: Vec<GraspReport>,
    marks: MarkTable,
}

fn fixture(name: &str) -> Fixture {
    let task = gtpfa::assets::task(name).unwrap();
    let gripper = Gripper::panda();
    let model = task.target_object().model.clone();
    let grasps = AntipodalSampler::new(&model, &gripper).sample(600, 3);
    let reports = check_grasps(&task.scene, task.target, &gripper, &grasps, &CheckConfig::default());
    let marks = choose_marks(&model, &grasps, Some(&reports), &MarkOptions { count: 8, ..Default::default() }).unwrap();
    assert!(marks.marks.len() >= 3, "{name}: too few passing candidates to mark ({})", marks.marks.len());
    Fixture { task, gripper, grasps, reports, marks }
}

fn scene<'a>(f: &'a Fixture, marks: &'a MarkTable) -> SomScene<'a> {
    let placed = f.task.target_object();
    SomScene::new(&placed.model, placed.world_from_object, &f.gripper, &f.grasps, marks)
        .with_table(f.task.scene.table)
        .with_reports(&f.reports)
}

/// The camera maths of the module docs, written out again.
fn project(cam: &Camera, p: Vec3) -> [f32; 2] {
    let eye = Vec3::from(cam.eye);
    let forward = (Vec3::from(cam.target) - eye).normalize();
    let right = forward.cross(Vec3::from(cam.up)).normalize();
    let up = right.cross(forward);
    let d = p - eye;
    let (w2, h2) = (cam.width as f32 / 2.0, cam.height as f32 / 2.0);
    match cam.projection {
        Projection::Orthographic { pixels_per_metre } => {
            [w2 + pixels_per_metre * d.dot(right), h2 - pixels_per_metre * d.dot(up)]
        }
        Projection::Perspective { focal_px } => {
            let z = d.dot(forward);
            [w2 + focal_px * d.dot(right) / z, h2 - focal_px * d.dot(up) / z]
        }
    }
}

fn rgb(p: &Pixmap, x: i64, y: i64) -> Option<[u8; 3]> {
    let c = p.pixel(u32::try_from(x).ok()?, u32::try_from(y).ok()?)?;
    Some([c.red(), c.green(), c.blue()])
}

/// (white, dark) pixel counts in a disc.
fn label_counts(p: &Pixmap, at: [f32; 2], r: i64) -> (usize, usize) {
    let (cx, cy) = (at[0].round() as i64, at[1].round() as i64);
    let (mut white, mut dark) = (0, 0);
    for y in cy - r..=cy + r {
        for x in cx - r..=cx + r {
            if (x - cx).pow(2) + (y - cy).pow(2) > r * r {
                continue;
            }
            if let Some(c) = rgb(p, x, y) {
                white += usize::from(c.iter().all(|v| *v >= 252));
                dark += usize::from(c.iter().all(|v| *v <= 60));
            }
        }
    }
    (white, dark)
}

/// Pixels whose colour is `base` scaled by a shade in [0.4, 1] (within 3 levels per channel).
fn shaded_pixels(p: &Pixmap, base: [u8; 3]) -> usize {
    let b = base.map(f32::from);
    let bb: f32 = b.iter().map(|v| v * v).sum();
    p.pixels()
        .iter()
        .filter(|c| {
            let c = [c.red(), c.green(), c.blue()].map(f32::from);
            let k = (c[0] * b[0] + c[1] * b[1] + c[2] * b[2]) / bb;
            (0.4..=1.01).contains(&k) && (0..3).all(|i| (c[i] - k * b[i]).abs() <= 3.0)
        })
        .count()
}

#[test]
fn pull_cube_tool_image_has_size_part_colours_and_numbered_marks() {
    let f = fixture("pull-cube-tool");
    let image = som::render(&scene(&f, &f.marks), &SomOptions::default()).unwrap();
    assert!(image.png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let px = Pixmap::decode_png(&image.png).unwrap();
    assert_eq!((px.width(), px.height()), (768, 576), "default image size");

    let model = &f.task.target_object().model;
    for (k, part) in model.parts().iter().enumerate() {
        let (name, base) = part_colour(k);
        let n = shaded_pixels(&px, base);
        assert!(n > 300, "part `{part}` ({name} {base:?}) covers only {n} pixels");
    }

    let wfo = f.task.target_object().world_from_object;
    for m in &f.marks.marks {
        let centre_world = wfo.transform_point(f.grasps[m.candidate].centre());
        let at = project(&image.camera, centre_world);
        let reported = image.mark_pixels[&m.id];
        assert!(
            (at[0] - reported[0]).abs() < 0.05 && (at[1] - reported[1]).abs() < 0.05,
            "mark {}: test projects to {at:?}, renderer reports {reported:?}",
            m.id
        );
        let (white, dark) = label_counts(&px, at, 9);
        assert!(
            white >= 40 && dark >= 12,
            "mark {} at {at:?}: label not found ({white} white, {dark} dark pixels)",
            m.id
        );
    }

    // The same camera without marks: no label discs at those places.
    let none = MarkTable::default();
    let bare = SomOptions { camera: Some(image.camera), ..SomOptions::default() };
    let plain = Pixmap::decode_png(&som::render_png(&scene(&f, &none), &bare).unwrap()).unwrap();
    for m in &f.marks.marks {
        let at = image.mark_pixels[&m.id];
        let (white, _) = label_counts(&plain, at, 9);
        assert!(white < 40, "without marks, {white} white pixels at mark {}'s place {at:?}", m.id);
    }
}

#[test]
fn rendering_is_deterministic() {
    let f = fixture("poke-cube");
    let a = som::render_png(&scene(&f, &f.marks), &SomOptions::default()).unwrap();
    let b = som::render_png(&scene(&f, &f.marks), &SomOptions::default()).unwrap();
    assert_eq!(a, b, "two renders of the same scene differ");
}

#[test]
fn perspective_view_puts_marks_where_the_pinhole_maths_does() {
    let f = fixture("lift-peg-upright");
    let options = SomOptions {
        width: 640,
        height: 480,
        view: View { azimuth_deg: 30.0, elevation_deg: 55.0, fov_y_deg: Some(45.0), ..View::default() },
        ..SomOptions::default()
    };
    let image = som::render(&scene(&f, &f.marks), &options).unwrap();
    assert!(matches!(image.camera.projection, Projection::Perspective { .. }));
    let px = Pixmap::decode_png(&image.png).unwrap();
    assert_eq!((px.width(), px.height()), (640, 480));
    let wfo = f.task.target_object().world_from_object;
    for m in &f.marks.marks {
        let at = project(&image.camera, wfo.transform_point(f.grasps[m.candidate].centre()));
        assert!(
            (0.0..640.0).contains(&at[0]) && (0.0..480.0).contains(&at[1]),
            "mark {} outside the image: {at:?}",
            m.id
        );
        let (white, dark) = label_counts(&px, at, 9);
        assert!(white >= 40 && dark >= 12, "mark {} at {at:?}: {white} white, {dark} dark", m.id);
    }
}

#[test]
fn functional_parts_are_hatched() {
    let f = fixture("pull-cube-tool");
    let image = som::render(&scene(&f, &MarkTable::default()), &SomOptions::default()).unwrap();
    let px = Pixmap::decode_png(&image.png).unwrap();
    // The hook's face pointing up, seen from above: its centre on the top face.
    let wfo = f.task.target_object().world_from_object;
    let top = wfo.transform_point(Vec3::new(0.175, 0.0625, 0.025));
    let at = project(&image.camera, top);
    let (_, base) = part_colour(f.task.target_object().model.part_index("hook").unwrap());
    let (mut plain, mut striped) = (0, 0);
    for dy in -6..=6 {
        for dx in -6..=6 {
            let Some(c) = rgb(&px, at[0] as i64 + dx, at[1] as i64 + dy) else { continue };
            let lum = |c: [u8; 3]| c.iter().map(|v| u32::from(*v)).sum::<u32>();
            if lum(c) * 10 < lum(base) * 7 {
                striped += 1;
            } else {
                plain += 1;
            }
        }
    }
    assert!(striped > 10 && plain > 10, "hook top at {at:?}: {striped} dark stripe pixels, {plain} plain");
}

#[test]
fn bad_sizes_and_marks_are_errors_not_panics() {
    let f = fixture("pick-cube");
    let e = som::render(&scene(&f, &f.marks), &SomOptions { width: 0, ..SomOptions::default() }).unwrap_err();
    assert!(e.to_string().contains("16..=4096"), "{e}");
    let mut bad = f.marks.clone();
    bad.marks[0].candidate = f.grasps.len() + 5;
    let e = som::render(&scene(&f, &bad), &SomOptions::default()).unwrap_err();
    assert!(e.to_string().contains("refers to candidate"), "{e}");
    let view = View { elevation_deg: 120.0, ..View::default() };
    let e = som::render(&scene(&f, &f.marks), &SomOptions { view, ..SomOptions::default() }).unwrap_err();
    assert!(e.to_string().contains("elevation"), "{e}");
    let e = Camera::fit(&View::default(), &[], 100, 100).unwrap_err();
    assert!(e.to_string().contains("nothing"), "{e}");
}

#[test]
fn straight_down_view_works() {
    let f = fixture("push-cube");
    let options = SomOptions { view: View { elevation_deg: 90.0, ..View::default() }, ..SomOptions::default() };
    let image = som::render(&scene(&f, &f.marks), &options).unwrap();
    let px = Pixmap::decode_png(&image.png).unwrap();
    let (_, base) = part_colour(0);
    assert!(shaded_pixels(&px, base) > 300, "the cube is not visible from straight above");
}
