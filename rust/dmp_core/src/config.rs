//! The parameters of the discrete DMP and of the scaling of its forcing term.

use std::fmt;
use std::str::FromStr;

use crate::error::{DmpError, Result};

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
            message: format!("must be a positive finite number, got {value}"),
        })
    }
}

fn at_least(field: &'static str, value: usize, minimum: usize) -> Result<()> {
    if value >= minimum {
        Ok(())
    } else {
        Err(DmpError::Config {
            field,
            message: format!("must be at least {minimum}, got {value}"),
        })
    }
}

impl DmpConfig {
    /// Checks every field; the error names the first field out of its domain.
    pub fn validate(&self) -> Result<()> {
        at_least("n_dims", self.n_dims, 1)?;
        at_least("n_basis", self.n_basis, 2)?;
        at_least("n_steps", self.n_steps, 2)?;
        positive("alpha_z", self.alpha_z)?;
        positive("beta_z", self.beta_z)?;
        positive("alpha_x", self.alpha_x)?;
        positive("tau", self.tau)?;
        positive("run_time", self.run_time)?;
        at_least("spatial_dims", self.spatial_dims, 1)?;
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

    #[test]
    fn scaling_names_round_trip() {
        for s in SCALINGS {
            assert_eq!(s.name().parse::<Scaling>().unwrap(), s);
        }
        assert!("sim".parse::<Scaling>().is_err());
    }
}
