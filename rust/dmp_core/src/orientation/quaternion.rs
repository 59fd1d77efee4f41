//! Unit quaternions `(w, x, y, z)` as nalgebra 4-vectors: products, the rotation vector
//! `2 log` and `exp(y / 2)` with their derivatives, and the checks of input quaternions.

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Matrix4x3, Vector3, Vector4};

use crate::error::{check_array, DmpError, Result};
use crate::{real, Real};

/// How far from norm 1 an input quaternion may be.
pub const UNIT_TOLERANCE: f64 = 1e-3;

/// Below this (the rotation vector's norm, or the vector part's over the scalar) the maps
/// and their derivatives use their Taylor series, exact to round-off there.
const SERIES_BELOW: f64 = 1e-3;

/// The left-product matrix: `a ⊗ b = left(a) b`.
pub(super) fn left<T: Real>(a: &Vector4<T>) -> Matrix4<T> {
    let (w, x, y, z) = (a[0], a[1], a[2], a[3]);
    Matrix4::new(w, -x, -y, -z, x, w, -z, y, y, z, w, -x, z, -y, x, w)
}

/// The right-product matrix: `a ⊗ b = right(b) a`.
pub(super) fn right<T: Real>(b: &Vector4<T>) -> Matrix4<T> {
    let (w, x, y, z) = (b[0], b[1], b[2], b[3]);
    Matrix4::new(w, -x, -y, -z, x, w, z, -y, y, -z, w, x, z, y, -x, w)
}

pub(super) fn conjugate<T: Real>(q: &Vector4<T>) -> Vector4<T> {
    Vector4::new(q[0], -q[1], -q[2], -q[3])
}

/// `2 log(p)`'s vector part for a quaternion `p` of any positive norm, taken with `w >= 0`:
/// the rotation vector of `p`, shape `(3,)`, norm at most `pi`.
pub(super) fn rotation_vector<T: Real>(p: &Vector4<T>) -> Vector3<T> {
    let p = if p[0] < T::zero() { -p } else { *p };
    let v = Vector3::new(p[1], p[2], p[3]);
    v * (real::<T>(2.0) * angle_over_norm(p[0], v.norm()))
}

/// `atan2(n, w) / n` for `w >= 0`, its limit `1 / w` at `n = 0`.
pub(super) fn angle_over_norm<T: Real>(w: T, n: T) -> T {
    if n <= real::<T>(SERIES_BELOW) * w {
        let t2 = (n / w) * (n / w);
        (T::one() - t2 / real(3.0) + t2 * t2 / real(5.0)) / w
    } else {
        n.atan2(w) / n
    }
}

/// The derivative `(3, 4)` of [`rotation_vector`] at `p`.
pub(super) fn rotation_vector_jacobian<T: Real>(p: &Vector4<T>) -> Matrix3x4<T> {
    let (sign, p) = if p[0] < T::zero() {
        (-T::one(), -p)
    } else {
        (T::one(), *p)
    };
    let (w, v) = (p[0], Vector3::new(p[1], p[2], p[3]));
    let n = v.norm();
    let two: T = real(2.0);
    // d(atan2(n, w) / n) / dv = c v
    let c = if n <= real::<T>(SERIES_BELOW) * w {
        let t2 = (n / w) * (n / w);
        (-real::<T>(2.0 / 3.0) + real::<T>(0.8) * t2 - real::<T>(6.0 / 7.0) * t2 * t2) / (w * w * w)
    } else {
        (w * n / (n * n + w * w) - n.atan2(w)) / (n * n * n)
    };
    let mut jacobian = Matrix3x4::zeros();
    jacobian.set_column(0, &(v * (-two / (n * n + w * w))));
    let d_v = Matrix3::identity() * (two * angle_over_norm(w, n)) + v * v.transpose() * (two * c);
    jacobian.fixed_view_mut::<3, 3>(0, 1).copy_from(&d_v);
    jacobian * sign
}

/// `exp(y / 2)`: the unit quaternion of the rotation vector `y`.
pub(super) fn quaternion_of<T: Real>(y: &Vector3<T>) -> Vector4<T> {
    let theta = norm_of(y);
    let (sine, cosine) = (theta / real(2.0)).sin_cos();
    let s = if theta <= real(SERIES_BELOW) {
        half_sine_over_angle(theta)
    } else {
        sine / theta
    };
    Vector4::new(cosine, s * y[0], s * y[1], s * y[2])
}

/// `sin(theta / 2) / theta`, its limit `1 / 2` at 0.
pub(super) fn half_sine_over_angle<T: Real>(theta: T) -> T {
    if theta <= real(SERIES_BELOW) {
        let t2 = theta * theta;
        real::<T>(0.5) - t2 / real(48.0) + t2 * t2 / real(3840.0)
    } else {
        (theta / real(2.0)).sin() / theta
    }
}

/// `|y|` without overflow in its squares (components up to the float range).
fn norm_of<T: Real>(y: &Vector3<T>) -> T {
    let largest = y.amax();
    if largest > T::zero() && largest.is_finite() {
        (y / largest).norm() * largest
    } else {
        y.norm()
    }
}

