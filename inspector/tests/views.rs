//! The inspector's views driven natively with egui_kittest, rendered with wgpu on the software
//! adapter (lavapipe) for the snapshots.

use egui_kittest::kittest::{NodeT as _, Queryable as _};
use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};
use egui_kittest::{Harness, SnapshotOptions};
use gtpfa_inspector::Inspector;
use gtpfa_inspector::view3d::colors;

const SIZE: [f32; 2] = [1280.0, 800.0];

/// A harness around an inspector on `task` with `n` sampled candidates, with the 3D view.
fn harness(task: &str, n: usize) -> Harness<'static, Inspector> {
    let render_state = create_render_state(default_wgpu_setup(), egui_wgpu::RendererOptions::PREDICTABLE);
    let inspector = Inspector::new(task, n, Some(render_state.target_format)).expect("the built-in task loads");
    let mut h = Harness::builder()
        .with_size(SIZE)
        .renderer(WgpuTestRenderer::from_render_state(render_state))
        .build_ui_state(|ui, inspector: &mut Inspector| inspector.ui(ui), inspector);
    h.run();
    h
}

fn picked_boxes(inspector: &Inspector) -> usize {
    let white = [1.0, 1.0, 1.0, 1.0];
    inspector.view.geometry().boxes.iter().filter(|b| b.color == white).count()
}

#[test]
fn selecting_a_row_selects_its_gripper() {
    let mut h = harness("pick-cube", 200);
    let ranked = h.state().session.ranked();
    assert!(ranked.len() > 2, "too few eligible candidates to pick from: {}", ranked.len());
    let second = ranked[1];
    assert_eq!(h.state().picked, None);
    assert_eq!(picked_boxes(h.state()), 0, "a gripper is drawn as picked before any pick");

    h.get_by_label(&format!("#{second}")).click();
    h.run();

    assert_eq!(h.state().picked, Some(second), "clicking row #{second} did not pick candidate {second}");
    let boxes = h.state().session.gripper().boxes(0.04, 0.02).len();
    assert_eq!(
        picked_boxes(h.state()),
        boxes,
        "the picked candidate's {boxes} gripper boxes are not all drawn in the picked colour"
    );
    let _ = colors::PICKED;
    h.snapshot_options("inspector_row_picked", &SnapshotOptions::new().threshold(2.0).max_failed_pixels(2000));
}

#[test]
fn clicking_a_gripper_selects_its_row() {
    let mut h = harness("pick-cube", 60);
    let best = h.state().session.selected().unwrap();
    let target = h.state().view.screen_point_of(&h.state().session, best).expect("g* is off screen");
    h.hover_at(target);
    h.run();
    h.drag_at(target);
    h.run();
    h.event(egui::Event::PointerButton {
        pos: target,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: egui::Modifiers::NONE,
    });
    // The pick opens the candidate's details, which take a few frames to settle.
    h.run_steps(8);
    let picked = h.state().picked.expect("a click on a gripper picked nothing");
    // Grippers overlap; the nearest one under the pointer wins, which is g* or one in front of it.
    assert!(picked < h.state().session.grasps().len());
    assert!(h.state().table.rows().contains(&picked), "the picked candidate {picked} is not a row of the table");
}

#[test]
fn toggling_a_rule_changes_the_counts() {
    let mut h = harness("pick-cube", 300);
    let before = h.state().session.counts();
    // The first rule that dropped something.
    let (index, label) = {
        let s = &h.state().session;
        let (index, (rule, on)) = s
            .rules()
            .enumerate()
            .find(|(_, (r, _))| s.reasons().contains_key(r.code()))
            .expect("no rule of the built-in prior dropped a candidate");
        assert!(on, "rules start enabled");
        (index, gtpfa_inspector::panels::rule_label(rule))
    };

    h.get_by_label(&label).click();
    h.run();

    let after = h.state().session.counts();
    assert_eq!(after.total, before.total);
    assert!(
        after.drop < before.drop && after.eligible() > before.eligible(),
        "turning `{label}` off should keep candidates it dropped: before {before:?}, after {after:?}"
    );
    assert!(!h.state().session.rules().nth(index).unwrap().1, "the toggle did not turn the rule off");

    h.get_by_label(&label).click();
    h.run();
    assert_eq!(h.state().session.counts(), before, "turning `{label}` back on did not restore the counts");
}

