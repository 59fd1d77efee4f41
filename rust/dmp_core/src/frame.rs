//! The frame `S(y0, g)` that maps the canonical forcing term to a start and a goal.
//!
//! The frame acts on the spatial group, the first `spatial_dims` dimensions of a
//! trajectory; the other dimensions (a gripper opening, a joint) keep the identity. Every
//! operation takes the displacement `v = g - y0` of one trajectory (length `d`) and works on
//! one sample (length `d`) at a time, so no `d x d` matrix is built in the kernels.
//!
//! On the spatial group of `k` dimensions:
//! - `None`: the identity.
//! - `Paper`: `diag(v)` (Ijspeert's scaling).
//! - `Similarity`: the rotation and uniform scaling that maps the first unit vector `e1` onto
//!   `v`: `v` itself for `k = 1`, `[[v_x, -v_y], [v_y, v_x]]` for `k = 2`, and `|v| R` with
//!   `R` the minimal rotation of `e1` onto `v / |v|` for `k = 3`, which in closed form is
//!   `S u = v_x u + w x u + w (w . u) / (|v| + v_x)` with `w = e1 x v = (0, -v_z, v_y)`.
//! - `Upright` (`k = 3`): the planar similarity of `(v_x, v_y)` on `(x, y)` and the identity on
//!   `z`, so the vertical stays vertical and heights keep their units.
//!
//! Every frame is homogeneous of degree one in `v` (or constant), so it is evaluated on
//! `v / max|v_j|`: no intermediate square under- or overflows for any finite `v`.

use crate::config::{DmpConfig, Scaling};
use crate::error::{check_array, check_len, check_result, DmpError, Result};
use crate::Real;

/// The frame of a configuration: its scaling on the first `spatial` dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    pub scaling: Scaling,
    pub spatial: usize,
}

/// The 3-D similarity of `v`, evaluated on `v / m`: `S(v) = m (vx I + [w]x + w w^T / dd)`.
struct Similarity3<T> {
    m: T,
    vx: T,
    w: [T; 3],
    n: T,
    dd: T,
}

impl<T: Real> Similarity3<T> {
    /// Needs `m = max|v_j| > 0` and `v` not on the negative first axis.
    fn new(v: &[T]) -> Self {
        let m = max_abs(&v[..3]);
        let (vx, vy, vz) = (v[0] / m, v[1] / m, v[2] / m);
        let n = (vx * vx + vy * vy + vz * vz).sqrt();
        // |v| + v_x without cancellation where v_x < 0: (|v|^2 - v_x^2) / (|v| - v_x).
        let dd = if vx >= T::zero() {
            n + vx
        } else {
            (vy * vy + vz * vz) / (n - vx)
        };
        Similarity3 {
            m,
            vx,
            w: [T::zero(), -vz, vy],
            n,
            dd,
        }
    }

    /// `out = S u` (or `S^T u`), scaled by `factor`.
    fn apply(&self, u: &[T], out: &mut [T], transpose: bool, factor: T) {
        let w = &self.w;
        let sign = if transpose { -T::one() } else { T::one() };
        let cross = [
            w[1] * u[2] - w[2] * u[1],
            w[2] * u[0] - w[0] * u[2],
            w[0] * u[1] - w[1] * u[0],
        ];
        let along = (w[0] * u[0] + w[1] * u[1] + w[2] * u[2]) / self.dd;
        for j in 0..3 {
            out[j] = factor * (self.vx * u[j] + sign * cross[j] + w[j] * along);
        }
    }

    /// `gv += d <a, S(v) u> / dv`, which is homogeneous of degree 0 in `v` (evaluated on
    /// `v / m`).
    fn accumulate_vjp(&self, u: &[T], a: &[T], gv: &mut [T]) {
        let w = &self.w;
        let dot = |p: &[T], q: &[T]| p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
        let (wu, aw) = (dot(w, u), dot(a, w));
        // L = vx (a.u) + w.(u x a) + (a.w)(w.u) / dd, with w = (0, -vz, vy), dd = |v| + vx.
        let u_cross_a = [
            u[1] * a[2] - u[2] * a[1],
            u[2] * a[0] - u[0] * a[2],
            u[0] * a[1] - u[1] * a[0],
        ];
        let dw: Vec<T> = (0..3)
            .map(|j| u_cross_a[j] + (a[j] * wu + u[j] * aw) / self.dd)
            .collect();
        let ddd = -aw * wu / (self.dd * self.dd);
        let (vy, vz) = (self.w[2], -self.w[1]);
        let n = self.n;
        gv[0] += dot(a, u) + ddd * (self.vx / n + T::one());
        gv[1] += dw[2] + ddd * vy / n;
        gv[2] += -dw[1] + ddd * vz / n;
    }
}