/// The derivative `(4, 3)` of [`quaternion_of`] at `y`.
pub(super) fn quaternion_jacobian<T: Real>(y: &Vector3<T>) -> Matrix4x3<T> {
    let theta = norm_of(y);
    let s = half_sine_over_angle(theta);
    // (ds / dtheta) / theta
    let c = if theta <= real(SERIES_BELOW) {
        let u2 = theta * theta / real(4.0);
        -real::<T>(1.0 / 24.0) + u2 / real(240.0) - u2 * u2 / real(6720.0)
    } else {
        let half = theta / real(2.0);
        (half * half.cos() - half.sin()) / (theta * theta * theta)
    };
    let mut jacobian = Matrix4x3::zeros();
    jacobian.set_row(0, &(y.transpose() * (-s / real(2.0))));
    let block = Matrix3::identity() * s + y * y.transpose() * c;
    jacobian.fixed_view_mut::<3, 3>(1, 0).copy_from(&block);
    jacobian
}

pub(super) fn quaternion_at<T: Real>(values: &[T], index: usize) -> Vector4<T> {
    Vector4::from_column_slice(&values[4 * index..4 * index + 4])
}

pub(super) fn vector_at<T: Real>(values: &[T], index: usize) -> Vector3<T> {
    Vector3::from_column_slice(&values[3 * index..3 * index + 3])
}

/// `n_items` quaternions `(n_items, 4)`, checked and normalised; an error names the array,
/// and the trajectory and sample of the quaternion at fault (`per_trajectory` per
/// trajectory).
pub(super) fn unit_quaternions<T: Real>(
    name: &'static str,
    values: &[T],
    n_items: usize,
    per_trajectory: usize,
) -> Result<Vec<T>> {
    let shape = if per_trajectory == 1 {
        "(B, 4)"
    } else {
        "(B, L, 4)"
    };
    check_array(name, values, 4 * n_items, shape)?;
    let mut normalised = values.to_vec();
    for (index, q) in normalised.chunks_mut(4).enumerate() {
        let norm = q
            .iter()
            .map(|v| *v * *v)
            .fold(T::zero(), |a, b| a + b)
            .sqrt();
        if (norm - T::one()).abs() > real(UNIT_TOLERANCE) {
            let (b, k) = (index / per_trajectory, index % per_trajectory);
            let place = if per_trajectory == 1 {
                format!("quaternion {b}")
            } else {
                format!("trajectory {b}, sample {k}")
            };
            let what = if norm == T::zero() {
                "is zero".to_string()
            } else {
                let norm: f64 = nalgebra::try_convert(norm).unwrap_or(f64::NAN);
                format!("has norm {norm:.5}")
            };
            return Err(DmpError::Value {
                name,
                message: format!(
                    "{place} {what}; expected unit quaternions (w, x, y, z), within \
                     {UNIT_TOLERANCE} of norm 1"
                ),
            });
        }
        q.iter_mut().for_each(|v| *v /= norm);
    }
    Ok(normalised)
}

/// The derivative of a loss with respect to a quaternion `q` as given, from the one with
/// respect to its normalised `unit`: `(g - unit (unit . g)) / |q|`.
pub(super) fn through_normalisation<T: Real>(
    q: &Vector4<T>,
    unit: &Vector4<T>,
    grad: &Vector4<T>,
) -> Vector4<T> {
    (grad - unit * unit.dot(grad)) / q.norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Quaternions with a positive scalar part, their vector parts scaled by `scale`.
    fn quaternions(scale: f64) -> Vec<Vector4<f64>> {
        (0..6)
            .map(|i| {
                let i = f64::from(i);
                let v = Vector3::new(
                    (1.3 * i).sin(),
                    (2.1 * i + 1.0).cos(),
                    (0.7 * i - 2.0).sin(),
                );
                Vector4::new(
                    0.2 + (0.9 * i).cos().abs(),
                    v[0] * scale,
                    v[1] * scale,
                    v[2] * scale,
                )
            })
            .collect()
    }

    #[test]
    fn the_jacobians_match_finite_differences_also_where_the_series_are_used() {
        let h = 1e-7;
        for scale in [1.0, 1e-2, 1e-4, 1e-6] {
            for p in quaternions(scale) {
                let jacobian = rotation_vector_jacobian(&p);
                for c in 0..4 {
                    let step = Vector4::ith(c, h);
                    let numeric =
                        (rotation_vector(&(p + step)) - rotation_vector(&(p - step))) / (2.0 * h);
                    assert!(
                        (numeric - jacobian.column(c)).norm() < 1e-7,
                        "{numeric} {jacobian}"
                    );
                }
                let y = Vector3::new(p[1], p[2], p[3]) * 3.0;
                let jacobian = quaternion_jacobian(&y);
                for c in 0..3 {
                    let step = Vector3::ith(c, h);
                    let numeric =
                        (quaternion_of(&(y + step)) - quaternion_of(&(y - step))) / (2.0 * h);
                    assert!(
                        (numeric - jacobian.column(c)).norm() < 1e-7,
                        "{numeric} {jacobian}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_maps_invert_each_other_and_ignore_the_sign() {
        for p in quaternions(1.0) {
            let p = p.normalize();
            let y = rotation_vector(&p);
            assert_eq!(rotation_vector(&-p), y);
            assert!(y.norm() <= std::f64::consts::PI);
            assert!((quaternion_of(&y) - p).norm() < 1e-15);
        }
        // half a turn: the axis as given
        let half = Vector4::new(0.0, 0.0, 0.0, 1.0);
        assert_eq!(
            rotation_vector(&half),
            Vector3::new(0.0, 0.0, std::f64::consts::PI)
        );
    }
}
