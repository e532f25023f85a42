//! Full geometry checks on 10k candidates: the PullCubeTool L-tool (primitives) and the cup
//! (triangle meshes).

use criterion::{Criterion, criterion_group, criterion_main};
use gtpfa::check::{CheckConfig, check_grasps};
use gtpfa::gripper::Gripper;
use gtpfa::sampler::AntipodalSampler;

fn bench_task(c: &mut Criterion, task: &str, label: &str) {
    let task = gtpfa::assets::task(task).expect("built-in task");
    let gripper = Gripper::panda();
    let grasps = AntipodalSampler::new(&task.target_object().model, &gripper).sample(10_000, 0);
    let config = CheckConfig::default();
    let mut group = c.benchmark_group("full_checks_10k");
    group.sample_size(10);
    group.bench_function(label, |b| b.iter(|| check_grasps(&task.scene, task.target, &gripper, &grasps, &config)));
    group.finish();
}

fn full_checks(c: &mut Criterion) {
    bench_task(c, "pull-cube-tool", "pull_cube_tool_l_tool");
    bench_task(c, "pour-water", "cup_mesh");
}

fn sampling(c: &mut Criterion) {
    let task = gtpfa::assets::task("pull-cube-tool").expect("built-in task");
    let gripper = Gripper::panda();
    let mut group = c.benchmark_group("antipodal_sampler");
    group.sample_size(10);
    group.bench_function("l_tool_10k", |b| {
        b.iter(|| AntipodalSampler::new(&task.target_object().model, &gripper).sample(10_000, 0))
    });
    group.finish();
}

criterion_group!(benches, full_checks, sampling);
criterion_main!(benches);
