//! The Python extension `cvae_dmp._core`: thin pyo3 / rust-numpy bindings over the crate.
//!
//! Every function takes C-contiguous float32 or float64 arrays of one dtype (the Python
//! package converts and checks ranks), runs the numerics with the GIL released, and maps
//! each variant of [`DmpError`] to its own exception of the hierarchy rooted at
//! `cvae_dmp.CvaeDmpError` (a `ValueError`), defined here and re-exported by the package.

use numpy::{
    Element, IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::basis::ForcingBasis;
use crate::config::{DmpConfig, Scaling};
use crate::error::DmpError;
use crate::forcing::Endpoints;
use crate::obstacle::BoxInput;
use crate::rollout::{OutputGradients, RolloutInput, StepInput};
use crate::via::ViaInput;
use crate::Real;

create_exception!(
    cvae_dmp,
    CvaeDmpError,
    PyValueError,
    "The base of every error cvae_dmp raises for bad input (a ValueError)."
);
create_exception!(
    cvae_dmp,
    ConfigError,
    CvaeDmpError,
    "A configuration field or option out of its domain (sizes, gains, stability)."
);
create_exception!(
    cvae_dmp,
    ShapeError,
    CvaeDmpError,
    "An array argument of the wrong shape, length or memory layout."
);
create_exception!(
    cvae_dmp,
    DataError,
    CvaeDmpError,
    "Input values (arrays, data files) that cannot be used as they are."
);
create_exception!(
    cvae_dmp,
    NonFiniteError,
    DataError,
    "An input array that holds NaN or an infinity."
);
create_exception!(
    cvae_dmp,
    SingularError,
    DataError,
    "A problem without a unique solution (a singular frame: a goal equal to its start)."
);
create_exception!(
    cvae_dmp,
    OutOfRangeError,
    DataError,
    "An integer argument (an index, a count) outside the range it may take."
);
create_exception!(
    cvae_dmp,
    NonFiniteResultError,
    DataError,
    "Finite inputs whose result overflowed or is not finite."
);
create_exception!(
    cvae_dmp,
    ModelFileError,
    CvaeDmpError,
    "A model file that cannot be read or whose content is inconsistent."
);

impl From<DmpError> for PyErr {
    fn from(err: DmpError) -> PyErr {
        let message = err.to_string();
        match err {
            DmpError::Config { .. } => ConfigError::new_err(message),
            DmpError::Shape { .. } => ShapeError::new_err(message),
            DmpError::NonFinite { .. } => NonFiniteError::new_err(message),
            DmpError::Singular(_) => SingularError::new_err(message),
            DmpError::OutOfRange { .. } => OutOfRangeError::new_err(message),
            DmpError::Value { .. } => DataError::new_err(message),
            DmpError::NonFiniteResult { .. } => NonFiniteResultError::new_err(message),
        }
    }
}

/// A validated configuration of the discrete system (`DmpConfig` of the crate).
#[pyclass(frozen, name = "Config", module = "cvae_dmp._core")]
struct Config {
    inner: DmpConfig,
    basis64: ForcingBasis<f64>,
    basis32: ForcingBasis<f32>,
}

#[pymethods]
impl Config {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_dims: &Bound<'_, PyAny>,
        n_basis: &Bound<'_, PyAny>,
        n_steps: &Bound<'_, PyAny>,
        alpha_z: f64,
        beta_z: f64,
        alpha_x: f64,
        tau: f64,
        run_time: f64,
        scaling: &str,
        spatial_dims: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let inner = DmpConfig {
            n_dims: count("n_dims", n_dims)?,
            n_basis: count("n_basis", n_basis)?,
            n_steps: count("n_steps", n_steps)?,
            alpha_z,
            beta_z,
            alpha_x,
            tau,
            run_time,
            scaling: scaling.parse::<Scaling>()?,
            spatial_dims: count("spatial_dims", spatial_dims)?,
        };
        Ok(Config {
            basis64: ForcingBasis::new(&inner)?,
            basis32: ForcingBasis::new(&inner)?,
            inner,
        })
    }
}

