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
    boxes_of(inspector, colors::PICKED)
}

fn rgba(c: egui::Color32) -> [f32; 4] {
    [f32::from(c.r()) / 255.0, f32::from(c.g()) / 255.0, f32::from(c.b()) / 255.0, 1.0]
}

/// How many solid boxes are drawn in colour `c`.
fn boxes_of(inspector: &Inspector, c: egui::Color32) -> usize {
    inspector.view.geometry().boxes.iter().filter(|b| b.color == rgba(c)).count()
}

/// The candidates drawn as lines, in candidate order.
fn line_candidates(inspector: &Inspector) -> Vec<usize> {
    inspector.view.geometry().visible_grippers()
}

/// The top `n` candidates by S among the buckets shown by default (kept, buffer, dropped),
/// computed here from the session's scores, not by the view.
fn expected_top(session: &gtpfa_inspector::session::Session, n: usize) -> Vec<usize> {
    use gtpfa::pipeline::Bucket;
    let scored = session.scored();
    let mut v: Vec<(f32, usize)> =
        scored.iter().filter(|s| Bucket::of(s) != Bucket::GeometryFail).map(|s| (s.score, s.index)).collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut top: Vec<usize> = v.into_iter().take(n).map(|(_, i)| i).collect();
    top.sort_unstable();
    top
}

/// The mean of the object's triangle vertices (the table's two triangles, drawn last, left out).
fn object_centroid(inspector: &Inspector) -> glam::Vec3 {
    let t = &inspector.view.geometry().triangles;
    let object = &t[..t.len() - 6];
    object.iter().map(|v| glam::Vec3::from(v.position)).sum::<glam::Vec3>() / object.len() as f32
}

