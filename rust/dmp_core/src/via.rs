//! Minimum distance from points to a trajectory's polyline (point-to-segment), and its
//! gradient.

use crate::error::{check_finite, check_result, DmpError, Result};
use crate::parallel::for_each_trajectory;
use crate::Real;

/// Trajectories `(B, L, d)` and points `(P, M, d)` with `P` either 1 (shared by the whole
/// batch) or `B`.
#[derive(Clone, Copy)]
pub struct ViaInput<'a, T> {
    pub y: &'a [T],
    pub n_steps: usize,
    pub n_dims: usize,
    pub points: &'a [T],
    pub n_points: usize,
}

impl<T: Real> ViaInput<'_, T> {
    /// Checks the shapes; returns the batch size `B`.
    fn validate(&self) -> Result<usize> {
        let (l, d, m) = (self.n_steps, self.n_dims, self.n_points);
        let shape = |name: &'static str, message: String| Err(DmpError::Shape { name, message });
        if l < 2 || d == 0 {
            return shape(
                "y",
                format!("needs at least 2 samples of at least 1 dimension, got L = {l}, d = {d}"),
            );
        }
        if !self.y.len().is_multiple_of(l * d) {
            return shape(
                "y",
                format!("expected a multiple of {} values (shape (B, L, d))", l * d),
            );
        }
        let batch = self.y.len() / (l * d);
        let sets = if m == 0 {
            0
        } else {
            self.points.len() / (m * d)
        };
        if m == 0 || !self.points.len().is_multiple_of(m * d) || !(sets == 1 || sets == batch) {
            return shape(
                "points",
                format!("expected shape (M, d) or (B, M, d) with B = {batch}, d = {d}, M >= 1"),
            );
        }
        check_finite("y", self.y)?;
        check_finite("points", self.points)?;
        Ok(batch)
    }

    /// The `m`-th point of trajectory `b`, `(d,)`.
    fn point(&self, b: usize, m: usize) -> &[T] {
        let d = self.n_dims;
        let set = if self.points.len() == self.n_points * d {
            0
        } else {
            b
        };
        let at = (set * self.n_points + m) * d;
        &self.points[at..at + d]
    }
}

/// The closest segment of `y` `(L, d)` to `p` `(d,)`: its index `k`, the projection
/// parameter `t` in [0, 1] along `[y[k], y[k+1]]`, and the squared distance.
fn closest_segment<T: Real>(y: &[T], p: &[T]) -> (usize, T, T) {
    let d = p.len();
    let mut best = (0, T::zero(), T::zero());
    for (k, pair) in y.windows(2 * d).step_by(d).enumerate() {
        let (a, b) = pair.split_at(d);
        let (mut along, mut length2) = (T::zero(), T::zero());
        for j in 0..d {
            let e = b[j] - a[j];
            along += (p[j] - a[j]) * e;
            length2 += e * e;
        }
        let t = if length2 > T::zero() {
            (along / length2).clamp(T::zero(), T::one())
        } else {
            T::zero()
        };
        let mut dist2 = T::zero();
        for j in 0..d {
            let q = a[j] + t * (b[j] - a[j]);
            dist2 += (p[j] - q) * (p[j] - q);
        }
        // The first segment always counts, so that an overflow to infinity shows.
        if dist2 < best.2 || k == 0 {
            best = (k, t, dist2);
        }
    }
    best
}

/// Whether a squared distance `dist2` from `p` to the segment `ab` (`(2, d)`) is zero up
/// to the round-off of computing it; there the gradient is taken as zero.
fn on_segment<T: Real>(ab: &[T], p: &[T], dist2: T) -> bool {
    let magnitude2 = ab.iter().chain(p).fold(T::zero(), |acc, v| acc + *v * *v);
    let tolerance = crate::real::<T>(16.0) * T::default_epsilon();
    dist2 <= tolerance * tolerance * magnitude2
}

/// The distance from each point to each trajectory, shape `(B, M)`.
pub fn via_point_distance<T: Real>(input: &ViaInput<T>) -> Result<Vec<T>> {
    let batch = input.validate()?;
    let (l, d, m) = (input.n_steps, input.n_dims, input.n_points);
    let mut out = vec![T::zero(); batch * m];
    let mut unused = vec![(); batch];
    for_each_trajectory(&mut out, m, &mut unused, 1, |b, dist, _| {
        let y = &input.y[b * l * d..(b + 1) * l * d];
        for (i, value) in dist.iter_mut().enumerate() {
            *value = closest_segment(y, input.point(b, i)).2.sqrt();
        }
    });
    check_result("distance", out)
}