/// A non-negative count from a Python integer; a `ConfigError` names the field.
fn count(field: &'static str, value: &Bound<'_, PyAny>) -> PyResult<usize> {
    value
        .extract::<u64>()
        .ok()
        .and_then(|v| usize::try_from(v).ok())
        .ok_or_else(|| {
            DmpError::Config {
                field,
                message: format!(
                    "must be a non-negative integer below 2^64, got {}",
                    value
                        .extract::<f64>()
                        .map(crate::error::shown)
                        .unwrap_or_else(
                            |_| "a value that is not a number of the float range".to_string()
                        )
                ),
            }
            .into()
        })
}

/// A float element type of the Python package, with its precomputed basis.
trait Float: Real + Element {
    fn basis(config: &Config) -> &ForcingBasis<Self>;
}

impl Float for f32 {
    fn basis(config: &Config) -> &ForcingBasis<f32> {
        &config.basis32
    }
}

impl Float for f64 {
    fn basis(config: &Config) -> &ForcingBasis<f64> {
        &config.basis64
    }
}

fn has_dtype<T: Float>(array: &Bound<'_, PyAny>) -> bool {
    array.cast::<PyArrayDyn<T>>().is_ok()
}

/// Runs `$f::<f64>` or `$f::<f32>` after the dtype of `$probe`.
macro_rules! by_dtype {
    ($probe:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        if $crate::python::has_dtype::<f64>($probe) {
            $f::<f64>($($arg),*)
        } else if $crate::python::has_dtype::<f32>($probe) {
            $f::<f32>($($arg),*)
        } else {
            Err(pyo3::exceptions::PyTypeError::new_err(
                "expected a float32 or float64 numpy array",
            ))
        }
    };
}

mod orientation;

/// A read-only view of `array`; a `TypeError` names it when its dtype is not `T`.
fn read<'py, T: Float>(
    array: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<PyReadonlyArrayDyn<'py, T>> {
    array.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected a numpy array of {}",
            std::any::type_name::<T>()
        ))
    })
}

fn read_optional<'py, T: Float>(
    array: Option<&Bound<'py, PyAny>>,
    name: &str,
) -> PyResult<Option<PyReadonlyArrayDyn<'py, T>>> {
    array.map(|a| read(a, name)).transpose()
}

/// The values of a C-contiguous array.
fn values<'a, T: Float>(array: &'a PyReadonlyArrayDyn<'_, T>, name: &str) -> PyResult<&'a [T]> {
    array
        .as_slice()
        .map_err(|_| ShapeError::new_err(format!("{name}: must be C-contiguous")))
}

fn optional_values<'a, T: Float>(
    array: &'a Option<PyReadonlyArrayDyn<'_, T>>,
    name: &str,
) -> PyResult<Option<&'a [T]>> {
    array.as_ref().map(|a| values(a, name)).transpose()
}

/// The batch size of an array that must have `rank` dimensions.
fn batch_of<T: Float>(
    array: &PyReadonlyArrayDyn<'_, T>,
    name: &str,
    rank: usize,
) -> PyResult<usize> {
    match array.shape() {
        [batch, ..] if array.ndim() == rank => Ok(*batch),
        shape => Err(ShapeError::new_err(format!(
            "{name}: expected {rank} dimensions, got shape {shape:?}"
        ))),
    }
}

/// A new numpy array of shape `shape` holding `data`.
fn array<'py, T: Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(data.into_pyarray(py).reshape(shape.to_vec())?.into_any())
}

fn tuple<'py>(py: Python<'py>, items: Vec<Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyTuple::new(py, items)?.into_any())
}

/// The phase at the sample times, shape `(L,)`.
#[pyfunction]
fn phase<'py>(py: Python<'py>, config: &Config) -> PyResult<Bound<'py, PyAny>> {
    let x = crate::phase::phase(&config.inner);
    let n = x.len();
    array(py, x, &[n])
}

/// The basis matrix `psi_i(x_k) / sum_j psi_j(x_k)`, shape `(L, N)`.
#[pyfunction]
fn basis<'py>(py: Python<'py>, config: &Config) -> PyResult<Bound<'py, PyAny>> {
    let phi = crate::basis::basis_matrix(&config.inner);
    let (l, n) = phi.shape();
    array(py, phi.transpose().as_slice().to_vec(), &[l, n])
}

/// The centres `(N,)` and widths `(N,)` of the basis functions.
#[pyfunction]
fn basis_parameters<'py>(py: Python<'py>, config: &Config) -> PyResult<Bound<'py, PyAny>> {
    let n = config.inner.n_basis;
    let centres = array(py, crate::basis::centres(&config.inner), &[n])?;
    let widths = array(py, crate::basis::widths(&config.inner), &[n])?;
    tuple(py, vec![centres, widths])
}