fn max_abs<T: Real>(v: &[T]) -> T {
    v.iter().fold(T::zero(), |acc, vj| acc.max(vj.abs()))
}

/// `out = S u` (or `S^T u`) of the planar similarity `[[v_x, -v_y], [v_y, v_x]]`, times
/// `factor`.
#[inline]
fn similarity2<T: Real>(v: &[T], u: &[T], out: &mut [T], transpose: bool, factor: T) {
    let (vx, vy) = if transpose {
        (v[0], -v[1])
    } else {
        (v[0], v[1])
    };
    out[0] = factor * (vx * u[0] - vy * u[1]);
    out[1] = factor * (vy * u[0] + vx * u[1]);
}

impl Frame {
    /// The frame of `config`.
    pub fn of(config: &DmpConfig) -> Self {
        Frame {
            scaling: config.scaling,
            spatial: config.spatial_dims,
        }
    }

    /// `out = S(v) u`.
    #[inline]
    pub fn apply<T: Real>(&self, v: &[T], u: &[T], out: &mut [T]) {
        self.map(v, u, out, false);
    }

    /// `out = S(v)^T u`.
    #[inline]
    pub fn apply_transpose<T: Real>(&self, v: &[T], u: &[T], out: &mut [T]) {
        self.map(v, u, out, true);
    }

    fn map<T: Real>(&self, v: &[T], u: &[T], out: &mut [T], transpose: bool) {
        let k = self.spatial;
        out[k..].copy_from_slice(&u[k..]);
        let one = T::one();
        match (self.scaling, k) {
            (Scaling::None, _) => out[..k].copy_from_slice(&u[..k]),
            (Scaling::Paper, _) | (Scaling::Similarity, 1) => {
                for j in 0..k {
                    out[j] = v[j] * u[j];
                }
            }
            (Scaling::Similarity, 2) => similarity2(v, u, out, transpose, one),
            (Scaling::Similarity, _) if max_abs(&v[..3]) == T::zero() => out[..3].fill(T::zero()),
            (Scaling::Similarity, _) => {
                let s = Similarity3::new(v);
                s.apply(u, out, transpose, s.m);
            }
            (Scaling::Upright, _) => {
                similarity2(v, u, out, transpose, one);
                out[2] = u[2];
            }
        }
    }

    /// Whether `S(v)` is singular (not invertible); exact, since every test below is a
    /// comparison with zero of values that are computed without rounding.
    pub fn is_singular<T: Real>(&self, v: &[T]) -> bool {
        let k = self.spatial;
        let zero = T::zero();
        match (self.scaling, k) {
            (Scaling::None, _) => false,
            (Scaling::Paper, _) => v[..k].contains(&zero),
            (Scaling::Similarity, 3) => (v[1] == zero && v[2] == zero) && v[0] <= zero,
            (Scaling::Similarity, _) => v[..k].iter().all(|vj| *vj == zero),
            (Scaling::Upright, _) => v[0] == zero && v[1] == zero,
        }
    }

    /// Checks that `S(v)` is invertible; the error names the trajectory `trajectory`.
    pub fn check_invertible<T: Real>(&self, v: &[T], trajectory: usize) -> Result<()> {
        if !self.is_singular(v) {
            return Ok(());
        }
        let why = match self.scaling {
            Scaling::Paper => "its goal equals its start in a spatial dimension",
            Scaling::Upright => "its goal lies straight above or below its start",
            _ if self.spatial == 3 => {
                "its goal equals its start, or lies straight along the negative first axis \
                 (where the minimal rotation is not defined)"
            }
            _ => "its goal equals its start",
        };
        let others = match self.scaling {
            Scaling::Similarity => "'upright' (3-D) or 'none'",
            Scaling::Upright => "'similarity' or 'none'",
            _ => "'similarity' or 'none'",
        };
        Err(DmpError::Singular(format!(
            "scaling '{}' is singular for trajectory {trajectory}: {why}; use {others}",
            self.scaling
        )))
    }

    /// Checks that `S(v)` is defined: the 3-D similarity is not where `v` points along the
    /// negative first axis (every other frame is defined for every `v`, `S(0)` being 0).
    pub fn check_defined<T: Real>(&self, v: &[T], trajectory: usize) -> Result<()> {
        let zero = T::zero();
        let antiparallel = self.scaling == Scaling::Similarity
            && self.spatial == 3
            && v[0] < zero
            && v[1] == zero
            && v[2] == zero;
        if antiparallel {
            return self.check_invertible(v, trajectory);
        }
        Ok(())
    }