/// Gradients of a loss through [`via_point_distance`]: trajectories `(B, L, d)` and points
/// `(B, M, d)` (per trajectory, also when the points were shared: sum them over the batch).
#[derive(Debug, Clone, PartialEq)]
pub struct ViaGradients<T> {
    pub y: Vec<T>,
    pub points: Vec<T>,
}

/// The vector-Jacobian product of [`via_point_distance`] for `grad` `(B, M)`.
///
/// The gradient of a distance flows to the two ends of its closest segment (weights
/// `1 - t` and `t`) and to the point; at distance zero (to round-off) it is zero.
pub fn via_point_distance_vjp<T: Real>(input: &ViaInput<T>, grad: &[T]) -> Result<ViaGradients<T>> {
    let batch = input.validate()?;
    let (l, d, m) = (input.n_steps, input.n_dims, input.n_points);
    crate::error::check_array("grad", grad, batch * m, "(B, M)")?;
    let mut grad_y = vec![T::zero(); batch * l * d];
    let mut grad_points = vec![T::zero(); batch * m * d];
    for_each_trajectory(&mut grad_y, l * d, &mut grad_points, m * d, |b, gy, gp| {
        let y = &input.y[b * l * d..(b + 1) * l * d];
        for i in 0..m {
            let p = input.point(b, i);
            let (k, t, dist2) = closest_segment(y, p);
            if on_segment(&y[k * d..(k + 2) * d], p, dist2) {
                continue;
            }
            let dist = dist2.sqrt();
            let weight = grad[b * m + i] / dist;
            for j in 0..d {
                let q = y[k * d + j] + t * (y[(k + 1) * d + j] - y[k * d + j]);
                let unit = (q - p[j]) * weight;
                gy[k * d + j] += (T::one() - t) * unit;
                gy[(k + 1) * d + j] += t * unit;
                gp[i * d + j] = -unit;
            }
        }
    });
    Ok(ViaGradients {
        y: check_result("grad y", grad_y)?,
        points: check_result("grad points", grad_points)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input<'a>(y: &'a [f64], points: &'a [f64], m: usize) -> ViaInput<'a, f64> {
        ViaInput {
            y,
            n_steps: y.len() / 2,
            n_dims: 2,
            points,
            n_points: m,
        }
    }

    #[test]
    fn distance_is_to_segments_not_samples() {
        let y = [0.0, 0.0, 2.0, 0.0, 2.0, 2.0];
        let points = [1.0, 1.0, 3.0, -1.0, 1.0, 0.0];
        let dist = via_point_distance(&input(&y, &points, 3)).unwrap();
        let expected = [1.0, 2f64.sqrt(), 0.0];
        for (a, b) in dist.iter().zip(expected) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let y = [0.0, 0.0, 1.0, 0.2, 1.5, 1.0, 1.2, 2.0];
        let points = [0.4, 0.9, 2.0, 1.1];
        let grad = [1.0, 0.5];
        let g = via_point_distance_vjp(&input(&y, &points, 2), &grad).unwrap();
        let loss = |y: &[f64], p: &[f64]| -> f64 {
            let dist = via_point_distance(&input(y, p, 2)).unwrap();
            dist[0] * grad[0] + dist[1] * grad[1]
        };
        let h = 1e-6;
        for i in 0..y.len() {
            let (mut plus, mut minus) = (y, y);
            plus[i] += h;
            minus[i] -= h;
            let fd = (loss(&plus, &points) - loss(&minus, &points)) / (2.0 * h);
            assert!((fd - g.y[i]).abs() < 1e-7, "y[{i}]: {fd} vs {}", g.y[i]);
        }
        for i in 0..points.len() {
            let (mut plus, mut minus) = (points, points);
            plus[i] += h;
            minus[i] -= h;
            let fd = (loss(&y, &plus) - loss(&y, &minus)) / (2.0 * h);
            assert!(
                (fd - g.points[i]).abs() < 1e-7,
                "p[{i}]: {fd} vs {}",
                g.points[i]
            );
        }
    }

    #[test]
    fn bad_point_sets_are_named() {
        let y = [0.0; 8];
        let err = via_point_distance(&input(&y, &[0.0; 3], 1)).unwrap_err();
        assert!(matches!(err, DmpError::Shape { name: "points", .. }));
    }
}
