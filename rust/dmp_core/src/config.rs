//! The parameters of the discrete DMP and of the scaling of its forcing term.

use std::fmt;
use std::str::FromStr;

use crate::error::{shown, DmpError, Result};

/// How the forcing term is mapped from its canonical frame to a start `y0` and a goal `g`.
///
/// The frame `S(y0, g)` is a `d x d` matrix applied to the canonical force; it acts on the
/// spatial group (the first `spatial_dims` dimensions) and is the identity on the others.
/// On that group `None` is the identity, `Paper` is `diag(g - y0)` (Ijspeert's scaling,
/// singular where `g == y0` in a dimension), `Similarity` is the rotation and uniform scaling
/// that maps the first unit vector onto `g - y0` (one to three dimensions; in three the
/// minimal rotation), and `Upright` (three dimensions) is the planar similarity of the
/// horizontal part with the vertical kept as it is (see [`crate::frame`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scaling {
    None,
    Paper,
    Similarity,
    Upright,
}

/// Every scaling, in the order of their names in messages.
pub const SCALINGS: [Scaling; 4] = [
    Scaling::None,
    Scaling::Paper,
    Scaling::Similarity,
    Scaling::Upright,
];

impl Scaling {
    /// The name used in configuration files and by the Python package.
    pub fn name(self) -> &'static str {
        match self {
            Scaling::None => "none",
            Scaling::Paper => "paper",
            Scaling::Similarity => "similarity",
            Scaling::Upright => "upright",
        }
    }
}

impl fmt::Display for Scaling {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scaling {
    type Err = DmpError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "none" => Ok(Scaling::None),
            "paper" => Ok(Scaling::Paper),
            "similarity" => Ok(Scaling::Similarity),
            "upright" => Ok(Scaling::Upright),
            other => Err(DmpError::Config {
                field: "scaling",
                message: format!(
                    "must be one of 'none', 'paper', 'similarity', 'upright', got '{other}'"
                ),
            }),
        }
    }
}

/// Parameters of the discrete system of `docs/dynamics.md`.
#[derive(Debug, Clone, PartialEq)]
pub struct DmpConfig {
    /// Number of dimensions `d` of a trajectory.
    pub n_dims: usize,
    /// Number of Gaussian basis functions `N`.
    pub n_basis: usize,
    /// Number of samples `L` of a trajectory (at least 2).
    pub n_steps: usize,
    /// Spring gain `alpha_z`.
    pub alpha_z: f64,
    /// Damping ratio factor `beta_z` (critically damped at `alpha_z / 4`).
    pub beta_z: f64,
    /// Decay rate of the canonical phase `x(t) = exp(-alpha_x t / tau)`.
    pub alpha_x: f64,
    /// Time constant `tau`.
    pub tau: f64,
    /// Duration `T` of the `L` samples: `dt = T / (L - 1)`.
    pub run_time: f64,
    /// Scaling of the forcing term.
    pub scaling: Scaling,
    /// Dimensions of the spatial group the scaling acts on (the first ones); the frame is
    /// the identity on the others.
    pub spatial_dims: usize,
}

impl Default for DmpConfig {
    fn default() -> Self {
        DmpConfig {
            n_dims: 2,
            n_basis: 50,
            n_steps: 100,
            alpha_z: 25.0,
            beta_z: 25.0 / 4.0,
            alpha_x: 4.0,
            tau: 1.0,
            run_time: 1.0,
            scaling: Scaling::Similarity,
            spatial_dims: 2,
        }
    }
}

fn positive(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(DmpError::Config {
            field,
            message: format!("must be a positive finite number, got {}", shown(value)),
        })
    }
}

/// Checks `minimum <= value <= maximum`.
fn within(field: &'static str, value: usize, minimum: usize, maximum: usize) -> Result<()> {
    if (minimum..=maximum).contains(&value) {
        Ok(())
    } else {
        Err(DmpError::Config {
            field,
            message: format!("must be in [{minimum}, {maximum}], got {value}"),
        })
    }
}

/// Largest number of dimensions `d`.
pub const MAX_DIMS: usize = 1_000;
/// Largest number of basis functions `N` (the normal matrix is `N x N`).
pub const MAX_BASIS: usize = 2_000;
/// Largest number of samples `L` of a trajectory.
pub const MAX_STEPS: usize = 1_000_000;
/// Largest number of values `L * N` of the basis matrix (80 MB in float64).
pub const MAX_BASIS_VALUES: usize = 10_000_000;

/// The stability bound of the semi-implicit Euler step: the recurrence decays (spectral
/// radius below one) exactly when `h = dt * alpha_z / tau < 4 / (1 + sqrt(1 + 4 beta_z /
/// alpha_z))` (1.657 for `beta_z = alpha_z / 4`); see `docs/dynamics.md`.
pub fn stability_bound(alpha_z: f64, beta_z: f64) -> f64 {
    4.0 / (1.0 + (1.0 + 4.0 * beta_z / alpha_z).sqrt())
}