    /// `out = S(v)^{-1} f`, for an invertible frame (see [`Frame::check_invertible`]).
    pub fn solve<T: Real>(&self, v: &[T], f: &[T], out: &mut [T]) {
        let k = self.spatial;
        out[k..].copy_from_slice(&f[k..]);
        match (self.scaling, k) {
            (Scaling::None, _) => out[..k].copy_from_slice(&f[..k]),
            (Scaling::Paper, _) | (Scaling::Similarity, 1) => {
                for j in 0..k {
                    out[j] = f[j] / v[j];
                }
            }
            (Scaling::Similarity, 2) | (Scaling::Upright, _) => {
                // S^{-1} = S^T / |v|^2, evaluated on v / m.
                let m = max_abs(&v[..2]);
                let (x, y) = (v[0] / m, v[1] / m);
                similarity2(&[x, y], f, out, true, T::one() / (m * (x * x + y * y)));
                if self.scaling == Scaling::Upright {
                    out[2] = f[2];
                }
            }
            (Scaling::Similarity, _) => {
                let s = Similarity3::new(v);
                s.apply(f, out, true, T::one() / (s.m * s.n * s.n));
            }
        }
    }

    /// Accumulates `gv += d <gf, S(v) u> / dv` (the gradient of the frame with respect to
    /// `v`).
    #[inline]
    pub fn accumulate_vjp<T: Real>(&self, v: &[T], u: &[T], gf: &[T], gv: &mut [T]) {
        let k = self.spatial;
        match (self.scaling, k) {
            (Scaling::None, _) => {}
            (Scaling::Paper, _) | (Scaling::Similarity, 1) => {
                for j in 0..k {
                    gv[j] += gf[j] * u[j];
                }
            }
            (Scaling::Similarity, 2) | (Scaling::Upright, _) => {
                gv[0] += gf[0] * u[0] + gf[1] * u[1];
                gv[1] += gf[1] * u[0] - gf[0] * u[1];
            }
            (Scaling::Similarity, _) if max_abs(&v[..3]) == T::zero() => {}
            (Scaling::Similarity, _) => Similarity3::new(v).accumulate_vjp(u, gf, gv),
        }
    }
}

/// The frames `S(y0, g)` (or their inverses) of a batch as matrices, `(B, d, d)` row-major.
///
/// `y0` and `goal` are `(B, d)`; the error names the first trajectory whose frame is
/// singular, and a frame whose entries overflow (the inverse of a tiny `g - y0`, say) is a
/// `NonFiniteResult`.
pub fn matrices<T: Real>(
    config: &DmpConfig,
    y0: &[T],
    goal: &[T],
    inverse: bool,
) -> Result<Vec<T>> {
    let d = config.n_dims;
    let batch = y0.len() / d;
    check_array("y0", y0, batch * d, "(B, d)")?;
    check_len("goal", goal, batch * d, "(B, d)")?;
    check_array("goal", goal, batch * d, "(B, d)")?;
    let frame = Frame::of(config);
    let mut out = vec![T::zero(); batch * d * d];
    let (mut v, mut unit, mut column) =
        (vec![T::zero(); d], vec![T::zero(); d], vec![T::zero(); d]);
    for b in 0..batch {
        for j in 0..d {
            v[j] = goal[b * d + j] - y0[b * d + j];
        }
        check_displacement(&v)?;
        frame.check_invertible(&v, b)?;
        let matrix = &mut out[b * d * d..(b + 1) * d * d];
        for j in 0..d {
            unit.fill(T::zero());
            unit[j] = T::one();
            if inverse {
                frame.solve(&v, &unit, &mut column);
            } else {
                frame.apply(&v, &unit, &mut column);
            }
            for (i, value) in column.iter().enumerate() {
                matrix[i * d + j] = *value;
            }
        }
    }
    // The inverse of a frame of a tiny `g - y0` (1e-310) overflows, as can a huge frame.
    check_result(if inverse { "inverse frame" } else { "frame" }, out)
}

