//! One error type for the whole core.
//!
//! Every fallible entry point returns [`CoreError`]; the Python binding maps each variant once to
//! an exception class (`InvalidParameterError`, `SolverError`, `ModelValidityError`, and
//! `KeyboardInterrupt` for [`CoreError::Interrupted`]).

use thiserror::Error;

/// Errors raised by the core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A parameter is outside its valid range (or not finite).
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Parameter name as the user spells it (snake_case, with units where the API has them).
        name: String,
        /// The offending value, formatted.
        value: String,
        /// The valid range or set, in words.
        expected: String,
    },
    /// The inputs are valid numbers but the chosen model does not apply to them.
    #[error("outside model validity: {0}")]
    ModelValidity(String),
    /// A numerical method failed (step-size underflow, singular matrix, no convergence).
    #[error("solver failed: {0}")]
    Solver(String),
    /// The computation was interrupted through [`crate::cancel`] (Ctrl-C, a cancelled batch).
    #[error("interrupted")]
    Interrupted,
}

/// Result alias used across the core.
pub type Result<T> = std::result::Result<T, CoreError>;

impl CoreError {
    /// Build an [`CoreError::InvalidParameter`].
    pub fn invalid(name: &str, value: impl std::fmt::Display, expected: &str) -> Self {
        CoreError::InvalidParameter { name: name.to_string(), value: value.to_string(), expected: expected.to_string() }
    }
}

/// A number as a message shows it: plain between 1e-4 and 1e6, in exponent form outside
/// (`1e200`, not two hundred digits).
pub fn number(value: f64) -> String {
    if value == 0.0 || !value.is_finite() || (1e-4..1e6).contains(&value.abs()) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// Check that `value` is finite and strictly positive.
pub fn check_positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, number(value), "a finite number > 0"))
    }
}

/// Check that `value` is finite and not negative.
pub fn check_non_negative(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, number(value), "a finite number >= 0"))
    }
}

/// Check that `value` is finite.
pub fn check_finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, number(value), "a finite number"))
    }
}

/// The message of a caught panic (`std::panic::catch_unwind`'s payload), for error reports.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}
