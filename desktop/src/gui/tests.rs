//! The desktop tool driven with egui_kittest, rendered with wgpu on the software adapter
//! (lavapipe) for the snapshots: its sections, records and episodes, training and re-scoring,
//! bad inputs, and real SAPIEN rollouts started, cancelled and replayed through the window.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui_kittest::kittest::Queryable as _;
use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};
use egui_kittest::{Harness, SnapshotOptions};
use gtpfa::attribution::synthetic::pull_tool_run;
use gtpfa::episode::{EpisodeRecord, parse_records};
use gtpfa::grasp::Grasp;
use gtpfa::math::{Mat3, Pose, Quat, Vec3};
use gtpfa_inspector::Level;

use super::app::{App, Setup};
use super::episodes::LabelFilter;
use super::rollouts::Choice;

const SIZE: [f32; 2] = [1600.0, 1000.0];

fn harness(setup: Setup) -> Harness<'static, App> {
    let render_state = create_render_state(default_wgpu_setup(), egui_wgpu::RendererOptions::PREDICTABLE);
    let app = App::new(setup, Some(render_state.target_format)).unwrap();
    let mut h = Harness::builder()
        .with_size(SIZE)
        .renderer(WgpuTestRenderer::from_render_state(render_state))
        .build_ui_state(|ui, app: &mut App| app.ui(ui), app);
    h.run_steps(3);
    h
}

