//! Property tests of the crate: the inverse/forward identity, shapes, the adjoints against
//! finite differences, and errors (never panics) on bad input.

use dmp_core::basis::{forcing_design, ForcingBasis};
use dmp_core::forcing::{fit_weights, forcing, forcing_vjp, Endpoints};
use dmp_core::frame::Frame;
use dmp_core::rollout::{
    inverse_dynamics, rollout, rollout_adjoint, step, OutputGradients, RolloutInput, StepInput,
};
use dmp_core::{DmpConfig, DmpError, Scaling};
use nalgebra::DVector;
use proptest::prelude::*;

/// A configuration with `dt <= 0.05`, well inside the stability bound of the default gains.
fn config(n_steps: usize, n_dims: usize, scaling: Scaling) -> DmpConfig {
    DmpConfig {
        n_steps,
        n_dims,
        n_basis: 12,
        run_time: (0.05 * (n_steps - 1) as f64).min(1.0),
        scaling,
        spatial_dims: n_dims.min(3),
        ..Default::default()
    }
}

/// Random values of order one, `count` of them: arbitrary trajectories, not smooth ones.
fn walks(batch: usize, len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0f64..1.0, batch * len)
}

fn rows(y: &[f64], len: usize, d: usize, sample: usize) -> Vec<f64> {
    y.chunks(len * d)
        .flat_map(|t| t[sample * d..(sample + 1) * d].to_vec())
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn rollout_inverts_inverse_dynamics(
        batch in 1usize..5, n_steps in 30usize..120, n_dims in 1usize..4, seed in walks(4, 120 * 3),
    ) {
        let c = config(n_steps, n_dims, Scaling::None);
        let len = n_steps * n_dims;
        let y: Vec<f64> = seed[..batch * len].to_vec();
        let force = inverse_dynamics(&c, &y, None, None).unwrap();
        prop_assert_eq!(force.len(), y.len());
        let (y0, goal) = (rows(&y, n_steps, n_dims, 0), rows(&y, n_steps, n_dims, n_steps - 1));
        let input = RolloutInput { force: &force, y0: &y0, goal: &goal, z0: None, scale: None };
        let back = rollout(&c, &input, true).unwrap();
        let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for (a, b) in back.y.iter().zip(&y) {
            prop_assert!((a - b).abs() <= 1e-12 * scale, "{} vs {}", a, b);
        }
        prop_assert_eq!(back.z.unwrap().len(), y.len());
    }

    #[test]
    fn steps_reproduce_the_rollout(n_steps in 2usize..30, split in 0usize..30, seed in walks(2, 30 * 2)) {
        let c = config(n_steps, 2, Scaling::None);
        let len = n_steps * 2;
        let force: Vec<f64> = seed[..2 * len].iter().map(|v| v * 50.0).collect();
        let (y0, goal) = (vec![0.1, -0.2, 0.3, 0.4], vec![1.0, 0.5, -0.5, 0.0]);
        let input = RolloutInput { force: &force, y0: &y0, goal: &goal, z0: None, scale: None };
        let full = rollout(&c, &input, true).unwrap();
        let first = split.min(n_steps - 1) as u64;
        let start = StepInput { y: &y0, z: &[0.0; 4], k: &[0, 0], force: &force, goal: &goal, scale: None };
        let mid = step(&c, &start, first).unwrap();
        let rest = StepInput { y: &mid.y, z: &mid.z, k: &mid.k, ..start };
        let end = step(&c, &rest, (n_steps - 1) as u64 - first).unwrap();
        let last = rows(&full.y, n_steps, 2, n_steps - 1);
        for (a, b) in end.y.iter().zip(&last) {
            prop_assert!((a - b).abs() < 1e-12, "{} vs {}", a, b);
        }
        prop_assert_eq!(end.k, vec![(n_steps - 1) as u64; 2]);
    }

    #[test]
    fn wrong_lengths_are_errors_not_panics(extra in 1usize..7, n_dims in 1usize..3) {
        let c = config(10, n_dims, Scaling::None);
        let force = vec![0.0; 10 * n_dims + extra];
        let y0 = vec![0.0; n_dims];
        let input = RolloutInput { force: &force, y0: &y0, goal: &y0, z0: None, scale: None };
        let is_shape_error = matches!(rollout(&c, &input, false), Err(DmpError::Shape { name: "force", .. }));
        prop_assert!(is_shape_error);
        let is_inverse_shape_error = matches!(inverse_dynamics(&c, &force, None, None), Err(DmpError::Shape { .. }));
        prop_assert!(is_inverse_shape_error);
    }
}

