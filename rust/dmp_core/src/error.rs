//! The one error type of the crate: every failure is a value, never a panic.

/// What went wrong, naming the argument or configuration field at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DmpError {
    /// A configuration field is out of its domain.
    #[error("invalid config: {field} {message}")]
    Config {
        field: &'static str,
        message: String,
    },
    /// An array has the wrong length or an inconsistent shape.
    #[error("{name}: {message}")]
    Shape { name: &'static str, message: String },
    /// An array holds NaN or an infinity.
    #[error("{name} contains NaN or infinite values")]
    NonFinite { name: &'static str },
    /// A problem without a unique solution (singular frame, failed factorisation).
    #[error("{0}")]
    Singular(String),
}

/// Result type of the crate.
pub type Result<T> = std::result::Result<T, DmpError>;

/// Checks that `values` has `expected` elements (`shape` describes the expected shape).
pub(crate) fn check_len<T>(
    name: &'static str,
    values: &[T],
    expected: usize,
    shape: &str,
) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(DmpError::Shape {
            name,
            message: format!(
                "expected {expected} values (shape {shape}), got {}",
                values.len()
            ),
        })
    }
}

/// Checks that every value is finite.
pub(crate) fn check_finite<T: crate::Real>(name: &'static str, values: &[T]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(DmpError::NonFinite { name })
    }
}

/// Length and finiteness checks in one call.
pub(crate) fn check_array<T: crate::Real>(
    name: &'static str,
    values: &[T],
    expected: usize,
    shape: &str,
) -> Result<()> {
    check_len(name, values, expected, shape)?;
    check_finite(name, values)
}