/// Steps the window until `done` holds, failing after `timeout` with `what`.
fn step_until(h: &mut Harness<'_, App>, what: &str, timeout: Duration, done: impl Fn(&App) -> bool) {
    let start = Instant::now();
    while !done(h.state()) {
        assert!(
            start.elapsed() < timeout,
            "{what}: not after {timeout:?}; messages: {:?}",
            h.state().inspector.messages
        );
        h.step();
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn texts(app: &App) -> Vec<String> {
    app.inspector.messages.iter().map(|m| m.text.clone()).collect()
}

fn errors(app: &App) -> Vec<String> {
    app.inspector.messages.iter().filter(|m| m.level == Level::Error).map(|m| m.text.clone()).collect()
}

/// The grasps of a synthetic run's records, as candidate rows.
fn grasps_of(recs: &[EpisodeRecord]) -> Vec<Grasp> {
    let n = recs.iter().map(|r| r.grasp_index).max().map_or(0, |m| m + 1);
    let mut out = vec![Grasp::new(Pose::IDENTITY, 0.06); n];
    for r in recs {
        let gc = r.grasp.as_ref().unwrap();
        let mut g = Grasp::new(gc.object_from_grasp.to_pose(), gc.width);
        g.depth = gc.depth;
        out[r.grasp_index] = g;
    }
    out
}

fn write_records(path: &Path, recs: &[EpisodeRecord]) {
    let text: String = recs.iter().map(|r| r.to_json_line() + "\n").collect();
    std::fs::write(path, text).unwrap();
}

/// A window on PullCubeTool with a synthetic run's records and their candidates.
fn synthetic_window(dir: &Path, conditions: usize, k: u32) -> (Harness<'static, App>, Vec<EpisodeRecord>, PathBuf) {
    let recs = pull_tool_run(conditions, k, 3);
    let path = dir.join("ptool.jsonl");
    write_records(&path, &recs);
    let mut setup = Setup::new("pull-cube-tool", 10, path.clone());
    setup.candidates = Some(("synthetic.npy".into(), grasps_of(&recs)));
    setup.models = None;
    (harness(setup), recs, path)
}

#[test]
fn the_window_has_the_inspector_and_the_desktop_sections() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(Setup::new("pick-cube", 200, dir.path().join("pick.jsonl")));
    for label in ["Rollouts", "Episodes", "Attribution", "Run", "Cancel", "Load", "Export kept .npy"] {
        let _ = h.get_by_label(label);
    }
    let best = h.state().inspector.session.selected().expect("g* among 200 PickCube candidates");
    let _ = h.get_by_label(&format!("#{best} g*"));
    assert!(texts(h.state()).iter().any(|t| t.contains("new records file")), "{:?}", texts(h.state()));
    // The top-5 choice lists the five best eligible candidates by S.
    let rows = h.state().rollouts.selected_rows(&h.state().inspector).unwrap();
    let mut expect: Vec<usize> = h.state().inspector.session.ranked().iter().copied().take(5).collect();
    expect.sort_unstable();
    assert_eq!(rows, expect);
    // The table's selection: a click selects a row, ctrl-click (cmd-click on a Mac) adds one.
    let (a, b) = (expect[0], expect[1]);
    h.state_mut().rollouts.choice = Choice::Picked;
    h.run_steps(2);
    h.get_by_label(&format!("#{a}")).click();
    h.run_steps(2);
    h.get_by_label(&format!("#{b}")).click_modifiers(egui::Modifiers::COMMAND);
    h.run_steps(2);
    let mut both = vec![a, b];
    both.sort_unstable();
    assert_eq!(h.state().rollouts.selected_rows(&h.state().inspector).unwrap(), both);
    h.get_by_label(&format!("#{a}")).click();
    h.run_steps(2);
    assert_eq!(h.state().rollouts.selected_rows(&h.state().inspector).unwrap(), vec![a], "a plain click selects one");
    h.state_mut().rollouts.choice = Choice::Top;
    h.state_mut().inspector.picked = None;
    h.state_mut().inspector.table.marked.clear();
    h.run();
    h.snapshot_options("desktop_window", &SnapshotOptions::new().threshold(2.0).max_failed_pixels(4000));
}

#[test]
fn records_fill_the_table_columns_and_the_episodes_by_label() {
    let dir = tempfile::tempdir().unwrap();
    let (mut h, recs, _) = synthetic_window(dir.path(), 24, 6);
    let app = h.state();
    assert_eq!(app.records.list.len(), recs.len());
    // q_end per grasp, counted here from the records.
    for g in 0..24 {
        let mine: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.grasp_index == g).collect();
        #[allow(clippy::cast_precision_loss)]
        let q = mine.iter().filter(|r| r.success_at_end).count() as f32 / mine.len() as f32;
        let st = &app.inspector.rollouts[&g];
        assert_eq!(st.n, mine.len());
        assert!((st.q_end - q).abs() < 1e-6, "grasp {g}: table q_end {} vs {q}", st.q_end);
    }
    let _ = h.get_by_label("q_end");
    let _ = h.get_by_label("unstable");

    // G1 failures are the failures with functional-part evidence: the hook blocked, or a finger
    // on the hook (the synthetic run's hook end).
    h.state_mut().episodes.filter = LabelFilter::Mode(gtpfa::attribution::Mode::G1);
    h.run_steps(2);
    let g1: Vec<(usize, u32)> = {
        let app = h.state();
        app.episodes.visible(&app.records, None).iter().map(|r| r.key()).collect()
    };
    assert!(!g1.is_empty(), "no G1 episodes in a run with a blocked hook end");
    for key in &g1 {
        let r = recs.iter().find(|r| r.key() == *key).unwrap();
        let on_hook = r.x_g.as_ref().unwrap().contacts.iter().any(|c| c.part.as_deref() == Some("hook"));
        assert!((r.xi.functional_blocked || on_hook) && !r.success_at_end, "G1 episode {key:?}: no hook evidence");
    }
    h.state_mut().episodes.filter = LabelFilter::Success;
    h.run_steps(2);
    let n_success = recs.iter().filter(|r| r.success_at_end).count();
    assert_eq!(h.state().episodes.visible(&h.state().records, None).len(), n_success);

    // Picking an episode shows its words and picks its grasp.
    h.state_mut().episodes.filter = LabelFilter::All;
    h.run_steps(2);
    h.get_by_label("#1 t1").click();
    h.run_steps(3);
    assert_eq!(h.state().episodes.selected, Some((1, 1)));
    assert_eq!(h.state().inspector.picked, Some(1));
    let _ = h.get_by_label("grasp #1 trial 1 (seed 1)");
    h.snapshot_options("desktop_episodes", &SnapshotOptions::new().threshold(2.0).max_failed_pixels(4000));
}

