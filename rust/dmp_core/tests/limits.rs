//! Limits of the entry points: a basis that is not finite, bounded step counts and indices,
//! and results that overflow, all reported as errors.

use dmp_core::basis::ForcingBasis;
use dmp_core::forcing::fit_weights;
use dmp_core::frame::matrices;
use dmp_core::rollout::{
    inverse_dynamics, rollout, rollout_adjoint, step, OutputGradients, RolloutInput, StepInput,
    MAX_STEP_INDEX,
};
use dmp_core::via::{via_point_distance, ViaInput};
use dmp_core::{DmpConfig, DmpError};

/// A demonstration `(L, 2)` from (0, 0) to (1, 0.5) with a bend.
fn demo(l: usize, factor: f64) -> Vec<f64> {
    (0..l)
        .flat_map(|k| {
            let t = k as f64 / (l - 1) as f64;
            [t * factor, (0.5 * t + (3.0 * t).sin() * 0.2) * factor]
        })
        .collect()
}

#[test]
fn a_basis_that_is_not_finite_names_alpha_x() {
    let c = DmpConfig {
        alpha_x: 1000.0,
        ..Default::default()
    };
    match ForcingBasis::<f64>::new(&c) {
        Err(DmpError::Config { field, .. }) => assert_eq!(field, "alpha_x"),
        other => panic!("expected an alpha_x error, got {other:?}"),
    }
}

#[test]
fn fitted_weights_are_scale_free_or_an_error() {
    // The similarity frame is evaluated on v / max|v_j|, so scaling a demonstration by a
    // tiny factor leaves its canonical force, and so its weights, as they are; a huge factor
    // overflows the force itself (inverse dynamics), which is an error, never NaN weights.
    let c = DmpConfig::default();
    let basis = ForcingBasis::<f64>::new(&c).unwrap();
    let unit = fit_weights(&basis, &demo(c.n_steps, 1.0), 1e-8).unwrap();
    let tiny = fit_weights(&basis, &demo(c.n_steps, 1e-170), 1e-8).unwrap();
    for (a, b) in unit.iter().zip(&tiny) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()), "{a} vs {b}");
    }
    match fit_weights(&basis, &demo(c.n_steps, 1e300), 1e-8) {
        Ok(huge) => assert!(huge
            .iter()
            .zip(&unit)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * (1.0 + b.abs()))),
        Err(err) => assert!(matches!(err, DmpError::NonFiniteResult { .. }), "{err:?}"),
    }
}

#[test]
fn a_rollout_that_overflows_is_an_error() {
    let c = DmpConfig::default();
    let force = vec![1e300; c.n_steps * 2];
    let (ends, scale) = ([0.0, 0.0], [1e10, 1e10]);
    let input = RolloutInput {
        force: &force,
        y0: &ends,
        goal: &ends,
        z0: None,
        scale: Some(&scale),
    };
    assert!(matches!(
        rollout(&c, &input, false),
        Err(DmpError::NonFiniteResult { name: "y" })
    ));
}

#[test]
fn a_distance_that_overflows_is_an_error_not_a_saturated_value() {
    let y = [0.0, 0.0, 1.0, 0.0];
    let points = [1e300, 1e300];
    let input = ViaInput {
        y: &y,
        n_steps: 2,
        n_dims: 2,
        points: &points,
        n_points: 1,
    };
    assert!(matches!(
        via_point_distance(&input),
        Err(DmpError::NonFiniteResult { name: "distance" })
    ));
}

#[test]
fn step_counts_and_indices_are_bounded() {
    let c = DmpConfig::default();
    let force = vec![0.0; c.n_steps * 2];
    let (y, z, goal) = ([0.0, 0.0], [0.0, 0.0], [1.0, 1.0]);
    let (first, wrapping, near_end) = ([0u64], [1u64 << 63], [MAX_STEP_INDEX - 3]);
    let at = |k| StepInput {
        y: &y,
        z: &z,
        k,
        force: &force,
        goal: &goal,
        scale: None,
    };
    assert!(matches!(
        step(&c, &at(&first), 10u64.pow(13)),
        Err(DmpError::OutOfRange {
            name: "n_steps",
            ..
        })
    ));
    assert!(matches!(
        step(&c, &at(&wrapping), 1),
        Err(DmpError::OutOfRange { name: "k", .. })
    ));
    let last = step(&c, &at(&near_end), 3).unwrap();
    assert_eq!(last.k, vec![MAX_STEP_INDEX]);
}

#[test]
fn inverse_dynamics_and_adjoints_that_overflow_are_errors() {
    let c = DmpConfig::default();
    let huge: Vec<f64> = (0..c.n_steps * 2)
        .map(|i| if i % 4 == 0 { 1e307 } else { -1e307 })
        .collect();
    assert!(matches!(
        inverse_dynamics(&c, &huge, None, None),
        Err(DmpError::NonFiniteResult { name: "force" })
    ));
    let force = vec![1.0; c.n_steps * 2];
    let scale = [1e300, 1e300];
    let grad = OutputGradients { y: &huge, z: None };
    assert!(matches!(
        rollout_adjoint(&c, &force, Some(&scale), &grad),
        Err(DmpError::NonFiniteResult { .. })
    ));
}

#[test]
fn frames_that_overflow_are_an_error() {
    // The inverse frame of a tiny start-to-goal vector is 1 / |v| = 1e310: infinite in f64.
    let c = DmpConfig::default();
    let (y0, tiny, far) = ([0.0, 0.0], [1e-310, 0.0], [1e308, 0.0]);
    assert_eq!(
        matrices(&c, &y0, &tiny, true),
        Err(DmpError::NonFiniteResult {
            name: "inverse frame"
        })
    );
    assert!(matrices(&c, &y0, &tiny, false).is_ok());
    // goal - y0 overflows for finite endpoints: a result that is not finite, not a shape.
    assert_eq!(
        matrices(&c, &[-1e308, 0.0], &far, false),
        Err(DmpError::NonFiniteResult { name: "goal - y0" })
    );
}

#[test]
fn numbers_in_messages_are_short() {
    let c = DmpConfig {
        alpha_z: 1e300,
        ..Default::default()
    };
    let message = c.validate().unwrap_err().to_string();
    assert!(message.contains("alpha_z = 1e300"), "{message}");
    assert!(message.len() < 400, "{message}");
    assert_eq!(dmp_core::error::shown(0.000123456), "0.000123");
    assert_eq!(dmp_core::error::shown(25.0), "25");
    assert_eq!(dmp_core::error::shown(1.6569), "1.66");
    assert_eq!(dmp_core::error::shown(-2.5e-7), "-2.5e-7");
}