impl DmpConfig {
    /// Checks every field; the error names the first field out of its domain.
    pub fn validate(&self) -> Result<()> {
        within("n_dims", self.n_dims, 1, MAX_DIMS)?;
        within("n_basis", self.n_basis, 2, MAX_BASIS)?;
        within("n_steps", self.n_steps, 2, MAX_STEPS)?;
        if self.n_steps * self.n_basis > MAX_BASIS_VALUES {
            return Err(DmpError::Config {
                field: "n_basis",
                message: format!(
                    "n_steps * n_basis must be at most {MAX_BASIS_VALUES} (the basis matrix), \
                     got {} * {}",
                    self.n_steps, self.n_basis
                ),
            });
        }
        positive("alpha_z", self.alpha_z)?;
        positive("beta_z", self.beta_z)?;
        positive("alpha_x", self.alpha_x)?;
        positive("tau", self.tau)?;
        positive("run_time", self.run_time)?;
        self.check_stable()?;
        within("spatial_dims", self.spatial_dims, 1, MAX_DIMS)?;
        if self.spatial_dims > self.n_dims {
            return Err(DmpError::Config {
                field: "spatial_dims",
                message: format!(
                    "must be at most n_dims = {}, got {}",
                    self.n_dims, self.spatial_dims
                ),
            });
        }
        let allowed = match self.scaling {
            Scaling::Similarity => self.spatial_dims <= 3,
            Scaling::Upright => self.spatial_dims == 3,
            Scaling::None | Scaling::Paper => true,
        };
        if !allowed {
            return Err(DmpError::Config {
                field: "scaling",
                message: format!(
                    "'{}' needs spatial_dims {}, got spatial_dims = {}; set spatial_dims or \
                     use 'paper' or 'none'",
                    self.scaling,
                    if self.scaling == Scaling::Upright {
                        "= 3"
                    } else {
                        "<= 3"
                    },
                    self.spatial_dims
                ),
            });
        }
        Ok(())
    }

    /// Whether the recurrence with these gains and `dt` is stable (see [`stability_bound`]).
    pub fn is_stable(&self) -> bool {
        self.step_gain() * self.alpha_z < stability_bound(self.alpha_z, self.beta_z)
    }

    /// The smallest `n_steps` at which the rest of this configuration is stable, if it is at
    /// most [`MAX_STEPS`].
    pub fn smallest_stable_steps(&self) -> Option<usize> {
        let bound = stability_bound(self.alpha_z, self.beta_z);
        let estimate = self.run_time * self.alpha_z / (self.tau * bound);
        if estimate.is_nan() || estimate >= MAX_STEPS as f64 {
            return None;
        }
        // `floor(estimate) + 2` by the bound's algebra; the search absorbs round-off.
        let first = (estimate as usize + 1).max(2);
        (first..=MAX_STEPS.min(first + 4)).find(|&n_steps| {
            DmpConfig {
                n_steps,
                ..self.clone()
            }
            .is_stable()
        })
    }

    fn check_stable(&self) -> Result<()> {
        if self.is_stable() {
            return Ok(());
        }
        let h = self.step_gain() * self.alpha_z;
        let bound = stability_bound(self.alpha_z, self.beta_z);
        let remedy = match self.smallest_stable_steps() {
            Some(n) => format!("use n_steps >= {n}"),
            None => format!("no n_steps up to {MAX_STEPS} is; lower alpha_z * run_time / tau"),
        };
        Err(DmpError::Config {
            field: "n_steps",
            message: format!(
                "gives an unstable system: dt * alpha_z / tau = {} must be below {bound:.4} \
                 for the semi-implicit Euler step (n_steps = {}, alpha_z = {}, beta_z = {}, \
                 tau = {}, run_time = {}); {remedy}",
                shown(h),
                self.n_steps,
                shown(self.alpha_z),
                shown(self.beta_z),
                shown(self.tau),
                shown(self.run_time)
            ),
        })
    }

    /// Sample interval `dt = run_time / (n_steps - 1)`.
    pub fn dt(&self) -> f64 {
        self.run_time / (self.n_steps as f64 - 1.0)
    }

    /// The gain `a = dt / tau` of one Euler step.
    pub fn step_gain(&self) -> f64 {
        self.dt() / self.tau
    }