#[test]
fn selecting_a_row_selects_its_gripper() {
    let mut h = harness("pick-cube", 200);
    let ranked = h.state().session.ranked().to_vec();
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
    assert!(!line_candidates(h.state()).contains(&second), "the picked candidate is also drawn as lines");
    assert_eq!(h.state().view.solid(), &[second, ranked[0]], "the picked one and g* are not the solid ones");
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
    assert_eq!(geometry.grippers.len(), 4, "not one line gripper per candidate");
    assert!(geometry.boxes.is_empty(), "a gripper is drawn solid with nothing picked");
    let count = |c: egui::Color32| {
        let colors = &geometry.gripper_colors;
        colors.iter().filter(|k| k[3] > 0 && k[..3] == [c.r(), c.g(), c.b()]).count()
    };
    assert_eq!((count(colors::KEEP), count(colors::DROP), count(colors::BUFFER)), (1, 2, 1));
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

#[test]
fn show_n_draws_the_top_n_by_s_as_lines_and_g_star_solid() {
    let mut h = harness("pull-cube-tool", 300);
    let n = 25;
    h.state_mut().view.max_shown = n;
    h.run();
    let best = h.state().session.selected().expect("no g*");
    let expected = expected_top(&h.state().session, n);
    assert!(expected.contains(&best), "g* is not among the top {n} by S");
    let lines = line_candidates(h.state());
    let mut drawn = lines.clone();
    drawn.push(best);
    drawn.sort_unstable();
    assert_eq!(drawn, expected, "the lines and g* are not the top {n} by S");
    assert_eq!(lines.len(), n - 1, "{} candidates drawn as lines, expected {n} minus g*", lines.len());
    let per = h.state().session.gripper().boxes(0.04, 0.02).len();
    assert_eq!(boxes_of(h.state(), colors::BEST), per, "g*'s {per} boxes are not drawn solid in its colour");
    assert_eq!(h.state().view.geometry().boxes.len(), per, "more than g* is drawn solid");
    let alpha = h.state().view.geometry().gripper_colors[lines[0]][3];
    let want = (gtpfa_inspector::view3d::line_alpha(n - 1) * 255.0).round() as u8;
    assert_eq!(alpha, want, "the lines' alpha does not follow the number shown");

    // Dropped ones hidden: the top n among kept and buffer.
    h.state_mut().view.visibility.drop = false;
    h.run();
    let s = &h.state().session;
    let dropped = |i: &usize| gtpfa::pipeline::Bucket::of(&s.scored()[*i]) == gtpfa::pipeline::Bucket::Drop;
    let lines = line_candidates(h.state());
    assert!(!lines.iter().any(dropped), "a dropped candidate is drawn with the dropped ones hidden");
    assert_eq!(lines.len(), n - 1);

    h.state_mut().view.max_shown = 0;
    h.run();
    assert!(line_candidates(h.state()).is_empty(), "show 0 still draws lines");
    assert_eq!(boxes_of(h.state(), colors::BEST), per, "show 0 hid g*");
}

#[test]
fn a_lambda_change_rewrites_the_colours_not_the_gripper_instances() {
    let mut h = harness("pull-cube-tool", 400);
    h.state_mut().view.max_shown = 30;
    h.run();
    let builds = h.state().view.geometry_builds();
    let (grippers, grippers_version, colors_version) = {
        let g = h.state().view.geometry();
        (std::sync::Arc::clone(&g.grippers), g.grippers_version, g.colors_version)
    };
    let lines_before = line_candidates(h.state());
    let mut changed = false;

    for lambda in [3.0, 0.0, 1.5] {
        h.state_mut().session.set_weights(gtpfa::pipeline::SelectionWeights { lambda, beta: 1.0 });
        h.run();
        let g = h.state().view.geometry();
        assert_eq!(h.state().view.geometry_builds(), builds, "λ = {lambda} rebuilt the gripper instances");
        assert_eq!(g.grippers_version, grippers_version, "λ = {lambda} re-uploads the gripper instances");
        assert!(std::sync::Arc::ptr_eq(&g.grippers, &grippers), "λ = {lambda} made new gripper instances");
        assert!(g.colors_version > colors_version, "λ = {lambda} did not rewrite the colours");
        let mut drawn = line_candidates(h.state());
        drawn.extend(h.state().session.selected());
        drawn.sort_unstable();
        assert_eq!(drawn, expected_top(&h.state().session, 30), "λ = {lambda}: not the new top 30 by S");
        changed |= line_candidates(h.state()) != lines_before;
    }
    assert!(changed, "no λ drew other candidates than λ = 1 (the test proves nothing)");

    // New candidates, another gripper: the instances are built again, once each.
    assert!(h.state_mut().session.sample(120, 11));
    h.run();
    assert_eq!(h.state().view.geometry_builds(), builds + 1, "new candidates did not rebuild the instances once");
    assert_eq!(h.state().view.geometry().grippers.len(), 120);
    h.state_mut().session.set_gripper_preset("robotiq-2f85").unwrap();
    h.run();
    assert_eq!(h.state().view.geometry_builds(), builds + 2, "another gripper did not rebuild the instances once");
}

#[test]
fn the_lines_follow_the_grippers_fingers() {
    use gtpfa_inspector::render3d::u_segments;
    let mut h = harness("pick-cube", 40);
    for preset in ["panda", "robotiq-2f85", "graspnet"] {
        h.state_mut().session.set_gripper_preset(preset).unwrap();
        h.run();
        let s = &h.state().session;
        let g = &s.grasps()[0];
        let instance = h.state().view.geometry().grippers[0];
        let world_from_grasp = glam::Mat4::from_cols_array_2d(&instance.world_from_grasp);
        let grasp_from_world = world_from_grasp.inverse();
        // Each finger line's tip lies inside its finger box (the same boxes the checks use).
        let boxes = s.gripper().boxes(g.width, g.depth);
        let segments = u_segments(instance.shape);
        for (k, finger) in boxes.iter().take(2).enumerate() {
            let tip = segments[2 * k];
            let local = tip - finger.pose.translation;
            assert!(
                (0..3).all(|a| local[a].abs() <= finger.half_extents[a] + 1e-5),
                "{preset}: the U's finger tip {tip:?} is outside finger box {k} at {:?}",
                finger.pose.translation
            );
        }
        let centre = grasp_from_world
            .transform_point3((s.world_from_candidates() * g.pose).transform_point(gtpfa::math::Vec3::ZERO));
        assert!(centre.length() < 1e-4, "{preset}: the instance is not at the grasp's pose ({centre:?})");
        assert!(segments[7].z < segments[6].z, "{preset}: the stem does not point back from the palm");
    }
}

#[test]
fn the_replay_overlay_moves_the_object_and_draws_its_gripper() {
    use gtpfa::math::{Pose, Vec3};
    use gtpfa_inspector::view3d::Overlay;
    let mut h = harness("pull-cube-tool", 40);
    let scene_pose = h.state().session.world_from_object();
    let before = object_centroid(h.state());
    let object_on_screen = h.state().view.project(before).expect("the object is off screen");
    let solid_before = h.state().view.geometry().boxes.len();
    let shift = Vec3::new(0.08, -0.05, 0.04);
    let tcp = Pose::from_translation(before + Vec3::new(0.0, 0.0, 0.15));
    let opening = 0.03;
    h.state_mut().view.overlay = Some(Overlay {
        world_from_object: Some(Pose::from_translation(shift) * scene_pose),
        gripper: Some((tcp, opening)),
        label: "rollout 3 · t = 1.20 s".into(),
    });
    h.run();
    let after = object_centroid(h.state());
    assert!((after - before - shift).length() < 1e-4, "the object moved by {:?}, not {shift:?}", after - before);
    let moved = h.state().view.project(after).expect("the moved object is off screen");
    assert!((moved - object_on_screen).length() > 10.0, "the object did not move on screen");

    let gripper = h.state().session.gripper().clone();
    let replay: Vec<glam::Mat4> = h
        .state()
        .view
        .geometry()
        .boxes
        .iter()
        .filter(|b| b.color == rgba(colors::REPLAY))
        .map(|b| glam::Mat4::from_cols_array_2d(&b.world_from_box))
        .collect();
    assert_eq!(replay.len(), gripper.boxes(opening, gripper.tcp_depth).len(), "the overlay's gripper is not drawn");
    assert_eq!(h.state().view.geometry().boxes.len(), solid_before + replay.len());
    // Left and right finger (the first two boxes): apart by the opening plus a finger thickness,
    // along the TCP's y, centred on it.
    let (left, right) = (replay[0].w_axis.truncate(), replay[1].w_axis.truncate());
    let apart = right - left;
    assert!(
        (apart.length() - (opening + gripper.finger.thickness)).abs() < 1e-5 && apart.normalize().dot(Vec3::Y) > 0.999,
        "finger centres {left:?} and {right:?} are not {opening} m apart along y"
    );
    // The fingers' centres sit a half finger length behind the tips, so only x and y are the TCP's.
    assert!((((left + right) * 0.5).truncate() - tcp.translation.truncate()).length() < 1e-5);
    h.snapshot_options("inspector_replay_overlay", &SnapshotOptions::new().threshold(2.0).max_failed_pixels(2000));

    h.state_mut().view.overlay = None;
    h.run();
    assert!((object_centroid(h.state()) - before).length() < 1e-5, "clearing the overlay left the object moved");
    assert_eq!(h.state().view.geometry().boxes.len(), solid_before, "clearing the overlay left its gripper");
}

/// Not a pass/fail test: prints what a λ change costs with 10 000 candidates (the UI frame, and
/// the step plus rendering the frame on the software adapter), all of them shown and the default
/// 200. Run with `cargo test -p gtpfa-inspector --release --test views -- --ignored
/// --nocapture`.
#[test]
#[ignore = "timing, prints only"]
fn timing_of_a_lambda_change_with_10k_candidates() {
    let mut h = harness("pull-cube-tool", 10_000);
    for shown in [gtpfa_inspector::view3d::DEFAULT_MAX_SHOWN, 10_000] {
        h.state_mut().view.max_shown = shown;
        h.run();
        let (mut ui, mut step) = (Vec::new(), Vec::new());
        for k in 0..10 {
            let lambda = 0.5 + 0.1 * k as f32;
            h.state_mut().session.set_weights(gtpfa::pipeline::SelectionWeights { lambda, beta: 1.0 });
            let t0 = std::time::Instant::now();
            h.run();
            h.render().expect("the frame renders");
            step.push(t0.elapsed().as_secs_f64() * 1e3);
            ui.push(h.state().timing.frame_ms);
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        println!(
            "show {shown}: ui frame {:.1} ms, step + render {:.1} ms (median of 10), {} instance builds",
            median(&mut ui),
            median(&mut step),
            h.state().view.geometry_builds()
        );
    }
}

#[test]
fn the_lines_leave_the_object_visible() {
    // All 300 candidates as lines over the object, against none: the object's pixels (sampled at
    // its triangles' centres) mostly keep their colour, where solid grippers would cover them.
    let mut h = harness("pull-cube-tool", 300);
    h.state_mut().view.max_shown = 0;
    h.run();
    let bare = h.render().expect("renders");
    let samples: Vec<egui::Pos2> = {
        let t = &h.state().view.geometry().triangles;
        let object = &t[..t.len() - 6];
        let view = &h.state().view;
        object
            .chunks(3)
            .step_by(7)
            .filter_map(|tri| view.project(tri.iter().map(|v| glam::Vec3::from(v.position)).sum::<glam::Vec3>() / 3.0))
            .collect()
    };
    assert!(samples.len() > 50, "only {} samples on the object", samples.len());
    h.state_mut().view.max_shown = 300;
    h.run();
    let shown = line_candidates(h.state()).len();
    assert!(shown > 150, "only {shown} lines drawn");
    let lines = h.render().expect("renders");
    let ppp = h.ctx.pixels_per_point();
    let (mut same, mut total) = (0, 0);
    for p in &samples {
        let (x, y) = ((p.x * ppp) as u32, (p.y * ppp) as u32);
        if x >= bare.width() || y >= bare.height() {
            continue;
        }
        let (a, b) = (bare.get_pixel(x, y).0, lines.get_pixel(x, y).0);
        total += 1;
        if (0..3).all(|k| a[k].abs_diff(b[k]) <= 24) {
            same += 1;
        }
    }
    assert!(
        same * 10 >= total * 7,
        "{shown} line grippers changed {} of {total} sampled object pixels by more than 24 levels",
        total - same
    );
}