#[test]
fn training_in_the_window_writes_models_and_the_risk_head_rescores() {
    let dir = tempfile::tempdir().unwrap();
    let (mut h, recs, _) = synthetic_window(dir.path(), 40, 6);
    let models = dir.path().join("models");
    {
        let m = &mut h.state_mut().models;
        m.dir = models.display().to_string();
        m.training.epochs_d = 20;
        m.training.epochs_e = 20;
        m.training.batch_d = 64;
        m.training.lr = 3e-3;
    }
    h.run_steps(2);
    assert!(h.state().inspector.session.scored().iter().all(|s| s.risk == 0.0), "risk before any model");
    h.get_by_label(&format!("Train on {} records", recs.len())).click();
    step_until(&mut h, "training", Duration::from_secs(300), |a| a.models.models.is_some());
    for f in ["d.json", "d.safetensors", "e.json", "e.safetensors", "risk.json", "risk.safetensors"] {
        assert!(models.join(f).exists(), "{f} not written");
    }
    h.run_steps(3);
    let app = h.state();
    assert!(app.inspector.session.risk().is_some(), "the risk head is not the session's risk model");
    let risks: Vec<f32> = app.inspector.session.scored().iter().map(|s| s.risk).collect();
    assert!(risks.iter().all(|r| (0.0..=1.0).contains(r)));
    assert!(risks.iter().any(|&r| r > 0.0), "re-scoring left every risk at 0");
    // S = s_base + λ·s_prior − β·risk with the new risk.
    let w = app.inspector.session.summary().weights;
    for s in app.inspector.session.scored().iter().filter(|s| s.eligible()) {
        let expect = s.s_base + w.lambda * s.s_prior - w.beta * s.risk;
        assert!((s.score - expect).abs() < 1e-4, "S {} vs {expect}", s.score);
    }
    // Every failed episode with an outcome has a diagnosis, a distribution over the modes.
    let failed: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.is_ok() && !r.success_at_end).collect();
    for r in &failed {
        let d = app.episodes.diagnosis(r.key()).unwrap_or_else(|| panic!("no diagnosis for {:?}", r.key()));
        let sum: f32 = d.fused.p.iter().sum();
        assert!((sum - 1.0).abs() < 1e-3, "fused p sums to {sum}");
    }
}

#[test]
fn bad_records_models_and_sidecars_are_messages_and_keep_the_window() {
    let dir = tempfile::tempdir().unwrap();
    let (mut h, recs, path) = synthetic_window(dir.path(), 6, 3);

    // Records of another task: refused, the shown records stay.
    let other = dir.path().join("pick.jsonl");
    let mut foreign = recs[0].clone();
    foreign.task = "pick-cube".into();
    write_records(&other, &[foreign]);
    h.state_mut().open_records(&other);
    assert!(errors(h.state()).iter().any(|e| e.contains("is for task `pick-cube`, not `pull-cube-tool`")));
    assert_eq!(h.state().records.path, path);
    assert_eq!(h.state().records.list.len(), recs.len());

    // Records made with other candidates.
    let moved = dir.path().join("moved.jsonl");
    let mut m = recs.clone();
    m[0].grasp.as_mut().unwrap().object_from_grasp.p[0] += 0.05;
    write_records(&moved, &m);
    h.state_mut().open_records(&moved);
    assert!(errors(h.state()).iter().any(|e| e.contains("different candidate than row 0")), "{:?}", errors(h.state()));

    // Models of another task, and a folder without models.
    let models = dir.path().join("models");
    std::fs::create_dir_all(&models).unwrap();
    h.state_mut().models.dir = models.display().to_string();
    h.get_by_label("Load").click();
    h.run_steps(2);
    assert!(errors(h.state()).iter().any(|e| e.contains("no d.json")), "{:?}", errors(h.state()));
    assert!(h.state().models.models.is_none());

    // A torn trajectory sidecar: its good lines are read, the torn one is named.
    let side = crate::rollout::trajectory::sidecar_path(&path);
    std::fs::write(&side, "{\"schema\":1,\"task\":\"pull-cube-to").unwrap();
    h.state_mut().open_records(&path);
    assert!(errors(h.state()).iter().any(|e| e.contains("traj.jsonl")), "{:?}", errors(h.state()));
    assert_eq!(h.state().records.list.len(), recs.len(), "the records themselves still open");
    h.run_steps(2);
}

/// A top-down grasp on PickCube's cube (object frame, z up), closing along y.
fn top_down(x: f32) -> Grasp {
    let (z, y) = (Vec3::new(0.0, 0.0, -1.0), Vec3::Y);
    let q = Quat::from_mat3(&Mat3::from_cols(y.cross(z), y, z)).normalize();
    Grasp::new(Pose::from_parts(Vec3::new(x, 0.0, 0.0), q), 0.06)
}

fn require_simulator() {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv-sapien/bin/python");
    assert!(
        std::env::var_os("GTPFA_PYTHON").is_some() || venv.exists(),
        "the SAPIEN tests need the simulator: run desktop/sapien/install.sh (scripts/test.sh does) or set GTPFA_PYTHON"
    );
}