    /// Number of values of one trajectory, `L * d`.
    pub fn trajectory_len(&self) -> usize {
        self.n_steps * self.n_dims
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_critically_damped() {
        let c = DmpConfig::default();
        c.validate().unwrap();
        assert_eq!(c.beta_z, c.alpha_z / 4.0);
        assert!((c.dt() - 1.0 / 99.0).abs() < 1e-15);
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: Vec<(DmpConfig, &str)> = vec![
            (
                DmpConfig {
                    n_steps: 1,
                    ..Default::default()
                },
                "n_steps",
            ),
            (
                DmpConfig {
                    n_basis: 1,
                    ..Default::default()
                },
                "n_basis",
            ),
            (
                DmpConfig {
                    n_dims: 0,
                    ..Default::default()
                },
                "n_dims",
            ),
            (
                DmpConfig {
                    tau: 0.0,
                    ..Default::default()
                },
                "tau",
            ),
            (
                DmpConfig {
                    alpha_z: f64::NAN,
                    ..Default::default()
                },
                "alpha_z",
            ),
            (
                DmpConfig {
                    n_dims: 4,
                    spatial_dims: 4,
                    ..Default::default()
                },
                "scaling",
            ),
            (
                DmpConfig {
                    scaling: Scaling::Upright,
                    ..Default::default()
                },
                "scaling",
            ),
            (
                DmpConfig {
                    spatial_dims: 3,
                    ..Default::default()
                },
                "spatial_dims",
            ),
        ];
        for (config, field) in cases {
            match config.validate() {
                Err(DmpError::Config { field: f, .. }) => assert_eq!(f, field),
                other => panic!("expected a config error on {field}, got {other:?}"),
            }
        }
    }

    /// The spectral radius of the step matrix on `(z, y - g)` for `h = a alpha_z`, `r =
    /// beta_z / alpha_z`: `[[1 - h, -h^2 r / a], [a (1 - h), 1 - h^2 r]]` has trace
    /// `2 - h - h^2 r` and determinant `1 - h` (independent of `a`).
    fn spectral_radius(h: f64, r: f64) -> f64 {
        let (trace, det) = (2.0 - h - h * h * r, 1.0 - h);
        let disc = trace * trace - 4.0 * det;
        if disc >= 0.0 {
            let root = disc.sqrt();
            ((trace + root) / 2.0)
                .abs()
                .max(((trace - root) / 2.0).abs())
        } else {
            det.sqrt()
        }
    }

    #[test]
    fn the_stability_bound_is_where_the_spectral_radius_reaches_one() {
        for r in [0.05, 0.25, 1.0, 4.0] {
            let bound = stability_bound(1.0, r);
            assert!(spectral_radius(0.99 * bound, r) < 1.0, "r = {r}");
            assert!(spectral_radius(1.01 * bound, r) > 1.0, "r = {r}");
        }
        assert!((stability_bound(25.0, 6.25) - 4.0 * (2f64.sqrt() - 1.0)).abs() < 1e-15);
    }

    #[test]
    fn unstable_steps_are_rejected_naming_the_smallest_stable_n_steps() {
        let at = |n_steps: usize, alpha_z: f64| DmpConfig {
            n_steps,
            alpha_z,
            beta_z: alpha_z / 4.0,
            ..Default::default()
        };
        for (alpha_z, smallest) in [(25.0, 17), (200.0, 122), (1e4, 6037)] {
            assert_eq!(at(100, alpha_z).smallest_stable_steps(), Some(smallest));
            at(smallest, alpha_z).validate().unwrap();
            match at(smallest - 1, alpha_z).validate() {
                Err(DmpError::Config { field, message }) => {
                    assert_eq!(field, "n_steps");
                    assert!(
                        message.contains(&format!("n_steps >= {smallest}")),
                        "{message}"
                    );
                }
                other => panic!("expected an n_steps error, got {other:?}"),
            }
        }
        match at(100, 1e12).validate() {
            Err(DmpError::Config { message, .. }) => assert!(message.contains("no n_steps")),
            other => panic!("expected an n_steps error, got {other:?}"),
        }
    }

    #[test]
    fn sizes_are_capped() {
        let cases = [
            (1_000_000_001, 50, 2, "n_steps"),
            (100, 100_000, 2, "n_basis"),
            (100_000, 1_000, 2, "n_basis"),
            (100, 50, 5_000, "n_dims"),
        ];
        for (n_steps, n_basis, n_dims, name) in cases {
            let c = DmpConfig {
                n_steps,
                n_basis,
                n_dims,
                scaling: Scaling::None,
                ..Default::default()
            };
            match c.validate() {
                Err(DmpError::Config { field, .. }) => assert_eq!(field, name),
                other => panic!("expected an error on {name}, got {other:?}"),
            }
        }
    }

    #[test]
    fn scaling_names_round_trip() {
        for s in SCALINGS {
            assert_eq!(s.name().parse::<Scaling>().unwrap(), s);
        }
        assert!("sim".parse::<Scaling>().is_err());
    }
}
