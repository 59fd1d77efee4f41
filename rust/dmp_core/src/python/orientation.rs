//! The bindings of [`crate::orientation`]: unit-quaternion DMPs, `orientation_*` in
//! `cvae_dmp._core`. Quaternions `(B, L, 4)` or `(B, 4)`, tangent arrays `(B, L, 3)` or `(B, 3)`.

use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

use super::{
    array, batch_of, optional_values, read, read_optional, tuple, values, Config, Float, ShapeError,
};
use crate::config::DmpConfig;
use crate::orientation::{self, Formulation, OrientationInput, OrientationStepInput};

/// The shape of `array` with its last axis replaced by `last`.
fn with_last(array: &PyReadonlyArrayDyn<'_, impl Float>, last: usize) -> Vec<usize> {
    let mut shape = array.shape().to_vec();
    if let Some(axis) = shape.last_mut() {
        *axis = last;
    }
    shape
}

fn map_typed<'py, T: Float>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    grad: Option<&Bound<'py, PyAny>>,
    to_tangent: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let name = if to_tangent { "q" } else { "y" };
    let points = read::<T>(points, name)?;
    let goal = read::<T>(goal, "goal")?;
    let grad = read_optional::<T>(grad, "grad")?;
    let (p, g) = (values(&points, name)?, values(&goal, "goal")?);
    let shape = with_last(&points, if to_tangent { 3 } else { 4 });
    match optional_values(&grad, "grad")? {
        None => {
            let out = if to_tangent {
                py.detach(|| orientation::log_map(p, g))?
            } else {
                py.detach(|| orientation::exp_map(p, g))?
            };
            array(py, out, &shape)
        }
        Some(grad) => {
            let out = if to_tangent {
                py.detach(|| orientation::log_map_vjp(p, g, grad))?
            } else {
                py.detach(|| orientation::exp_map_vjp(p, g, grad))?
            };
            let items = vec![
                array(py, out.points, points.shape())?,
                array(py, out.goal, goal.shape())?,
            ];
            tuple(py, items)
        }
    }
}

/// Rotation vectors `2 log(q ⊗ conj(g))` `(B, M, 3)` of quaternions `(B, M, 4)` from goals `(B, 4)`.
#[pyfunction]
fn orientation_log_map<'py>(
    py: Python<'py>,
    q: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(q, map_typed(py, q, goal, None, true))
}

/// Gradients through `orientation_log_map` for `grad` `(B, M, 3)`: `(d q, d goal)`.
#[pyfunction]
fn orientation_log_map_vjp<'py>(
    py: Python<'py>,
    q: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    grad: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(q, map_typed(py, q, goal, Some(grad), true))
}

/// Unit quaternions `exp(y / 2) ⊗ g` `(B, M, 4)` of rotation vectors `(B, M, 3)` from goals `(B, 4)`.
#[pyfunction]
fn orientation_exp_map<'py>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, map_typed(py, y, goal, None, false))
}

/// Gradients through `orientation_exp_map` for `grad` `(B, M, 4)`: `(d y, d goal)`.
#[pyfunction]
fn orientation_exp_map_vjp<'py>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    grad: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, map_typed(py, y, goal, Some(grad), false))
}

/// The arrays of an orientation rollout: force, q0, goal, and the optional z0 and scale.
type RolloutArrays<'a, 'py> = (
    [&'a Bound<'py, PyAny>; 3],
    [Option<&'a Bound<'py, PyAny>>; 2],
);

fn rollout_typed<'py, T: Float>(
    py: Python<'py>,
    config: &DmpConfig,
    formulation: Formulation,
    (required, optional): RolloutArrays<'_, 'py>,
    grad: Option<(&Bound<'py, PyAny>, Option<&Bound<'py, PyAny>>)>,
    with_z: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let ([force, q0, goal], [z0, scale]) = (required, optional);
    let force = read::<T>(force, "force")?;
    let (q0, goal) = (read::<T>(q0, "q0")?, read::<T>(goal, "goal")?);
    let (z0, scale) = (
        read_optional::<T>(z0, "z0")?,
        read_optional::<T>(scale, "scale")?,
    );
    let input = OrientationInput {
        force: values(&force, "force")?,
        q0: values(&q0, "q0")?,
        goal: values(&goal, "goal")?,
        z0: optional_values(&z0, "z0")?,
        scale: optional_values(&scale, "scale")?,
    };
    let shape = force.shape().to_vec();
    match grad {
        None => {
            let out = py.detach(|| orientation::rollout(config, formulation, &input, with_z))?;
            let q = array(py, out.q, &with_last(&force, 4))?;
            match out.z {
                Some(z) => tuple(py, vec![q, array(py, z, &shape)?]),
                None => Ok(q),
            }
        }
        Some((grad_q, grad_z)) => {
            let grad_q = read::<T>(grad_q, "grad_q")?;
            let grad_z = read_optional::<T>(grad_z, "grad_z")?;
            let (gq, gz) = (
                values(&grad_q, "grad_q")?,
                optional_values(&grad_z, "grad_z")?,
            );
            let g =
                py.detach(|| orientation::rollout_adjoint(config, formulation, &input, gq, gz))?;
            let batch = batch_of(&force, "force", 3)?;
            let items = vec![
                array(py, g.force, &shape)?,
                array(py, g.q0, &[batch, 4])?,
                array(py, g.z0, &[batch, 3])?,
                array(py, g.goal, &[batch, 4])?,
                array(py, g.scale, &[batch, 3])?,
            ];
            tuple(py, items)
        }
    }
}

