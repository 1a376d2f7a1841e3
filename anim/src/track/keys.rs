//! Keys as clip and goal files write them: a time and a number or an array, checked and
//! turned into [`Track`](super::Track)s by the clip kinds that read them.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How a keyframe channel interpolates between keys.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, schemars::JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum KeyInterpolation {
    /// Hold each key's value until the next key.
    Step,
    /// Straight lines between keys; rotations by shortest-path slerp (the default).
    #[default]
    Linear,
    /// Cubic Hermite through the keys with Catmull-Rom tangents, computed when the clip is bound.
    Smooth,
}

/// One key of a channel or goal: a time and a value.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeyDesc {
    /// Seconds, >= 0, strictly increasing along the channel.
    pub time: f64,
    /// The value at `time`: a number for angles and offsets, an array for rotations and
    /// translations.
    pub value: KeyValue,
}

/// A number, or an array of numbers (3 for Euler angles or translations, 4 for a quaternion).
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum KeyValue {
    /// A single number: a pin angle in degrees or a prismatic offset.
    Number(f64),
    /// An array: 3 numbers for Euler angles (degrees), a translation or a position, 4 for a
    /// quaternion `[x, y, z, w]`.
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
