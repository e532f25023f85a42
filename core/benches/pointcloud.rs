//! Point-cloud rules at scale: 20k points × 1k grasps and 100k points × 10k grasps, for the
//! graspnetAPI evaluation rule and the graspnet-baseline model-free detector (building the index
//! or detector included separately).
//!
//! `cargo bench -p gtpfa-core --bench pointcloud -- --quick`

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gtpfa::grasp::Grasp;
use gtpfa::math::{Pose, Quat, Vec3};
use gtpfa::pointcloud::{
    DEFAULT_CELL_SIZE, EvalParams, ModelFreeDetector, ModelFreeParams, PointCloudIndex, check_graspnet_eval,
};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Points on the surface of a 10 × 8 × 12 cm box standing on a 40 × 40 cm table (one point in
/// five on the table), like a cropped depth-camera scene.
fn scene(rng: &mut impl Rng, n: usize) -> Vec<Vec3> {
    let size = Vec3::new(0.10, 0.08, 0.12);
    (0..n)
        .map(|i| {
            let u = Vec3::new(rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>());
            if i % 5 == 0 {
                Vec3::new(u.x * 0.4 - 0.2, u.y * 0.4 - 0.2, 0.0)
            } else {
                let mut p = (u - Vec3::new(0.5, 0.5, 0.0)) * size;
                let axis = rng.random_range(0..3usize);
                p[axis] = match (axis, rng.random::<bool>()) {
                    (2, _) => size.z,
                    (a, true) => size[a] / 2.0,
                    (a, false) => -size[a] / 2.0,
                };
                p
            }
        })
        .collect()
}

fn grasps(rng: &mut impl Rng, points: &[Vec3], n: usize) -> Vec<Grasp> {
    (0..n)
        .map(|_| {
            let anchor = points[rng.random_range(0..points.len())];
            let offset = Vec3::new(rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()) - Vec3::splat(0.5);
            let q = loop {
                let v = [0; 4].map(|_| rng.random::<f32>() * 2.0 - 1.0);
                let len = v.iter().map(|x| x * x).sum::<f32>().sqrt();
                if len > 0.1 && len <= 1.0 {
                    break Quat::from_xyzw(v[0] / len, v[1] / len, v[2] / len, v[3] / len);
                }
            };
            Grasp {
                depth: 0.01 + rng.random::<f32>() * 0.03,
                ..Grasp::new(Pose::from_parts(anchor + offset * 0.04, q), 0.02 + rng.random::<f32>() * 0.08)
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    for (n_points, n_grasps) in [(20_000, 1_000), (100_000, 10_000)] {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let pts = scene(&mut rng, n_points);
        let gs = grasps(&mut rng, &pts, n_grasps);
        let label = format!("{}k_points_x_{}k_grasps", n_points / 1000, n_grasps / 1000);
        let mut group = c.benchmark_group("pointcloud");
        group.sample_size(10).warm_up_time(Duration::from_millis(500));

        group.bench_function(format!("eval_index_build/{label}"), |b| {
            b.iter(|| PointCloudIndex::new(black_box(&pts), DEFAULT_CELL_SIZE).expect("valid"))
        });
        // `GTPFA_BENCH_CELL=metres` times the eval rule on another cell size (same verdicts).
        let cell = std::env::var("GTPFA_BENCH_CELL").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_CELL_SIZE);
        let index = PointCloudIndex::new(&pts, cell).expect("valid");
        group.throughput(Throughput::Elements(gs.len() as u64));
        group.bench_function(format!("eval_check/{label}"), |b| {
            b.iter(|| check_graspnet_eval(&index, black_box(&gs), &EvalParams::default()).expect("valid"))
        });
        // The same on pools of 1 and 2 threads (the default pool uses every core).
        #[cfg(feature = "parallel")]
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
            group.bench_function(format!("eval_check/{label}/{threads}_threads"), |b| {
                b.iter(|| pool.install(|| check_graspnet_eval(&index, black_box(&gs), &EvalParams::default())))
            });
        }

        group.bench_function(format!("model_free_build/{label}"), |b| {
            b.iter(|| ModelFreeDetector::new(black_box(&pts), 0.005).expect("valid"))
        });
        let det = ModelFreeDetector::new(&pts, 0.005).expect("valid");
        group.bench_function(format!("model_free_detect/{label}"), |b| {
            b.iter(|| det.detect(black_box(&gs), &ModelFreeParams::default()).expect("valid"))
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