fn rollout_typed<'py, T: Float>(
    py: Python<'py>,
    config: &DmpConfig,
    required: [&Bound<'py, PyAny>; 3],
    optional: [Option<&Bound<'py, PyAny>>; 2],
    with_z: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let ([force, y0, goal], [z0, scale]) = (required, optional);
    let force = read::<T>(force, "force")?;
    let (y0, goal) = (read::<T>(y0, "y0")?, read::<T>(goal, "goal")?);
    let (z0, scale) = (
        read_optional::<T>(z0, "z0")?,
        read_optional::<T>(scale, "scale")?,
    );
    let input = RolloutInput {
        force: values(&force, "force")?,
        y0: values(&y0, "y0")?,
        goal: values(&goal, "goal")?,
        z0: optional_values(&z0, "z0")?,
        scale: optional_values(&scale, "scale")?,
    };
    let out = py.detach(|| crate::rollout::rollout(config, &input, with_z))?;
    let shape = force.shape().to_vec();
    let y = array(py, out.y, &shape)?;
    match out.z {
        Some(z) => tuple(py, vec![y, array(py, z, &shape)?]),
        None => Ok(y),
    }
}

/// Rolls out forces `(B, L, d)` from `y0`, `goal` (and `z0`, `scale`) `(B, d)`: positions
/// `(B, L, d)`, or `(positions, z)` with `with_z`.
#[pyfunction]
#[pyo3(signature = (config, force, y0, goal, z0=None, scale=None, with_z=false))]
#[allow(clippy::too_many_arguments)]
fn rollout<'py>(
    py: Python<'py>,
    config: &Config,
    force: &Bound<'py, PyAny>,
    y0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    z0: Option<&Bound<'py, PyAny>>,
    scale: Option<&Bound<'py, PyAny>>,
    with_z: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let (required, optional) = ([force, y0, goal], [z0, scale]);
    by_dtype!(
        force,
        rollout_typed(py, &config.inner, required, optional, with_z)
    )
}

fn rollout_adjoint_typed<'py, T: Float>(
    py: Python<'py>,
    config: &DmpConfig,
    force: &Bound<'py, PyAny>,
    scale: Option<&Bound<'py, PyAny>>,
    grad_y: &Bound<'py, PyAny>,
    grad_z: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let force = read::<T>(force, "force")?;
    let scale = read_optional::<T>(scale, "scale")?;
    let grad_y = read::<T>(grad_y, "grad_y")?;
    let grad_z = read_optional::<T>(grad_z, "grad_z")?;
    let (f, s) = (values(&force, "force")?, optional_values(&scale, "scale")?);
    let grad = OutputGradients {
        y: values(&grad_y, "grad_y")?,
        z: optional_values(&grad_z, "grad_z")?,
    };
    let g = py.detach(|| crate::rollout::rollout_adjoint(config, f, s, &grad))?;
    let shape = force.shape().to_vec();
    let rows = [batch_of(&force, "force", 3)?, config.n_dims];
    let items = vec![
        array(py, g.force, &shape)?,
        array(py, g.y0, &rows)?,
        array(py, g.z0, &rows)?,
        array(py, g.goal, &rows)?,
        array(py, g.scale, &rows)?,
    ];
    tuple(py, items)
}

/// Gradients through `rollout`: `(d force, d y0, d z0, d goal, d scale)`.
#[pyfunction]
#[pyo3(signature = (config, force, scale, grad_y, grad_z=None))]
fn rollout_adjoint<'py>(
    py: Python<'py>,
    config: &Config,
    force: &Bound<'py, PyAny>,
    scale: Option<&Bound<'py, PyAny>>,
    grad_y: &Bound<'py, PyAny>,
    grad_z: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(
        force,
        rollout_adjoint_typed(py, &config.inner, force, scale, grad_y, grad_z)
    )
}