/// Checks that `g - y0` is finite (it overflows for far-apart endpoints): finite inputs
/// whose difference is not, a `NonFiniteResult`.
pub(crate) fn check_displacement<T: Real>(v: &[T]) -> Result<()> {
    if v.iter().all(|vj| vj.is_finite()) {
        Ok(())
    } else {
        Err(DmpError::NonFiniteResult { name: "goal - y0" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every frame on a 4-D trajectory whose last dimension is not spatial.
    fn frames() -> Vec<Frame> {
        let mut out = vec![];
        for scaling in [Scaling::None, Scaling::Paper, Scaling::Similarity] {
            for spatial in 1..=3 {
                out.push(Frame { scaling, spatial });
            }
        }
        out.push(Frame {
            scaling: Scaling::Upright,
            spatial: 3,
        });
        out
    }

    const V: [f64; 4] = [0.7, -0.3, 0.45, 0.2];
    const U: [f64; 4] = [1.5, 2.0, -0.5, 0.8];
    const W: [f64; 4] = [-1.0, 0.25, 0.6, -0.3];

    fn dot(p: &[f64], q: &[f64]) -> f64 {
        p.iter().zip(q).map(|(a, b)| a * b).sum()
    }

    #[test]
    fn solve_inverts_apply() {
        for frame in frames() {
            for v in [
                V,
                [-0.7, -0.3, 0.45, 0.0],
                [1e-170, 2e-170, -1e-170, 0.0],
                [1e300, -3e299, 2e300, 1.0],
            ] {
                let (mut f, mut back) = ([0.0; 4], [0.0; 4]);
                frame.apply(&v, &U, &mut f);
                frame.solve(&v, &f, &mut back);
                for j in 0..4 {
                    assert!((back[j] - U[j]).abs() < 1e-13, "{frame:?} {v:?}: {back:?}");
                }
            }
        }
    }

    #[test]
    fn similarity_maps_the_first_axis_onto_v() {
        for spatial in 1..=3 {
            let frame = Frame {
                scaling: Scaling::Similarity,
                spatial,
            };
            let mut out = [0.0; 4];
            frame.apply(&V, &[1.0, 0.0, 0.0, 0.0], &mut out);
            for j in 0..spatial {
                assert!((out[j] - V[j]).abs() < 1e-15);
            }
            assert_eq!(out[3], 0.0);
        }
    }

    #[test]
    fn spatial_frames_are_scaled_rotations_and_leave_the_rest_alone() {
        for frame in frames() {
            if matches!(frame.scaling, Scaling::Paper) || frame.spatial < 2 {
                continue;
            }
            let (mut su, mut sw) = ([0.0; 4], [0.0; 4]);
            frame.apply(&V, &U, &mut su);
            frame.apply(&V, &W, &mut sw);
            assert_eq!(su[3], U[3]);
            let k = frame.spatial;
            let norm2 = |p: &[f64]| dot(&p[..k], &p[..k]);
            let gain = match frame.scaling {
                Scaling::None => 1.0,
                Scaling::Upright => V[0] * V[0] + V[1] * V[1],
                _ => norm2(&V),
            };
            if frame.scaling == Scaling::Upright {
                assert_eq!(su[2], U[2]);
                let planar = |p: &[f64]| p[0] * p[0] + p[1] * p[1];
                assert!((planar(&su) - gain * planar(&U)).abs() < 1e-12);
            } else {
                // Inner products scale by |v|^2: a rotation times |v|.
                assert!((dot(&su[..k], &sw[..k]) - gain * dot(&U[..k], &W[..k])).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_3d_similarity_is_a_proper_minimal_rotation() {
        let frame = Frame {
            scaling: Scaling::Similarity,
            spatial: 3,
        };
        // A vector orthogonal to both e1 and v is not moved (minimal rotation), and the
        // determinant is +|v|^3.
        let axis = [0.0, -V[2], V[1], 0.0];
        let mut out = [0.0; 4];
        frame.apply(&V, &axis, &mut out);
        let n = dot(&V[..3], &V[..3]).sqrt();
        for j in 0..3 {
            assert!((out[j] - n * axis[j]).abs() < 1e-14);
        }
        let mut columns = [[0.0; 4]; 3];
        for (j, column) in columns.iter_mut().enumerate() {
            let mut unit = [0.0; 4];
            unit[j] = 1.0;
            frame.apply(&V, &unit, column);
        }
        let [a, b, c] = columns;
        let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - b[0] * (a[1] * c[2] - a[2] * c[1])
            + c[0] * (a[1] * b[2] - a[2] * b[1]);
        assert!((det - n.powi(3)).abs() < 1e-12);
    }

    #[test]
    fn transpose_is_the_adjoint() {
        for frame in frames() {
            let (mut su, mut stw) = ([0.0; 4], [0.0; 4]);
            frame.apply(&V, &U, &mut su);
            frame.apply_transpose(&V, &W, &mut stw);
            assert!((dot(&W, &su) - dot(&U, &stw)).abs() < 1e-14, "{frame:?}");
        }
    }

    #[test]
    fn vjp_matches_finite_differences() {
        for frame in frames() {
            for v in [V, [-0.7, -0.3, 0.45, 0.2], [0.1, 2.0, -0.4, 0.0]] {
                let objective = |v: &[f64]| {
                    let mut out = [0.0; 4];
                    frame.apply(v, &U, &mut out);
                    dot(&W, &out)
                };
                let mut gv = [0.0; 4];
                frame.accumulate_vjp(&v, &U, &W, &mut gv);
                for j in 0..4 {
                    let (mut plus, mut minus) = (v, v);
                    plus[j] += 1e-6;
                    minus[j] -= 1e-6;
                    let fd = (objective(&plus) - objective(&minus)) / 2e-6;
                    assert!(
                        (fd - gv[j]).abs() < 1e-7,
                        "{frame:?} dim {j}: {fd} vs {}",
                        gv[j]
                    );
                }
            }
        }
    }

    #[test]
    fn singular_frames_are_reported() {
        let frame = |scaling, spatial| Frame { scaling, spatial };
        let paper = frame(Scaling::Paper, 2);
        assert!(paper.check_invertible(&[0.0, 1.0, 5.0], 3).is_err());
        assert!(paper.check_invertible(&[2.0, 1.0, 0.0], 3).is_ok());
        let similarity = frame(Scaling::Similarity, 2);
        assert!(similarity.check_invertible(&[0.0, 1.0], 3).is_ok());
        assert!(similarity.check_invertible(&[0.0, 0.0, 1.0], 3).is_err());
        let similarity3 = frame(Scaling::Similarity, 3);
        assert!(similarity3
            .check_invertible(&[-1.0, 0.0, 0.0, 0.0], 0)
            .is_err());
        assert!(similarity3
            .check_invertible(&[-1.0, 1e-300, 0.0, 0.0], 0)
            .is_ok());
        assert!(similarity3
            .check_invertible(&[1.0, 0.0, 0.0, 0.0], 0)
            .is_ok());
        let upright = frame(Scaling::Upright, 3);
        assert!(upright.check_invertible(&[0.0, 0.0, 1.0, 0.0], 0).is_err());
        assert!(upright
            .check_invertible(&[0.0, 1e-300, 1.0, 0.0], 0)
            .is_ok());
        assert!(frame(Scaling::None, 2)
            .check_invertible(&[0.0, 0.0], 3)
            .is_ok());
    }

    #[test]
    fn near_the_negative_axis_the_3d_frame_stays_accurate() {
        let frame = Frame {
            scaling: Scaling::Similarity,
            spatial: 3,
        };
        let v: [f64; 4] = [-1.0, 1e-9, -2e-9, 0.0];
        let mut out = [0.0; 4];
        frame.apply(&v, &[1.0, 0.0, 0.0, 0.0], &mut out);
        for j in 0..3 {
            assert!((out[j] - v[j]).abs() < 1e-15, "{out:?}");
        }
        let mut back = [0.0; 4];
        frame.apply(&v, &U, &mut out);
        frame.solve(&v, &out, &mut back);
        for j in 0..4 {
            assert!((back[j] - U[j]).abs() < 1e-12);
        }
    }

    #[test]
    fn matrices_match_apply_and_solve() {
        let config = DmpConfig {
            n_dims: 4,
            spatial_dims: 3,
            scaling: Scaling::Similarity,
            ..Default::default()
        };
        let y0 = [0.1, 0.2, 0.3, 0.0];
        let goal: Vec<f64> = y0.iter().zip(V).map(|(a, b)| a + b).collect();
        let s = matrices(&config, &y0, &goal, false).unwrap();
        let inv = matrices(&config, &y0, &goal, true).unwrap();
        let mut expect = [0.0; 4];
        Frame::of(&config).apply(&V, &U, &mut expect);
        for i in 0..4 {
            let row: f64 = (0..4).map(|j| s[i * 4 + j] * U[j]).sum();
            assert!((row - expect[i]).abs() < 1e-14);
            for j in 0..4 {
                let product: f64 = (0..4).map(|m| s[i * 4 + m] * inv[m * 4 + j]).sum();
                assert!((product - f64::from(u8::from(i == j))).abs() < 1e-14);
            }
        }
        assert!(matrices(&config, &y0, &y0, false).is_err());
    }
}
