//! Range checks that name the key and what is allowed.

use super::KeyError;

/// `value` is a finite number.
pub fn finite(key: &str, value: f32) -> Result<(), KeyError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a finite number, got {value}"),
        ))
    }
}

/// Every one of `values` is a finite number.
pub fn all_finite(key: &str, values: &[f32]) -> Result<(), KeyError> {
    values.iter().try_for_each(|&v| finite(key, v))
}

/// `value` is a finite number > 0.
pub fn positive(key: &str, value: f32) -> Result<(), KeyError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a finite number > 0, got {value}"),
        ))
    }
}

/// `value` is a finite number ≥ 0.
pub fn non_negative(key: &str, value: f32) -> Result<(), KeyError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a finite number ≥ 0, got {value}"),
        ))
    }
}

/// A value in the half-open unit interval `(0, 1]`, e.g. a decay factor.
pub fn unit_interval(key: &str, value: f32) -> Result<(), KeyError> {
    if value.is_finite() && value > 0.0 && value <= 1.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be in (0, 1], got {value}"),
        ))
    }
}

/// A discount factor in `[0, 1)`.
pub fn discount(key: &str, value: f32) -> Result<(), KeyError> {
    if value.is_finite() && (0.0..1.0).contains(&value) {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be in [0, 1), got {value}"),
        ))
    }
}