fn inverse_dynamics_typed<'py, T: Float>(
    py: Python<'py>,
    config: &DmpConfig,
    y: &Bound<'py, PyAny>,
    goal: Option<&Bound<'py, PyAny>>,
    z0: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let y = read::<T>(y, "y")?;
    let (goal, z0) = (
        read_optional::<T>(goal, "goal")?,
        read_optional::<T>(z0, "z0")?,
    );
    let (yv, g, z) = (
        values(&y, "y")?,
        optional_values(&goal, "goal")?,
        optional_values(&z0, "z0")?,
    );
    let force = py.detach(|| crate::rollout::inverse_dynamics(config, yv, g, z))?;
    array(py, force, y.shape())
}

/// The force `(B, L, d)` that reproduces positions `y` `(B, L, d)` exactly.
#[pyfunction]
#[pyo3(signature = (config, y, goal=None, z0=None))]
fn inverse_dynamics<'py>(
    py: Python<'py>,
    config: &Config,
    y: &Bound<'py, PyAny>,
    goal: Option<&Bound<'py, PyAny>>,
    z0: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, inverse_dynamics_typed(py, &config.inner, y, goal, z0))
}

fn step_typed<'py, T: Float>(
    py: Python<'py>,
    config: &DmpConfig,
    required: [&Bound<'py, PyAny>; 4],
    scale: Option<&Bound<'py, PyAny>>,
    k: &Bound<'py, PyAny>,
    n_steps: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let [y, z, force, goal] = required;
    let (y, z) = (read::<T>(y, "y")?, read::<T>(z, "z")?);
    let (force, goal) = (read::<T>(force, "force")?, read::<T>(goal, "goal")?);
    let scale = read_optional::<T>(scale, "scale")?;
    let k: PyReadonlyArrayDyn<'py, u64> = k
        .extract()
        .map_err(|_| PyTypeError::new_err("k: expected a numpy array of uint64"))?;
    let input = StepInput {
        y: values(&y, "y")?,
        z: values(&z, "z")?,
        k: k.as_slice()
            .map_err(|_| ShapeError::new_err("k: must be C-contiguous"))?,
        force: values(&force, "force")?,
        goal: values(&goal, "goal")?,
        scale: optional_values(&scale, "scale")?,
    };
    let state = py.detach(|| crate::rollout::step(config, &input, n_steps))?;
    let shape = y.shape().to_vec();
    let n = state.k.len();
    let items = vec![
        array(py, state.y, &shape)?,
        array(py, state.z, &shape)?,
        array(py, state.k, &[n])?,
    ];
    tuple(py, items)
}

/// Advances states `y`, `z` `(B, d)` at sample indices `k` `(B,)` by `n_steps`:
/// `(y, z, k + n_steps)`.
#[pyfunction]
#[pyo3(signature = (config, y, z, k, force, goal, scale=None, n_steps=1))]
#[allow(clippy::too_many_arguments)]
fn step<'py>(
    py: Python<'py>,
    config: &Config,
    y: &Bound<'py, PyAny>,
    z: &Bound<'py, PyAny>,
    k: &Bound<'py, PyAny>,
    force: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    scale: Option<&Bound<'py, PyAny>>,
    n_steps: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let required = [y, z, force, goal];
    by_dtype!(
        y,
        step_typed(py, &config.inner, required, scale, k, n_steps)
    )
}

fn forcing_typed<'py, T: Float>(
    py: Python<'py>,
    config: &Config,
    weights: &Bound<'py, PyAny>,
    y0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    grad_force: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let weights = read::<T>(weights, "weights")?;
    let (y0, goal) = (read::<T>(y0, "y0")?, read::<T>(goal, "goal")?);
    let grad_force = read_optional::<T>(grad_force, "grad_force")?;
    let w = values(&weights, "weights")?;
    let endpoints = Endpoints {
        y0: values(&y0, "y0")?,
        goal: values(&goal, "goal")?,
    };
    let batch = batch_of(&weights, "weights", 3)?;
    let basis = T::basis(config);
    let (d, l) = (config.inner.n_dims, config.inner.n_steps);
    match optional_values(&grad_force, "grad_force")? {
        None => {
            let force = py.detach(|| crate::forcing::forcing(basis, w, &endpoints))?;
            array(py, force, &[batch, l, d])
        }
        Some(gf) => {
            let g = py.detach(|| crate::forcing::forcing_vjp(basis, w, &endpoints, gf))?;
            let items = vec![
                array(py, g.weights, weights.shape())?,
                array(py, g.y0, &[batch, d])?,
                array(py, g.goal, &[batch, d])?,
            ];
            tuple(py, items)
        }
    }
}

