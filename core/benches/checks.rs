//! Full geometry checks (`check_grasps`) on 10k candidates, as candidates per second:
//!
//! - `pull_cube_tool_l_tool`: the PullCubeTool L-tool (three boxes) in its task scene;
//! - `cup_mesh`: the PourWater cup (three meshes, 1316 triangles) and its receiving cup;
//! - `bumpy_10k_tri`: a 10 000-triangle closed mesh (a bumpy 8 × 6 × 10 cm ellipsoid, see
//!   `common::bumpy_ellipsoid`) on a table.
//!
//! Each is timed on 1 thread and, with the `parallel` feature, on 2 threads (a rayon pool of that
//! size around the call). Then the antipodal sampler.
//!
//! `nice cargo bench -p gtpfa-core --bench checks -- --sample-size 10`

mod common;

use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gtpfa::check::{CheckConfig, check_grasps};
use gtpfa::gripper::Gripper;
use gtpfa::sampler::AntipodalSampler;
use gtpfa::scene::Scene;

/// Thread counts timed: 1, and 2 with the `parallel` feature.
fn thread_counts() -> Vec<usize> {
    if cfg!(feature = "parallel") { vec![1, 2] } else { vec![1] }
}

/// Runs `f` on a pool of `threads` threads (the current thread without the feature).
#[cfg(feature = "parallel")]
fn pool(threads: usize) -> impl Fn(&mut (dyn FnMut() + Send)) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
    move |f: &mut (dyn FnMut() + Send)| pool.install(&mut *f)
}

#[cfg(not(feature = "parallel"))]
fn pool(_threads: usize) -> impl Fn(&mut (dyn FnMut() + Send)) {
    |f: &mut (dyn FnMut() + Send)| f()
}

fn bench_scene(c: &mut Criterion, scene: &Scene, target: usize, label: &str) {
    let gripper = Gripper::panda();
    // Fixed candidates: the object-only antipodal sampler, seed 0, sampled once and kept for
    // every run (`GTPFA_BENCH_CANDIDATES` changes their number, e.g. for callgrind).
    let n = std::env::var("GTPFA_BENCH_CANDIDATES").ok().and_then(|v| v.parse().ok()).unwrap_or(10_000);
    let grasps = AntipodalSampler::new(&scene.objects[target].model, &gripper).sample(n, 0);
    let config = CheckConfig::default();
    let reports = check_grasps(scene, target, &gripper, &grasps, &config);
    let passed = reports.iter().filter(|r| r.pass).count();
    // `GTPFA_BENCH_DUMP=folder`: each candidate's decisions, one line each, to compare two builds.
    if let Ok(dir) = std::env::var("GTPFA_BENCH_DUMP") {
        let lines: String = reports
            .iter()
            .map(|r| format!("{} {} {:?} {:?} {:?}\n", r.index, r.pass, r.reasons, r.collisions, r.contacts.len()))
            .collect();
        std::fs::write(std::path::Path::new(&dir).join(format!("{label}.txt")), lines).expect("a dump file");
    }
    eprintln!(
        "{label}: {} candidates, {passed} pass ({:.1} %)",
        grasps.len(),
        100.0 * passed as f64 / grasps.len().max(1) as f64
    );
    let mut group = c.benchmark_group("full_checks_10k");
    group.sample_size(10).warm_up_time(Duration::from_millis(500));
    group.throughput(Throughput::Elements(grasps.len() as u64));
    for threads in thread_counts() {
        let run = pool(threads);
        group.bench_function(format!("{label}/{threads}_threads"), |b| {
            b.iter(|| {
                let mut out = Vec::new();
                run(&mut || out = check_grasps(scene, target, &gripper, &grasps, &config));
                out
            })
        });
    }
    group.finish();
}

fn full_checks(c: &mut Criterion) {
    let task = gtpfa::assets::task("pull-cube-tool").expect("built-in task");
    bench_scene(c, &task.scene, task.target, "pull_cube_tool_l_tool");
    let task = gtpfa::assets::task("pour-water").expect("built-in task");
    bench_scene(c, &task.scene, task.target, "cup_mesh");
    bench_scene(c, &common::bumpy_scene(), 0, "bumpy_10k_tri");
}

fn sampling(c: &mut Criterion) {
    let task = gtpfa::assets::task("pull-cube-tool").expect("built-in task");
    let gripper = Gripper::panda();
    let mut group = c.benchmark_group("antipodal_sampler");
    group.sample_size(10);
    group.bench_function("l_tool_10k", |b| {
        b.iter(|| AntipodalSampler::new(&task.target_object().model, &gripper).sample(10_000, 0))
    });
    // The goal: 1000 candidates that pass every check, sampled in the scene (placed) on a
    // 10k-triangle mesh resting on the table, in under 0.5 s. The count to sample is found once
    // (the sampler is deterministic: the first `n` of a larger run are a smaller run).
    let scene = common::bumpy_scene();
    let sampler = AntipodalSampler::in_scene(&scene, 0, &gripper);
    let probe = sampler.sample(4000, 0);
    let reports = check_grasps(&scene, 0, &gripper, &probe, &CheckConfig::default());
    let mut passed = 0;
    let n = reports.iter().position(|r| {
        passed += usize::from(r.pass);
        passed == 1000
    });
    let n = n.map_or(probe.len(), |i| i + 1);
    eprintln!("placed sampler on the 10k-triangle mesh: {n} candidates hold 1000 that pass");
    group.bench_function("bumpy_10k_tri_1000_passing", |b| b.iter(|| sampler.sample(n, 0)));
    group.finish();
}

criterion_group!(benches, full_checks, sampling);
criterion_main!(benches);