/// Central finite difference of `loss` in the direction of coordinate `i` of `x`.
fn finite_difference(x: &[f64], i: usize, loss: &dyn Fn(&[f64]) -> f64) -> f64 {
    let h = 1e-6;
    let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
    plus[i] += h;
    minus[i] -= h;
    (loss(&plus) - loss(&minus)) / (2.0 * h)
}

/// Asserts that `analytic` is the gradient of `loss` at `x`, by central differences.
fn assert_gradient(label: &str, analytic: &[f64], x: &[f64], loss: &dyn Fn(&[f64]) -> f64) {
    assert_eq!(analytic.len(), x.len(), "{label}: gradient length");
    for (i, a) in analytic.iter().enumerate() {
        let fd = finite_difference(x, i, loss);
        assert!(
            (fd - a).abs() < 1e-6 * (1.0 + fd.abs()),
            "{label}[{i}]: {fd} vs {a}"
        );
    }
}

fn weighted_sum(values: &[f64], weights: &[f64]) -> f64 {
    values.iter().zip(weights).map(|(v, w)| v * w).sum()
}

#[test]
fn rollout_adjoint_matches_finite_differences() {
    let c = config(15, 2, Scaling::None);
    let len = 15 * 2;
    let force: Vec<f64> = (0..2 * len)
        .map(|i| ((i * 37 % 11) as f64 - 5.0) * 3.0)
        .collect();
    let y0 = vec![0.1, 0.2, -0.3, 0.4];
    let z0 = vec![0.5, -0.1, 0.0, 0.3];
    let goal = vec![1.0, -1.0, 0.5, 0.25];
    let scale = vec![0.9, 1.1, 1.3, 0.7];
    let gy: Vec<f64> = (0..2 * len)
        .map(|i| ((i * 13 % 7) as f64 - 3.0) / 3.0)
        .collect();
    let gz: Vec<f64> = (0..2 * len)
        .map(|i| ((i * 5 % 9) as f64 - 4.0) / 9.0)
        .collect();
    let loss = |force: &[f64], y0: &[f64], z0: &[f64], goal: &[f64], scale: &[f64]| {
        let input = RolloutInput {
            force,
            y0,
            goal,
            z0: Some(z0),
            scale: Some(scale),
        };
        let out = rollout(&c, &input, true).unwrap();
        weighted_sum(&out.y, &gy) + weighted_sum(&out.z.unwrap(), &gz)
    };
    let grad = OutputGradients {
        y: &gy,
        z: Some(&gz),
    };
    let g = rollout_adjoint(&c, &force, Some(&scale), &grad).unwrap();
    assert_gradient("force", &g.force, &force, &|x| {
        loss(x, &y0, &z0, &goal, &scale)
    });
    assert_gradient("y0", &g.y0, &y0, &|x| loss(&force, x, &z0, &goal, &scale));
    assert_gradient("z0", &g.z0, &z0, &|x| loss(&force, &y0, x, &goal, &scale));
    assert_gradient("goal", &g.goal, &goal, &|x| {
        loss(&force, &y0, &z0, x, &scale)
    });
    assert_gradient("scale", &g.scale, &scale, &|x| {
        loss(&force, &y0, &z0, &goal, x)
    });
}

/// Every frame of a 4-D trajectory (the last dimension outside the spatial group).
fn frames_4d() -> Vec<(Scaling, usize)> {
    let mut out = vec![(Scaling::Upright, 3)];
    for scaling in [Scaling::None, Scaling::Paper, Scaling::Similarity] {
        out.extend((1..=3).map(|k| (scaling, k)));
    }
    out
}

#[test]
fn forcing_vjp_matches_finite_differences() {
    for (scaling, spatial_dims) in frames_4d() {
        let (d, l) = (4, 20);
        let c = DmpConfig {
            n_dims: d,
            spatial_dims,
            ..config(l, d, scaling)
        };
        let basis = ForcingBasis::new(&c).unwrap();
        let n = c.n_basis;
        let weights: Vec<f64> = (0..2 * d * n)
            .map(|i| ((i * 7 % 13) as f64 - 6.0) / 2.0)
            .collect();
        let y0 = vec![0.1, 0.2, -0.3, 0.4, 0.0, -0.1, 0.3, 0.2];
        let goal = vec![1.0, -1.0, 0.5, 0.25, -0.6, 0.3, 0.1, 0.9];
        let gf: Vec<f64> = (0..2 * l * d)
            .map(|i| ((i * 3 % 5) as f64 - 2.0) / 2.0)
            .collect();
        let loss = |w: &[f64], y0: &[f64], goal: &[f64]| {
            weighted_sum(&forcing(&basis, w, &Endpoints { y0, goal }).unwrap(), &gf)
        };
        let g = forcing_vjp(
            &basis,
            &weights,
            &Endpoints {
                y0: &y0,
                goal: &goal,
            },
            &gf,
        )
        .unwrap();
        assert_gradient("weights", &g.weights, &weights, &|x| loss(x, &y0, &goal));
        assert_gradient("y0", &g.y0, &y0, &|x| loss(&weights, x, &goal));
        assert_gradient("goal", &g.goal, &goal, &|x| loss(&weights, &y0, x));
    }
}