/// Rolls out tangent forces `(B, L, 3)` from `q0` and `goal` `(B, 4)` (and `z0`, `scale`
/// `(B, 3)`): orientations `(B, L, 4)`, or `(orientations, z)` with `with_z`.
#[pyfunction]
#[pyo3(signature = (config, formulation, force, q0, goal, z0=None, scale=None, with_z=false))]
#[allow(clippy::too_many_arguments)]
fn orientation_rollout<'py>(
    py: Python<'py>,
    config: &Config,
    formulation: &str,
    force: &Bound<'py, PyAny>,
    q0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    z0: Option<&Bound<'py, PyAny>>,
    scale: Option<&Bound<'py, PyAny>>,
    with_z: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let arrays = ([force, q0, goal], [z0, scale]);
    by_dtype!(
        force,
        rollout_typed(
            py,
            &config.inner,
            formulation.parse()?,
            arrays,
            None,
            with_z
        )
    )
}

/// Gradients through `orientation_rollout` for `grad_q` `(B, L, 4)` (and `grad_z`
/// `(B, L, 3)`): `(d force, d q0, d z0, d goal, d scale)`.
#[pyfunction]
#[pyo3(signature = (config, formulation, force, q0, goal, z0, scale, grad_q, grad_z=None))]
#[allow(clippy::too_many_arguments)]
fn orientation_rollout_adjoint<'py>(
    py: Python<'py>,
    config: &Config,
    formulation: &str,
    force: &Bound<'py, PyAny>,
    q0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    z0: Option<&Bound<'py, PyAny>>,
    scale: Option<&Bound<'py, PyAny>>,
    grad_q: &Bound<'py, PyAny>,
    grad_z: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let arrays = ([force, q0, goal], [z0, scale]);
    by_dtype!(
        force,
        rollout_typed(
            py,
            &config.inner,
            formulation.parse()?,
            arrays,
            Some((grad_q, grad_z)),
            false
        )
    )
}

fn inverse_typed<'py, T: Float>(
    py: Python<'py>,
    config: &DmpConfig,
    formulation: Formulation,
    q: &Bound<'py, PyAny>,
    goal: Option<&Bound<'py, PyAny>>,
    z0: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let q = read::<T>(q, "q")?;
    let (goal, z0) = (
        read_optional::<T>(goal, "goal")?,
        read_optional::<T>(z0, "z0")?,
    );
    let (qv, g, z) = (
        values(&q, "q")?,
        optional_values(&goal, "goal")?,
        optional_values(&z0, "z0")?,
    );
    let force = py.detach(|| orientation::inverse_dynamics(config, formulation, qv, g, z))?;
    array(py, force, &with_last(&q, 3))
}

/// The tangent force `(B, L, 3)` that reproduces orientations `q` `(B, L, 4)` exactly.
#[pyfunction]
#[pyo3(signature = (config, formulation, q, goal=None, z0=None))]
fn orientation_inverse_dynamics<'py>(
    py: Python<'py>,
    config: &Config,
    formulation: &str,
    q: &Bound<'py, PyAny>,
    goal: Option<&Bound<'py, PyAny>>,
    z0: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let formulation = formulation.parse()?;
    by_dtype!(
        q,
        inverse_typed(py, &config.inner, formulation, q, goal, z0)
    )
}

fn step_typed<'py, T: Float>(
    py: Python<'py>,
    config: &DmpConfig,
    formulation: Formulation,
    required: [&Bound<'py, PyAny>; 4],
    scale: Option<&Bound<'py, PyAny>>,
    k: &Bound<'py, PyAny>,
    n_steps: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let [q, z, force, goal] = required;
    let (q, z) = (read::<T>(q, "q")?, read::<T>(z, "z")?);
    let (force, goal) = (read::<T>(force, "force")?, read::<T>(goal, "goal")?);
    let scale = read_optional::<T>(scale, "scale")?;
    let k: PyReadonlyArrayDyn<'py, u64> = k
        .extract()
        .map_err(|_| PyTypeError::new_err("k: expected a numpy array of uint64"))?;
    let input = OrientationStepInput {
        q: values(&q, "q")?,
        z: values(&z, "z")?,
        k: k.as_slice()
            .map_err(|_| ShapeError::new_err("k: must be C-contiguous"))?,
        force: values(&force, "force")?,
        goal: values(&goal, "goal")?,
        scale: optional_values(&scale, "scale")?,
    };
    let state = py.detach(|| orientation::step(config, formulation, &input, n_steps))?;
    let n = state.k.len();
    let items = vec![
        array(py, state.q, &[n, 4])?,
        array(py, state.z, &[n, 3])?,
        array(py, state.k, &[n])?,
    ];
    tuple(py, items)
}

