//! Criterion benchmarks of the core at B in {1, 100, 10000}, L = 100, d = 2, N = 50; the
//! orientation system at the same B and L (quaternions, d = 3 in the tangent space).
//!
//! `cargo bench -p dmp_core` (add `-- rollout` to pick a group).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dmp_core::basis::ForcingBasis;
use dmp_core::forcing::fit_weights;
use dmp_core::obstacle::{box_penetration, BoxInput};
use dmp_core::orientation::{self, Formulation, OrientationInput};
use dmp_core::rollout::{
    inverse_dynamics, rollout, rollout_adjoint, OutputGradients, RolloutInput,
};
use dmp_core::via::{via_point_distance, ViaInput};
use dmp_core::DmpConfig;

const BATCHES: [usize; 3] = [1, 100, 10_000];

/// Smooth demonstrations `(B, L, 2)`, all different.
fn demos(config: &DmpConfig, batch: usize) -> Vec<f64> {
    let l = config.n_steps;
    (0..batch * l)
        .flat_map(|i| {
            let (b, k) = (i / l, i % l);
            let t = k as f64 / (l - 1) as f64;
            let phase = b as f64 * 0.01;
            [
                t + 0.1 * (5.0 * t + phase).sin(),
                1.0 - t + 0.1 * (7.0 * t - phase).cos(),
            ]
        })
        .collect()
}

fn endpoints(config: &DmpConfig, y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let len = config.trajectory_len();
    let y0 = y.chunks(len).flat_map(|t| t[..2].to_vec()).collect();
    let goal = y.chunks(len).flat_map(|t| t[len - 2..].to_vec()).collect();
    (y0, goal)
}

fn bench_core(c: &mut Criterion) {
    let config = DmpConfig::default();
    let len = config.trajectory_len();
    let basis = ForcingBasis::new(&config).unwrap();
    let mut group = c.benchmark_group("core");
    for batch in BATCHES {
        let y = demos(&config, batch);
        let (y0, goal) = endpoints(&config, &y);
        let force = inverse_dynamics(&config, &y, None, None).unwrap();
        let input = RolloutInput {
            force: &force,
            y0: &y0,
            goal: &goal,
            z0: None,
            scale: None,
        };
        let ones = vec![1.0; batch * len];
        let grad = OutputGradients { y: &ones, z: None };
        let points = [0.4, 0.6];
        let via = ViaInput {
            y: &y,
            n_steps: config.n_steps,
            n_dims: 2,
            points: &points,
            n_points: 1,
        };
        let (centre, half) = ([0.5, 0.5], [0.1, 0.2]);
        let boxes = BoxInput {
            y: &y,
            n_steps: config.n_steps,
            n_dims: 2,
            centres: &centre,
            half_extents: &half,
            n_boxes: 1,
            box_dims: 2,
        };
        group.throughput(Throughput::Elements((batch * len) as u64));
        group.bench_with_input(BenchmarkId::new("rollout", batch), &batch, |b, _| {
            b.iter(|| rollout(&config, &input, false).unwrap())
        });
        group.bench_with_input(
            BenchmarkId::new("inverse_dynamics", batch),
            &batch,
            |b, _| b.iter(|| inverse_dynamics(&config, &y, None, None).unwrap()),
        );
        group.bench_with_input(BenchmarkId::new("fit_weights", batch), &batch, |b, _| {
            b.iter(|| fit_weights(&basis, &y, 1e-8).unwrap())
        });
        group.bench_with_input(
            BenchmarkId::new("via_point_distance", batch),
            &batch,
            |b, _| b.iter(|| via_point_distance(&via).unwrap()),
        );
        group.bench_with_input(
            BenchmarkId::new("box_penetration", batch),
            &batch,
            |b, _| b.iter(|| box_penetration(&boxes).unwrap()),
        );
        group.bench_with_input(
            BenchmarkId::new("rollout_and_adjoint", batch),
            &batch,
            |b, _| {
                b.iter(|| {
                    rollout(&config, &input, false).unwrap();
                    rollout_adjoint(&config, &force, None, &grad).unwrap()
                })
            },
        );
    }
    group.finish();
}

/// Unit quaternions `(n, 4)`, all different.
fn quaternions(n: usize, seed: f64) -> Vec<f64> {
    (0..n)
        .flat_map(|i| {
            let t = i as f64 * 0.37 + seed;
            let q = [t.cos(), (1.3 * t).sin(), (0.7 * t).cos(), 0.5 * t.sin()];
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            q.map(|v| v / norm)
        })
        .collect()
}

fn bench_orientation(c: &mut Criterion) {
    let config = DmpConfig {
        n_dims: 3,
        ..DmpConfig::default()
    };
    let len = config.n_steps;
    let mut group = c.benchmark_group("orientation");
    for batch in BATCHES {
        let (q0, goal) = (quaternions(batch, 0.0), quaternions(batch, 1.0));
        let force: Vec<f64> = (0..3 * len * batch)
            .map(|i| 20.0 * (i as f64 * 0.1).sin())
            .collect();
        let input = OrientationInput {
            force: &force,
            q0: &q0,
            goal: &goal,
            z0: None,
            scale: None,
        };
        let ones = vec![1.0; 4 * len * batch];
        group.throughput(Throughput::Elements((batch * len) as u64));
        for (name, formulation) in [("log", Formulation::LogSpace), ("ude", Formulation::Ude)] {
            group.bench_with_input(
                BenchmarkId::new(format!("rollout_{name}"), batch),
                &batch,
                |b, _| {
                    b.iter(|| orientation::rollout(&config, formulation, &input, false).unwrap())
                },
            );
            group.bench_with_input(
                BenchmarkId::new(format!("rollout_adjoint_{name}"), batch),
                &batch,
                |b, _| {
                    b.iter(|| {
                        orientation::rollout_adjoint(&config, formulation, &input, &ones, None)
                            .unwrap()
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    targets = bench_core, bench_orientation
}
criterion_main!(benches);
