//! Cost of the k-d tree (`src/cloud/kd_tree.rs`) at a LiDAR sweep's size: building it over 106k points of a
//! sweep-like scene (ground rings, walls, scattered returns) and answering the next sweep's 106k nearest-point
//! queries (the same scene, every point moved by up to 3 cm: the blend's and the moving-point test's case), and
//! the 10-nearest queries of an ICP target (6k points). Run: `cargo bench --bench neighbors`.

use criterion::{criterion_group, criterion_main, Criterion};
use lidar_upsampler::cloud::NearestNeighbors;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Ground rings every 0.2° around the sensor, two street walls and scattered returns.
fn sweep(n: usize, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| match i % 4 {
            0 | 1 => {
                let ring = (i / 4 % 40) as f32;
                let (r, a) = (3.0 + ring * ring * 0.05, (i / 160) as f32 * 0.2f32.to_radians());
                [r * a.cos(), r * a.sin(), -1.8]
            }
            2 => [if i % 8 == 2 { 8.0 } else { -8.0 }, rng.random_range(-60.0..60.0), rng.random_range(-1.8..6.0)],
            _ => std::array::from_fn(|_| rng.random_range(-60.0..60.0)),
        })
        .collect()
}

fn neighbors(c: &mut Criterion) {
    let points = sweep(106_000, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let next: Vec<[f32; 3]> = points.iter().map(|p| p.map(|v| v + rng.random_range(-0.03..0.03))).collect();
    let mut group = c.benchmark_group("kd_tree");
    group.sample_size(10);
    group.bench_function("build 106k", |b| b.iter(|| NearestNeighbors::new(&points)));
    let tree = NearestNeighbors::new(&points);
    group.bench_function("nearest 106k queries", |b| b.iter(|| tree.nearest(&next)));
    let target: Vec<[f32; 3]> = points.iter().step_by(18).copied().collect();
    let small = NearestNeighbors::new(&target);
    group.bench_function("10 nearest of a 6k ICP target", |b| b.iter(|| small.k_nearest(&target, 10)));
    group.finish();
}

criterion_group!(benches, neighbors);
criterion_main!(benches);