/// Advances orientations `q` `(B, 4)`, scaled velocities `z` `(B, 3)` at sample indices
/// `k` `(B,)` by `n_steps`: `(q, z, k + n_steps)`.
#[pyfunction]
#[pyo3(signature = (config, formulation, q, z, k, force, goal, scale=None, n_steps=1))]
#[allow(clippy::too_many_arguments)]
fn orientation_step<'py>(
    py: Python<'py>,
    config: &Config,
    formulation: &str,
    q: &Bound<'py, PyAny>,
    z: &Bound<'py, PyAny>,
    k: &Bound<'py, PyAny>,
    force: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    scale: Option<&Bound<'py, PyAny>>,
    n_steps: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let required = [q, z, force, goal];
    by_dtype!(
        q,
        step_typed(
            py,
            &config.inner,
            formulation.parse()?,
            required,
            scale,
            k,
            n_steps
        )
    )
}

fn forcing_typed<'py, T: Float>(
    py: Python<'py>,
    config: &Config,
    [weights, q0, goal]: [&Bound<'py, PyAny>; 3],
    grad_force: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let weights = read::<T>(weights, "weights")?;
    let (q0, goal) = (read::<T>(q0, "q0")?, read::<T>(goal, "goal")?);
    let grad_force = read_optional::<T>(grad_force, "grad_force")?;
    let (w, q0v, gv) = (
        values(&weights, "weights")?,
        values(&q0, "q0")?,
        values(&goal, "goal")?,
    );
    let batch = batch_of(&weights, "weights", 3)?;
    let basis = T::basis(config);
    match optional_values(&grad_force, "grad_force")? {
        None => {
            let force = py.detach(|| orientation::forcing(basis, w, q0v, gv))?;
            array(py, force, &[batch, config.inner.n_steps, 3])
        }
        Some(gf) => {
            let g = py.detach(|| orientation::forcing_vjp(basis, w, q0v, gv, gf))?;
            let items = vec![
                array(py, g.weights, weights.shape())?,
                array(py, g.q0, &[batch, 4])?,
                array(py, g.goal, &[batch, 4])?,
            ];
            tuple(py, items)
        }
    }
}

/// The tangent forcing `(B, L, 3)` of weights `(B, 3, N)` for starts and goals `(B, 4)`.
#[pyfunction]
fn orientation_forcing<'py>(
    py: Python<'py>,
    config: &Config,
    weights: &Bound<'py, PyAny>,
    q0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(
        weights,
        forcing_typed(py, config, [weights, q0, goal], None)
    )
}

/// Gradients through `orientation_forcing` for `grad_force` `(B, L, 3)`:
/// `(d weights, d q0, d goal)`.
#[pyfunction]
fn orientation_forcing_vjp<'py>(
    py: Python<'py>,
    config: &Config,
    weights: &Bound<'py, PyAny>,
    q0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    grad_force: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(
        weights,
        forcing_typed(py, config, [weights, q0, goal], Some(grad_force))
    )
}

fn fit_typed<'py, T: Float>(
    py: Python<'py>,
    config: &Config,
    formulation: Formulation,
    q: &Bound<'py, PyAny>,
    regularization: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let q = read::<T>(q, "q")?;
    let qv = values(&q, "q")?;
    let weights =
        py.detach(|| orientation::fit_weights(T::basis(config), formulation, qv, regularization))?;
    array(
        py,
        weights,
        &[batch_of(&q, "q", 3)?, 3, config.inner.n_basis],
    )
}

/// Ridge least-squares weights `(B, 3, N)` of orientation tracks `(B, L, 4)`.
#[pyfunction]
fn orientation_fit_weights<'py>(
    py: Python<'py>,
    config: &Config,
    formulation: &str,
    q: &Bound<'py, PyAny>,
    regularization: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let formulation = formulation.parse()?;
    by_dtype!(q, fit_typed(py, config, formulation, q, regularization))
}

/// Adds the `orientation_*` functions to the module.
pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(orientation_log_map, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_exp_map, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_log_map_vjp, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_exp_map_vjp, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_rollout_adjoint, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_inverse_dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_step, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_forcing, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_forcing_vjp, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_fit_weights, m)?)?;
    Ok(())
}