#[test]
fn moving_lambda_rescores_without_changing_counts() {
    let mut h = harness("pull-cube-tool", 300);
    let counts = h.state().session.counts();
    let before: Vec<f32> = h.state().session.scored().iter().map(|s| s.score).collect();
    h.state_mut().session.set_weights(gtpfa::pipeline::SelectionWeights { lambda: 3.0, beta: 1.0 });
    h.run();
    let after: Vec<f32> = h.state().session.scored().iter().map(|s| s.score).collect();
    assert_eq!(h.state().session.counts(), counts, "λ changed which candidates are kept");
    assert_ne!(before, after, "λ = 3 did not change any score");
}

#[test]
fn a_bad_file_shows_a_message_and_keeps_the_candidates() {
    let mut h = harness("pull-cube-tool", 100);
    let before = h.state().session.counts();
    let e = h.state_mut().open_file("grasps.npy", b"\x93NUMPY garbage").unwrap_err();
    h.run();
    assert!(e.to_string().contains("grasps.npy"), "{e}");
    h.get_by_label_contains("grasps.npy: bad GraspNet .npy");
    assert_eq!(h.state().session.counts(), before);
}

#[test]
fn snapshot_of_the_filtered_view() {
    let mut h = harness("pull-cube-tool", 300);
    h.snapshot_options("inspector_pull_cube_tool", &SnapshotOptions::new().threshold(2.0).max_failed_pixels(2000));
}

/// A text PCD of `points`.
fn pcd(points: &[[f32; 3]]) -> Vec<u8> {
    let n = points.len();
    let mut out = format!(
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\n\
         VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
    );
    for p in points {
        out.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
    }
    out.into_bytes()
}

/// Twelve points between the fingers of a 4 cm grasp centred at (`x`, 0, 0), identity rotation.
fn between_fingers(x: f32) -> Vec<[f32; 3]> {
    (0..12)
        .map(|k| [x + 0.001 * (k % 3) as f32, 0.003 * (k % 4) as f32 - 0.005, 0.002 * (k % 5) as f32 - 0.004])
        .collect()
}