/// A PickCube window on `grasps` appending to `out`, its Rollouts section set to all rows, `k`
/// trials, one worker; `tune` changes the rest of the settings. Clicks Run and checks it started.
fn start_pick_cube_run(
    out: &Path,
    grasps: Vec<Grasp>,
    k: u32,
    tune: impl FnOnce(&mut super::rollouts::RolloutPanel),
) -> Harness<'static, App> {
    require_simulator();
    let mut setup = Setup::new("pick-cube", 10, out.to_path_buf());
    let n = grasps.len();
    setup.candidates = Some(("grasps.npy".into(), grasps));
    let mut h = harness(setup);
    {
        let r = &mut h.state_mut().rollouts;
        r.choice = Choice::Rows;
        r.rows = format!("0-{}", n - 1);
        r.k = k;
        r.sim.workers = Some(1);
        tune(r);
    }
    h.run_steps(2);
    h.get_by_label("Run").click();
    h.run_steps(2);
    assert!(h.state().rollouts.is_running(), "Run did not start: {:?}", texts(h.state()));
    h
}

#[test]
fn a_rollout_runs_cancels_and_replays_through_the_window() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pick.jsonl");
    let mut h = start_pick_cube_run(&out, vec![top_down(0.0), top_down(0.1)], 2, |r| r.sim.trajectories = true);
    step_until(&mut h, "2 grasps x 2 trials", Duration::from_secs(400), |a| !a.rollouts.is_running());
    let on_disk = parse_records(&std::fs::read_to_string(&out).unwrap()).unwrap().records;
    assert_eq!(on_disk.len(), 4, "{:?}", texts(h.state()));
    assert_eq!(h.state().records.list, on_disk, "the window's records are the file's");
    let stats = &h.state().inspector.rollouts;
    assert_eq!((stats[&0].n, stats[&1].n), (2, 2));
    // The centred grasp lifts the cube; the one 10 cm beside it never holds it.
    assert!(on_disk.iter().filter(|r| r.grasp_index == 1).all(|r| !r.xi.grasped));
    assert!(on_disk.iter().filter(|r| r.grasp_index == 0).any(|r| r.xi.grasped));

    // Replay: the first trajectory frame after 1.5 s puts the cube where it was recorded.
    let key = (0, 0);
    let traj = h.state().records.trajectories.get(&key).cloned().expect("a trajectory of grasp 0 trial 0");
    h.get_by_label("#0 t0").click();
    h.run_steps(2);
    h.state_mut().episodes.replay_t = 1.5;
    h.run_steps(2);
    let overlay = h.state().inspector.view.overlay.clone().expect("replay shows the recorded episode");
    let frame = traj.frame_at(1.5).unwrap();
    let shown = overlay.world_from_object.expect("the object's recorded pose");
    assert!((shown.translation - frame.object.to_pose().translation).length() < 1e-6);

    // Cancel in the middle: more trials, cancelled after the first new record.
    h.state_mut().rollouts.k = 6;
    h.get_by_label("Run").click();
    h.run_steps(2);
    assert!(h.state().rollouts.is_running(), "Run did not start again: {:?}", texts(h.state()));
    step_until(&mut h, "a first new record", Duration::from_secs(300), |a| a.records.list.len() > 4);
    h.get_by_label("Cancel").click();
    step_until(&mut h, "the cancel", Duration::from_secs(60), |a| !a.rollouts.is_running());
    let last = h.state().rollouts.last.clone().unwrap();
    let after = parse_records(&std::fs::read_to_string(&out).unwrap()).unwrap().records;
    assert_eq!(h.state().records.list, after, "every record the window saw is on disk, and no other");
    assert!(after.len() > 4 && after.len() < 12, "cancelled run wrote {} records", after.len());
    assert!(last.cancelled, "{last:?}");
    let mut keys: Vec<(usize, u32)> = after.iter().map(EpisodeRecord::key).collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), after.len(), "duplicate (grasp, trial) records");
}

