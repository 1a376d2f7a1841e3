//! `render.environment`: what rays that leave the scene see. Either a constant radiance
//! `[r, g, b]` (the original form, still accepted unchanged) or an equirectangular EXR map,
//! `{"type": "map", "path": "sky.exr", "intensity": 1.0, "rotation_deg": 0.0}`.
//!
//! The map's direction convention is `raytracer::envmap`'s (Mitsuba 3's `envmap`): y up,
//! the image centre looks along +z, u = 1/4 along +x, the top row straight up; `rotation_deg`
//! turns the map counter-clockwise about +y seen from above.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::clip::{field_error, variant_from_value};

/// The sky: a constant linear RGB radiance, or an environment map.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum EnvironmentSpec {
    /// Constant radiance of the sky (linear RGB, each >= 0).
    Constant([f32; 3]),
    /// An equirectangular (latitude-longitude) OpenEXR image.
    Map(EnvironmentMapSpec),
}

/// An equirectangular OpenEXR environment map (RGB channels; loaded once per job).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentMapSpec {
    /// Always `"map"`: tells a map object from a constant radiance.
    #[serde(rename = "type")]
    pub kind: EnvironmentMapKind,
    /// The .exr file, relative to the job file.
    pub path: String,
    /// Radiance multiplier (>= 0).
    #[serde(default = "default_intensity")]
    pub intensity: f32,
    /// Rotation of the map about +y in degrees (counter-clockwise seen from above).
    #[serde(default)]
    pub rotation_deg: f32,
}

/// The tag of an environment map object: always `"map"`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EnvironmentMapKind {
    /// An equirectangular OpenEXR map.
    #[default]
    Map,
}

fn default_intensity() -> f32 {
    1.0
}

impl Default for EnvironmentSpec {
    fn default() -> Self {
        EnvironmentSpec::Constant([0.25, 0.27, 0.3])
    }
}

// By hand rather than `#[serde(untagged)]`, whose only error is "data did not match any
// variant": the shape picks the variant, and the variant's own errors keep their field path
// (`render.environment.intensity: invalid type ...`, see `variant_from_value`).
impl<'de> Deserialize<'de> for EnvironmentSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        use serde_json::Value;
        let value = Value::deserialize(d)?;
        match &value {
            Value::Array(_) => variant_from_value(value).map(EnvironmentSpec::Constant),
            Value::Object(obj) => match obj.get("type") {
                Some(Value::String(t)) if t == "map" => variant_from_value(value).map(EnvironmentSpec::Map),
                Some(Value::String(t)) => Err(field_error("type", &format!("unknown type `{t}`, expected `map`"))),
                Some(other) => Err(field_error("type", &format!("must be a string, got {other}"))),
                None => Err(D::Error::custom(
                    "missing field `type` (an environment map is {\"type\": \"map\", \"path\": ...})",
                )),
            },
            other => Err(D::Error::custom(format!(
                "must be a constant radiance [r, g, b] or an environment map {{\"type\": \"map\", \"path\": ...}}, got {other}"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parses as `parse_spec` does: the wrong field's path (from `inner_path`), then the message.
    fn parse(json: &str) -> Result<EnvironmentSpec, (String, String)> {
        let de = &mut serde_json::Deserializer::from_str(json);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let message = e.into_inner().to_string();
            let (path, message) = super::super::inner_path::split(&message);
            (path.to_string(), message.to_string())
        })
    }

    #[test]
    fn both_forms_parse_and_round_trip() {
        assert_eq!(parse("[0.1, 0.2, 0.3]").unwrap(), EnvironmentSpec::Constant([0.1, 0.2, 0.3]));
        let map = parse(r#"{"type": "map", "path": "sky.exr", "rotation_deg": 90}"#).unwrap();
        let EnvironmentSpec::Map(m) = &map else { panic!("{map:?}") };
        assert_eq!((m.path.as_str(), m.intensity, m.rotation_deg), ("sky.exr", 1.0, 90.0));
        for spec in [map, EnvironmentSpec::default()] {
            let text = serde_json::to_string(&spec).unwrap();
            assert_eq!(parse(&text).unwrap(), spec, "{text}");
        }
    }

    #[test]
    fn errors_name_the_inner_field() {
        let (path, err) = parse(r#"{"type": "map", "path": "sky.exr", "intensity": "bright"}"#).unwrap_err();
        assert!(path == "intensity" && err.starts_with("invalid type"), "{path}: {err:?}");
        let (_, err) = parse(r#"{"type": "map", "path": "sky.exr", "blur": 1}"#).unwrap_err();
        assert!(err.contains("unknown field `blur`"), "{err:?}");
        let (path, err) = parse(r#"{"type": "hdri", "path": "sky.exr"}"#).unwrap_err();
        assert!(path == "type" && err.contains("unknown type `hdri`"), "{path}: {err:?}");
        assert!(parse(r#"{"path": "sky.exr"}"#).unwrap_err().1.contains("missing field `type`"));
        assert!(parse(r#"{"type": "map"}"#).unwrap_err().1.contains("missing field `path`"));
        assert!(parse("[1, 2]").unwrap_err().1.contains("invalid length 2"));
        assert!(parse("\"sky.exr\"").unwrap_err().1.contains("must be a constant radiance"));
    }
}