#[test]
fn a_point_cloud_classifies_the_candidates_and_a_task_leaves_the_mode() {
    use gtpfa::cloud_check::PointCloudReason;
    use gtpfa::grasp::Grasp;
    use gtpfa::math::{Pose, Vec3};

    let mut h = harness("pick-cube", 50);
    // Grasp 0 passes (12 points between its fingers); grasp 1 has them too and a point in its
    // left finger; grasp 2 has only 3 between its fingers; grasp 3 a point in its left finger and
    // none between.
    let mut points = between_fingers(0.0);
    points.extend(between_fingers(0.3));
    points.push([0.3, -0.025, 0.0]);
    points.extend(between_fingers(0.6).into_iter().take(3));
    points.push([0.9, -0.025, 0.0]);
    let at = |x: f32| Grasp::new(Pose::from_translation(Vec3::new(x, 0.0, 0.0)), 0.04);
    let grasps = [at(0.0), at(0.3), at(0.6), at(0.9)];

    let kind = h.state_mut().open_file("scene.pcd", &pcd(&points)).expect("the cloud opens");
    assert_eq!(kind, gtpfa_inspector::FileKind::Points);
    h.run();
    assert!(h.state().session.is_cloud());
    assert!(h.state().session.grasps().is_empty(), "the sampled candidates were kept in point-cloud mode");
    assert!(h.get_by_label("Sample").accesskit_node().is_disabled(), "sampling is offered in point-cloud mode");
    let kind = h.state_mut().open_file("grasps.npy", &gtpfa::io::npy::write_graspnet_npy(&grasps)).unwrap();
    assert_eq!(kind, gtpfa_inspector::FileKind::Candidates, "an N×17 .npy is candidates");
    h.run();

    // The same decisions as `gtpfa check --points` (graspnet-eval, no crop).
    let rule = gtpfa_inspector::session::cloud_rule();
    let pts: Vec<Vec3> = points.iter().map(|p| Vec3::from(*p)).collect();
    let checker = gtpfa::pointcloud::PointCloudChecker::new(&pts, &rule).unwrap();
    let expected = gtpfa::cloud_check::rows(&checker.check(&grasps).unwrap());
    let cloud = h.state().session.cloud().expect("still in point-cloud mode");
    assert_eq!(cloud.rows(), expected.as_slice());
    let verdicts: Vec<Vec<PointCloudReason>> = cloud.rows().iter().map(|r| r.reasons.clone()).collect();
    use PointCloudReason::{CollisionPoints, Empty};
    assert_eq!(verdicts, vec![vec![], vec![CollisionPoints], vec![Empty], vec![CollisionPoints, Empty]]);
    let s = cloud.summary();
    assert_eq!((s.total, s.passed), (4, 1));
    assert_eq!(s.reason_counts.get(&CollisionPoints), Some(&2));
    assert_eq!(s.reason_counts.get(&Empty), Some(&2));
    h.get_by_label("pass 1");
    h.get_by_label("collision_points 2");
    h.get_by_label("empty 2");
    assert_eq!(h.state().table.rows(), &[0, 1, 2, 3]);

    // Points drawn, grippers coloured by verdict: pass green, collision red, empty-only orange.
    let geometry = h.state().view.geometry();
    assert_eq!(geometry.points.len(), points.len());
    assert!(geometry.triangles.is_empty(), "the object is drawn in point-cloud mode");
    let per = h.state().session.gripper().boxes(0.04, 0.02).len();
    let rgba = |c: egui::Color32| [f32::from(c.r()) / 255.0, f32::from(c.g()) / 255.0, f32::from(c.b()) / 255.0, 1.0];
    let count = |c: egui::Color32| geometry.boxes.iter().filter(|b| b.color == rgba(c)).count();
    assert_eq!((count(colors::KEEP), count(colors::DROP), count(colors::BUFFER)), (per, 2 * per, per));
    h.snapshot_options("inspector_point_cloud", &SnapshotOptions::new().threshold(2.0).max_failed_pixels(2000));

    h.state_mut().load_task("pick-cube").unwrap();
    h.run();
    assert!(!h.state().session.is_cloud(), "a task did not leave point-cloud mode");
    assert!(h.state().view.geometry().points.is_empty(), "the points are still drawn");
    assert_eq!(h.state().session.counts().total, 50, "the task's candidates were not sampled and checked");
    assert!(!h.get_by_label("Sample").accesskit_node().is_disabled());
}

#[test]
fn the_prior_panel_explains_the_grounding() {
    let mut h = harness("pull-cube-tool", 40);
    let explain = h.state().session.prior().explain();
    let forbidden = explain.lines().find(|l| l.starts_with("forbidden:")).expect("no forbidden line").to_owned();
    assert!(forbidden.contains("part `hook`"), "{forbidden}");
    // The panel shows the explanation's lines as they are (the text of `gtpfa filter --explain`).
    h.get_by_label(&forbidden);
    assert_eq!(gtpfa_inspector::panels::explanation_lines(&h.state().session).join("\n") + "\n", explain);

    // A reply with words that ground to nothing: its line says so and the warning is shown.
    let reply = "preferred_grasp_region: the rear half of the handle\n\
                 forbidden_grasp_region: the hook, and the flux capacitor\n\
                 optional_buffer_region: none\ngeometric_rule: none\nexplanation: test\n";
    h.state_mut().open_file("reply.txt", reply.as_bytes()).expect("the reply grounds");
    h.run();
    let explain = h.state().session.prior().explain();
    let forbidden = explain.lines().find(|l| l.starts_with("forbidden:")).unwrap().to_owned();
    assert!(forbidden.contains("flux capacitor"), "{forbidden}");
    h.get_by_label(&forbidden);
    let warning = h.state().session.prior().warnings.iter().find(|w| w.contains("flux capacitor")).cloned();
    let warning = warning.expect("no warning for the words that ground to nothing");
    h.get_by_label(&format!("warning: {warning}"));
}