/// The forcing `(B, L, d)` of weights `(B, d, N)` for starts and goals `(B, d)`.
#[pyfunction]
fn forcing<'py>(
    py: Python<'py>,
    config: &Config,
    weights: &Bound<'py, PyAny>,
    y0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(weights, forcing_typed(py, config, weights, y0, goal, None))
}

/// Gradients through `forcing` for `grad_force` `(B, L, d)`: `(d weights, d y0, d goal)`.
#[pyfunction]
fn forcing_vjp<'py>(
    py: Python<'py>,
    config: &Config,
    weights: &Bound<'py, PyAny>,
    y0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    grad_force: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(
        weights,
        forcing_typed(py, config, weights, y0, goal, Some(grad_force))
    )
}

fn fit_weights_typed<'py, T: Float>(
    py: Python<'py>,
    config: &Config,
    y: &Bound<'py, PyAny>,
    regularization: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let y = read::<T>(y, "y")?;
    let yv = values(&y, "y")?;
    let weights =
        py.detach(|| crate::forcing::fit_weights(T::basis(config), yv, regularization))?;
    let (d, n) = (config.inner.n_dims, config.inner.n_basis);
    array(py, weights, &[batch_of(&y, "y", 3)?, d, n])
}

/// Ridge least-squares weights `(B, d, N)` of demonstrations `(B, L, d)`.
#[pyfunction]
fn fit_weights<'py>(
    py: Python<'py>,
    config: &Config,
    y: &Bound<'py, PyAny>,
    regularization: f64,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, fit_weights_typed(py, config, y, regularization))
}

fn frame_matrices_typed<'py, T: Float>(
    py: Python<'py>,
    config: &Config,
    y0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    inverse: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let y0 = read::<T>(y0, "y0")?;
    let goal = read::<T>(goal, "goal")?;
    let d = config.inner.n_dims;
    let batch = batch_of(&y0, "y0", 2)?;
    for (name, a) in [("y0", &y0), ("goal", &goal)] {
        if a.shape() != [batch, d] {
            return Err(ShapeError::new_err(format!(
                "{name}: expected shape ({batch}, {d}), got {:?}",
                a.shape()
            )));
        }
    }
    let (y0v, goalv) = (values(&y0, "y0")?, values(&goal, "goal")?);
    let matrices = py.detach(|| crate::frame::matrices(&config.inner, y0v, goalv, inverse))?;
    array(py, matrices, &[batch, d, d])
}

/// The frames `S(y0, g)` (or their inverses) `(B, d, d)` of starts and goals `(B, d)`.
#[pyfunction]
fn frame_matrices<'py>(
    py: Python<'py>,
    config: &Config,
    y0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    inverse: bool,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y0, frame_matrices_typed(py, config, y0, goal, inverse))
}

fn via_typed<'py, T: Float>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    points: &Bound<'py, PyAny>,
    grad: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let y = read::<T>(y, "y")?;
    let points = read::<T>(points, "points")?;
    let grad = read_optional::<T>(grad, "grad")?;
    let (ys, ps) = (y.shape().to_vec(), points.shape().to_vec());
    if ys.len() != 3 || ps.len() != 3 {
        return Err(ShapeError::new_err(
            "y must be (B, L, d) and points (P, M, d)",
        ));
    }
    let input = ViaInput {
        y: values(&y, "y")?,
        n_steps: ys[1],
        n_dims: ys[2],
        points: values(&points, "points")?,
        n_points: ps[1],
    };
    match optional_values(&grad, "grad")? {
        None => {
            let dist = py.detach(|| crate::via::via_point_distance(&input))?;
            array(py, dist, &[ys[0], ps[1]])
        }
        Some(g) => {
            let grads = py.detach(|| crate::via::via_point_distance_vjp(&input, g))?;
            let items = vec![
                array(py, grads.y, &ys)?,
                array(py, grads.points, &[ys[0], ps[1], ps[2]])?,
            ];
            tuple(py, items)
        }
    }
}

/// Distances `(B, M)` from points `(P, M, d)` (`P` = 1 or `B`) to trajectories `(B, L, d)`.
#[pyfunction]
fn via_point_distance<'py>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    points: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, via_typed(py, y, points, None))
}

