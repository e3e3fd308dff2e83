//! Errors of the models: parameters rejected before a computation.

/// A parameter outside its valid range, or data a model cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is out of range; names the parameter and what was expected.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The data cannot support the requested computation.
    #[error("insufficient data: {0}")]
    InsufficientData(String),
    /// The derive stage cannot use the marker tracks; says what is missing or wrong.
    #[error("{0}")]
    Tracks(String),
}

pub(crate) fn check(
    ok: bool,
    name: &'static str,
    value: f64,
    expected: &'static str,
) -> Result<(), ModelError> {
    if ok {
        Ok(())
    } else {
        Err(ModelError::InvalidParameter {
            name,
            value,
            expected,
        })
    }
}