#[test]
fn show_regions_tints_the_object_by_the_prior() {
    use gtpfa_inspector::view3d::RegionField;
    let field_of = |h: &Harness<'static, Inspector>, part: &str| -> Vec<Option<RegionField>> {
        let k = h.state().session.object().part_index(part).unwrap();
        h.state().view.region_triangles().iter().filter(|t| t.part == k).map(|t| t.field).collect()
    };
    let mut h = harness("pull-cube-tool", 40);
    // The built-in prior forbids the hook and the hook root and prefers the rear 75 % of the
    // handle, with a 1 cm buffer around the forbidden parts.
    let hook = field_of(&h, "hook");
    assert!(!hook.is_empty() && hook.iter().all(|f| *f == Some(RegionField::Forbidden)), "{:?}", hook.first());
    let handle = field_of(&h, "handle");
    let n = |v: &[Option<RegionField>], f| v.iter().filter(|x| **x == Some(f)).count();
    assert!(n(&handle, RegionField::Preferred) > handle.len() / 2, "the handle's rear is not preferred");
    assert!(n(&handle, RegionField::Buffer) > 0, "no buffer band on the handle next to the hook root");
    // The large faces of the box parts are split, so an interval of the handle shows.
    let handle_mesh_triangles = {
        let o = h.state().session.object();
        let k = o.part_index("handle").unwrap();
        o.pieces
            .iter()
            .zip(o.surfaces.iter())
            .filter(|(p, _)| p.part == k)
            .map(|(_, m)| m.triangles.len())
            .sum::<usize>()
    };
    assert!(handle.len() > 4 * handle_mesh_triangles, "{} tinted triangles", handle.len());

    let rgb = |c: egui::Color32| [f32::from(c.r()) / 255.0, f32::from(c.g()) / 255.0, f32::from(c.b()) / 255.0];
    let red = rgb(gtpfa_inspector::view3d::field_color(RegionField::Forbidden));
    let reddish = |v: &[f32; 4]| (0..3).all(|i| (v[i] - red[i]).abs() < 0.3);
    let count_red = |h: &Harness<'static, Inspector>| {
        h.state().view.geometry().triangles.iter().filter(|v| reddish(&v.color)).count()
    };
    let tinted = count_red(&h);
    assert!(tinted >= 3, "no triangle is drawn red");

    // Off: the part colours only.
    h.get_by_label("show regions").click();
    h.run();
    assert!(!h.state().view.show_regions);
    let after = count_red(&h);
    assert!(after < tinted / 4, "turning the regions off left {after} red vertices of {tinted}");

    // On again, with another prior: the tint follows the prior.
    h.get_by_label("show regions").click();
    h.run();
    let reply = "preferred_grasp_region: the hook\nforbidden_grasp_region: the handle\n\
                 optional_buffer_region: none\ngeometric_rule: none\nexplanation: test\n";
    h.state_mut().open_file("swap.txt", reply.as_bytes()).unwrap();
    h.run();
    assert!(h.state().view.show_regions, "the second click did not turn the regions on");
    let hook = field_of(&h, "hook");
    assert!(hook.iter().all(|f| *f == Some(RegionField::Preferred)), "{:?}", &hook[..3]);
    let handle = field_of(&h, "handle");
    assert!(handle.iter().all(|f| *f == Some(RegionField::Forbidden)), "{:?}", &handle[..3]);
}