/// Gradients through `via_point_distance` for `grad` `(B, M)`: `(d y (B, L, d), d points
/// (B, M, d))`.
#[pyfunction]
fn via_point_distance_vjp<'py>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    points: &Bound<'py, PyAny>,
    grad: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, via_typed(py, y, points, Some(grad)))
}

fn boxes_typed<'py, T: Float>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    centres: &Bound<'py, PyAny>,
    half_extents: &Bound<'py, PyAny>,
    grad: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let y = read::<T>(y, "y")?;
    let centres = read::<T>(centres, "centres")?;
    let half_extents = read::<T>(half_extents, "half_extents")?;
    let grad = read_optional::<T>(grad, "grad")?;
    let (ys, cs) = (y.shape().to_vec(), centres.shape().to_vec());
    if ys.len() != 3 || cs.len() != 3 || half_extents.shape() != cs.as_slice() {
        return Err(ShapeError::new_err(
            "y must be (B, L, d), centres and half_extents (P, M, k) alike",
        ));
    }
    let input = BoxInput {
        y: values(&y, "y")?,
        n_steps: ys[1],
        n_dims: ys[2],
        centres: values(&centres, "centres")?,
        half_extents: values(&half_extents, "half_extents")?,
        n_boxes: cs[1],
        box_dims: cs[2],
    };
    match optional_values(&grad, "grad")? {
        None => {
            let depths = py.detach(|| crate::obstacle::box_penetration(&input))?;
            array(py, depths, &[ys[0], cs[1], ys[1]])
        }
        Some(g) => {
            let grads = py.detach(|| crate::obstacle::box_penetration_vjp(&input, g))?;
            let boxes = [ys[0], cs[1], cs[2]];
            let items = vec![
                array(py, grads.y, &ys)?,
                array(py, grads.centres, &boxes)?,
                array(py, grads.half_extents, &boxes)?,
            ];
            tuple(py, items)
        }
    }
}

/// Depths `(B, M, L)` of the samples of trajectories `(B, L, d)` inside boxes (centres and
/// half extents `(P, M, k)`, `P` = 1 or `B`, on the first `k` dimensions).
#[pyfunction]
fn box_penetration<'py>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    centres: &Bound<'py, PyAny>,
    half_extents: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, boxes_typed(py, y, centres, half_extents, None))
}

/// Gradients through `box_penetration` for `grad` `(B, M, L)`: `(d y (B, L, d), d centres
/// (B, M, k), d half_extents (B, M, k))`.
#[pyfunction]
fn box_penetration_vjp<'py>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    centres: &Bound<'py, PyAny>,
    half_extents: &Bound<'py, PyAny>,
    grad: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    by_dtype!(y, boxes_typed(py, y, centres, half_extents, Some(grad)))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("CvaeDmpError", py.get_type::<CvaeDmpError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("ShapeError", py.get_type::<ShapeError>())?;
    m.add("DataError", py.get_type::<DataError>())?;
    m.add("NonFiniteError", py.get_type::<NonFiniteError>())?;
    m.add("SingularError", py.get_type::<SingularError>())?;
    m.add("OutOfRangeError", py.get_type::<OutOfRangeError>())?;
    m.add(
        "NonFiniteResultError",
        py.get_type::<NonFiniteResultError>(),
    )?;
    m.add("ModelFileError", py.get_type::<ModelFileError>())?;
    m.add_class::<Config>()?;
    m.add_function(wrap_pyfunction!(phase, m)?)?;
    m.add_function(wrap_pyfunction!(basis, m)?)?;
    m.add_function(wrap_pyfunction!(basis_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(rollout, m)?)?;
    m.add_function(wrap_pyfunction!(rollout_adjoint, m)?)?;
    m.add_function(wrap_pyfunction!(inverse_dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(step, m)?)?;
    m.add_function(wrap_pyfunction!(forcing, m)?)?;
    m.add_function(wrap_pyfunction!(forcing_vjp, m)?)?;
    m.add_function(wrap_pyfunction!(fit_weights, m)?)?;
    m.add_function(wrap_pyfunction!(frame_matrices, m)?)?;
    m.add_function(wrap_pyfunction!(via_point_distance, m)?)?;
    m.add_function(wrap_pyfunction!(via_point_distance_vjp, m)?)?;
    m.add_function(wrap_pyfunction!(box_penetration, m)?)?;
    m.add_function(wrap_pyfunction!(box_penetration_vjp, m)?)?;
    orientation::register(m)?;
    Ok(())
}
