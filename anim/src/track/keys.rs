//! Keys as clip and goal files write them: a time and a number or an array, checked and
//! turned into [`Track`](super::Track)s by the clip kinds that read them.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, schemars::JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum KeyInterpolation {
    Step,
    #[default]
    Linear,
    Smooth,
}

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeyDesc {
    /// Seconds, >= 0, strictly increasing along the channel.
    pub time: f64,
    pub value: KeyValue,
}

/// A number, or an array of numbers (3 for Euler angles or translations, 4 for a quaternion).
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum KeyValue {
    Number(f64),
    Array(Vec<f64>),
}

/// Checks that `keys` (at field path `field`, e.g. `channels[2].keys`) is not empty and that
/// its times are finite, >= 0 and strictly increasing; returns the times.
pub fn key_times(keys: &[KeyDesc], field: &str) -> Result<Vec<f64>> {
    if keys.is_empty() {
        return Err(Error::field(field, "must have at least one key"));
    }
    let mut times: Vec<f64> = Vec::with_capacity(keys.len());
    for (ki, k) in keys.iter().enumerate() {
        let f = format!("{field}[{ki}].time");
        if !k.time.is_finite() || k.time < 0.0 {
            return Err(Error::field(f, format!("must be >= 0, got {}", k.time)));
        }
        if let Some(&prev) = times.last()
            && k.time <= prev
        {
            return Err(Error::field(f, format!("must be after the previous key's time {prev}, got {}", k.time)));
        }
        times.push(k.time);
    }
    Ok(times)
}