#[test]
fn weights_fitted_in_any_frame_reproduce_the_demo() {
    // A 4-D demo (x, y, z, gripper): in every invertible frame, the rollout of the forcing
    // of its fitted weights, mapped back onto its start and goal, follows the demo.
    let l = 80;
    let y: Vec<f64> = (0..l)
        .flat_map(|k| {
            let t = k as f64 / (l - 1) as f64;
            [
                t,
                0.3 * t * t,
                0.2 * (3.0 * t).sin() + 0.1 * t,
                0.5 - 0.5 * (3.0 * t).cos(),
            ]
        })
        .collect();
    for (scaling, spatial_dims) in frames_4d() {
        let c = DmpConfig {
            n_dims: 4,
            spatial_dims,
            n_basis: 40,
            ..config(l, 4, scaling)
        };
        let basis = ForcingBasis::new(&c).unwrap();
        let w = fit_weights(&basis, &y, 1e-10).unwrap();
        let (y0, goal) = (&y[..4], &y[(l - 1) * 4..]);
        let f = forcing(&basis, &w, &Endpoints { y0, goal }).unwrap();
        let input = RolloutInput {
            force: &f,
            y0,
            goal,
            z0: None,
            scale: None,
        };
        let back = rollout(&c, &input, false).unwrap().y;
        let worst = back
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "{scaling} {spatial_dims}: {worst}");
    }
}

#[test]
fn fitted_weights_solve_the_ridge_normal_equations() {
    // D^T (D w - u) + lambda w = 0 for the design D = Phi x and the canonical force u.
    let lambda = 1e-6;
    for scaling in [Scaling::None, Scaling::Paper, Scaling::Similarity] {
        let c = DmpConfig {
            scaling,
            n_basis: 10,
            n_steps: 60,
            ..Default::default()
        };
        let (l, n) = (c.n_steps, c.n_basis);
        let y: Vec<f64> = (0..l)
            .flat_map(|k| {
                let t = k as f64 / (l - 1) as f64;
                [
                    t + 0.2 * (6.0 * t).sin(),
                    1.0 - t * t + 0.1 * (9.0 * t).cos(),
                ]
            })
            .collect();
        let w = fit_weights(&ForcingBasis::new(&c).unwrap(), &y, lambda).unwrap();
        let force = inverse_dynamics(&c, &y, None, None).unwrap();
        let v = [y[2 * l - 2] - y[0], y[2 * l - 1] - y[1]];
        let design = forcing_design::<f64>(&c);
        let mut u = vec![0.0; 2 * l];
        for k in 0..l {
            Frame::of(&c).solve(&v, &force[2 * k..2 * k + 2], &mut u[2 * k..2 * k + 2]);
        }
        for j in 0..2 {
            let target = DVector::from_iterator(l, (0..l).map(|k| u[2 * k + j]));
            let weights = DVector::from_column_slice(&w[j * n..(j + 1) * n]);
            let stationarity = design.tr_mul(&(&design * &weights - &target)) + &weights * lambda;
            let size = design.tr_mul(&target).norm();
            assert!(
                stationarity.norm() < 1e-9 * size,
                "{scaling} dim {j}: {}",
                stationarity.norm() / size
            );
        }
    }
}

#[test]
fn a_singular_frame_is_an_error() {
    let c = DmpConfig {
        scaling: Scaling::Paper,
        n_steps: 5,
        run_time: 0.2,
        ..Default::default()
    };
    let y = [0.0, 0.0, 0.5, 0.1, 0.7, 0.2, 0.9, 0.1, 1.0, 0.0];
    assert!(matches!(
        fit_weights(&ForcingBasis::new(&c).unwrap(), &y, 1e-8),
        Err(DmpError::Singular(_))
    ));
    let similarity = DmpConfig {
        scaling: Scaling::Similarity,
        ..c
    };
    assert!(fit_weights(&ForcingBasis::new(&similarity).unwrap(), &y, 1e-8).is_ok());
}
