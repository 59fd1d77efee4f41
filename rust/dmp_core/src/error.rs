//! The one error type of the crate: every failure is a value, never a panic.

use std::sync::atomic::{AtomicBool, Ordering};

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
    /// An integer argument (an index, a count) is outside the range it may take.
    #[error("{name}: {message}")]
    OutOfRange { name: &'static str, message: String },
    /// A finite input value outside the domain it may take (a negative size).
    #[error("{name}: {message}")]
    Value { name: &'static str, message: String },
    /// Finite inputs gave a result that overflowed to infinity or became NaN.
    #[error(
        "{name}: the result overflowed or is not finite for these (finite) inputs; \
         rescale them towards order one"
    )]
    NonFiniteResult { name: &'static str },
}

/// `value` like C's `%.3g`: three significant digits, trailing zeros dropped, in
/// exponent form below `1e-4` and from `1e3` on (so a message never holds 300 digits).
pub fn shown(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let exponent = value.abs().log10().floor() as i32;
    if (-4..3).contains(&exponent) {
        let decimals = usize::try_from(2 - exponent).unwrap_or(0);
        let text = format!("{value:.decimals$}");
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        }
    } else {
        let text = format!("{value:.2e}");
        let (mantissa, power) = text.split_once('e').unwrap_or((&text, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        format!("{mantissa}e{power}")
    }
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

/// Checks that every value of a result is finite.
pub(crate) fn check_result<T: crate::Real>(name: &'static str, values: Vec<T>) -> Result<Vec<T>> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(values)
    } else {
        Err(DmpError::NonFiniteResult { name })
    }
}

/// Whether a value that the parallel kernels of one call produced is not finite: each kernel
/// records its own chunk while the chunk is still in cache, so a large result needs no
/// second pass over memory.
#[derive(Default)]
pub(crate) struct ResultCheck(AtomicBool);

impl ResultCheck {
    /// Records whether every value of `chunk` is finite.
    pub(crate) fn record<'a, T: crate::Real>(&self, chunk: impl IntoIterator<Item = &'a T>) {
        if !chunk.into_iter().all(|v| v.is_finite()) {
            self.0.store(true, Ordering::Relaxed);
        }
    }

    /// `values` if every recorded chunk was finite, else a `NonFiniteResult` naming `name`.
    pub(crate) fn result<V>(&self, name: &'static str, values: V) -> Result<V> {
        if self.0.load(Ordering::Relaxed) {
            Err(DmpError::NonFiniteResult { name })
        } else {
            Ok(values)
        }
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