#[test]
fn a_worker_that_crashes_during_a_window_run_is_a_warning_and_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("crash.jsonl");
    let mut h = start_pick_cube_run(&out, vec![top_down(0.0)], 3, |r| {
        r.sim.no_perturb = true;
        // The worker's fault hook: the process exits in the middle of trial 1, twice.
        r.sim.set = vec!["fault_trial=1".into(), "fault_kind=crash".into()];
    });
    step_until(&mut h, "the run with a crashing worker", Duration::from_secs(400), |a| !a.rollouts.is_running());
    let app = h.state();
    let log: Vec<&str> = app.rollouts.log.iter().map(|(_, t)| t.as_str()).collect();
    assert!(log.iter().any(|t| t.contains("crashed") && t.contains("retrying grasp 0")), "{log:?} {:?}", texts(app));
    let on_disk = parse_records(&std::fs::read_to_string(&out).unwrap()).unwrap().records;
    assert_eq!(on_disk.len(), 3, "every trial has a record: {log:?}");
    assert_eq!(app.records.list, on_disk);
    let failed: Vec<u32> = on_disk.iter().filter(|r| !r.is_ok()).map(|r| r.trial).collect();
    assert_eq!(failed, vec![1], "only the faulty trial has no outcome");
    // The window goes on: its Episodes section lists the failed trial as `no outcome`.
    h.state_mut().episodes.filter = LabelFilter::Error;
    h.run_steps(2);
    let _ = h.get_by_label("#0 t1");
}

#[test]
fn dropped_records_and_model_files_open_and_the_report_section_shows_a_loop_folder() {
    let dir = tempfile::tempdir().unwrap();
    // A loop folder: its report and one plot.
    let loop_dir = dir.path().join("loop");
    std::fs::create_dir_all(&loop_dir).unwrap();
    std::fs::write(loop_dir.join("report.md"), "# Closed loop on pull-cube-tool\n\nGTP-FA q_end 0.61\n").unwrap();
    let plot = egui::ColorImage::new([40, 20], vec![egui::Color32::from_rgb(200, 30, 30); 800]);
    super::app::save_png(&loop_dir.join("q_end.png"), &plot).unwrap();

    let recs = pull_tool_run(8, 3, 5);
    let mut setup = Setup::new("pull-cube-tool", 10, dir.path().join("none.jsonl"));
    setup.candidates = Some(("synthetic.npy".into(), grasps_of(&recs)));
    setup.loop_dir = Some(loop_dir.clone());
    let mut h = harness(setup);
    assert!(h.state().records.list.is_empty());

    // A dropped records file opens as the shown records.
    let path = dir.path().join("dropped.jsonl");
    write_records(&path, &recs);
    let bytes = std::fs::read(&path).unwrap();
    h.state_mut().open_file("dropped.jsonl", Some(&path), &bytes);
    h.run_steps(2);
    assert_eq!(h.state().records.path, path);
    assert_eq!(h.state().records.list.len(), recs.len());
    assert_eq!(h.state().rollouts.out, path.display().to_string(), "runs now append to the dropped file");

    // A dropped model file loads its folder (here: a folder with only a broken d.json).
    let models = dir.path().join("models");
    std::fs::create_dir_all(&models).unwrap();
    std::fs::write(models.join("d.json"), "{").unwrap();
    h.state_mut().open_file("d.json", Some(&models.join("d.json")), b"{");
    assert_eq!(h.state().models.dir, models.display().to_string());
    assert!(
        errors(h.state()).iter().any(|e| e.contains("d.safetensors") || e.contains("bad D")),
        "{:?}",
        errors(h.state())
    );

    // The Report section (the other sections folded away): the text and the plot.
    for section in ["Rollouts", "Episodes", "Attribution"] {
        h.get_by_label(section).click();
        h.run_steps(2);
    }
    h.get_by_label("Report").click();
    h.run_steps(3);
    let report = h.state().report.as_ref().unwrap();
    assert_eq!(report.plots, vec![loop_dir.join("q_end.png")]);
    assert!(report.text.as_ref().unwrap().contains("GTP-FA q_end 0.61"));
    let _ = h.get_by_label("q_end.png");
}

#[test]
fn new_candidates_or_another_task_clear_the_rows_statistics_of_the_old_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (mut h, recs, path) = synthetic_window(dir.path(), 6, 3);
    assert_eq!(h.state().inspector.rollouts.len(), 6);
    // Sampling again (the top bar's Sample button): the rows hold other grasps now.
    h.state_mut().inspector.session.sample(40, 9);
    h.run_steps(3);
    let app = h.state();
    assert!(app.inspector.rollouts.is_empty(), "statistics of the old rows are still shown");
    assert!(app.records.list.is_empty());
    assert!(errors(app).iter().any(|e| e.contains("different candidate")), "{:?}", errors(app));
    assert_eq!(app.records.path, path, "runs still append to the same file, which refuses other candidates");
    // Back to the candidates the records were made with: they show again.
    h.state_mut().inspector.session.set_grasps("synthetic.npy", grasps_of(&recs));
    h.run_steps(3);
    assert_eq!(h.state().records.list.len(), recs.len());
    assert_eq!(h.state().inspector.rollouts.len(), 6);
}
