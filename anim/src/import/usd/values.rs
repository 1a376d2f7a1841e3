//! Attribute values of the composed stage as the importer's types: openusd's `Value` enum
//! (each USD value type its own variant) converted to glam and plain vectors, with an error
//! that names the attribute when its type is not one the schema allows.

use glam::{DMat4, DQuat, DVec3, Vec2, Vec3};
use openusd::sdf::Value;
use openusd::usd::{Attribute, Stage, TimeCode};
use openusd::{gf, sdf};

use crate::error::{Error, Result};

/// An openusd error (anyhow) as ours, with what was being read.
pub(crate) fn usd_err(what: &str, e: impl std::fmt::Display) -> Error {
    Error::new(format!("{what}: {e}"))
}

/// The value of `attr` at `time`, `None` when unauthored. Without a time: the value at
/// the earliest time, which is the default value when there are no time samples and the
/// first sample when there are (USD's rule: samples win over the default at every time).
pub(crate) fn value_at(attr: &Attribute, time: Option<f64>) -> Result<Option<Value>> {
    let what = attr.path().as_str().to_string();
    attr.get_at::<Value>(time.map_or(TimeCode::EARLIEST, TimeCode::new)).map_err(|e| usd_err(&what, e))
}

fn wrong(attr: &Attribute, expected: &str, v: &Value) -> Error {
    Error::new(format!("{} is {}, not {expected}", attr.path().as_str(), type_word(v)))
}

/// A short name of a value's type for errors.
fn type_word(v: &Value) -> String {
    let dbg = format!("{v:?}");
    dbg.split(['(', ' ', '{']).next().unwrap_or("a value").to_string()
}

/// A USD row-vector matrix as the column-vector glam matrix that does the same.
pub(crate) fn mat(m: &gf::Matrix4d) -> DMat4 {
    DMat4::from_cols_array(&m.0)
}

/// `point3f[]`, `vector3f[]`, `normal3f[]`, `float3[]` (and their double and half forms).
pub(crate) fn vec3s(attr: &Attribute, time: Option<f64>) -> Result<Option<Vec<Vec3>>> {
    Ok(match value_at(attr, time)? {
        None => None,
        Some(Value::Vec3fVec(v)) => Some(v.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect()),
        Some(Value::Vec3dVec(v)) => Some(v.iter().map(|p| Vec3::new(p.x as f32, p.y as f32, p.z as f32)).collect()),
        Some(Value::Vec3hVec(v)) => {
            Some(v.iter().map(|p| Vec3::new(p.x.to_f32(), p.y.to_f32(), p.z.to_f32())).collect())
        }
        Some(v) => return Err(wrong(attr, "an array of 3-vectors", &v)),
    })
}

/// `texCoord2f[]`, `float2[]` (and double and half forms).
pub(crate) fn vec2s(attr: &Attribute) -> Result<Option<Vec<Vec2>>> {
    Ok(match value_at(attr, None)? {
        None => None,
        Some(Value::Vec2fVec(v)) => Some(v.iter().map(|p| Vec2::new(p.x, p.y)).collect()),
        Some(Value::Vec2dVec(v)) => Some(v.iter().map(|p| Vec2::new(p.x as f32, p.y as f32)).collect()),
        Some(Value::Vec2hVec(v)) => Some(v.iter().map(|p| Vec2::new(p.x.to_f32(), p.y.to_f32())).collect()),
        Some(v) => return Err(wrong(attr, "an array of 2-vectors", &v)),
    })
}

/// `int[]` (also `uint[]`, `int64[]` within i32's range).
pub(crate) fn ints(attr: &Attribute) -> Result<Option<Vec<i32>>> {
    Ok(match value_at(attr, None)? {
        None => None,
        Some(Value::IntVec(v)) => Some(v),
        Some(Value::UintVec(v)) => Some(v.into_iter().map(|x| x.min(i32::MAX as u32) as i32).collect()),
        Some(Value::Int64Vec(v)) => {
            Some(v.into_iter().map(|x| x.clamp(i32::MIN as i64, i32::MAX as i64) as i32).collect())
        }
        Some(v) => return Err(wrong(attr, "an array of integers", &v)),
    })
}

/// `float[]` or `double[]` (or `half[]`).
pub(crate) fn floats(attr: &Attribute, time: Option<f64>) -> Result<Option<Vec<f32>>> {
    Ok(match value_at(attr, time)? {
        None => None,
        Some(Value::FloatVec(v)) => Some(v),
        Some(Value::DoubleVec(v)) => Some(v.into_iter().map(|x| x as f32).collect()),
        Some(Value::HalfVec(v)) => Some(v.into_iter().map(f32::from).collect()),
        Some(v) => return Err(wrong(attr, "an array of floats", &v)),
    })
}

/// `matrix4d[]`.
pub(crate) fn matrices(attr: &Attribute) -> Result<Option<Vec<DMat4>>> {
    Ok(match value_at(attr, None)? {
        None => None,
        Some(Value::Matrix4dVec(v)) => Some(v.iter().map(mat).collect()),
        Some(v) => return Err(wrong(attr, "matrix4d[]", &v)),
    })
}

/// A `matrix4d`.
pub(crate) fn matrix(attr: &Attribute) -> Result<Option<DMat4>> {
    Ok(match value_at(attr, None)? {
        None => None,
        Some(Value::Matrix4d(m)) => Some(mat(&m)),
        Some(v) => return Err(wrong(attr, "matrix4d", &v)),
    })
}

/// `token[]` (or `string[]`).
pub(crate) fn tokens(attr: &Attribute) -> Result<Option<Vec<String>>> {
    Ok(match value_at(attr, None)? {
        None => None,
        Some(Value::TokenVec(v)) => Some(v.iter().map(|t| t.as_str().to_string()).collect()),
        Some(Value::StringVec(v)) => Some(v),
        Some(v) => return Err(wrong(attr, "token[]", &v)),
    })
}

/// A `token` or `string`.
pub(crate) fn token(attr: &Attribute) -> Result<Option<String>> {
    Ok(match value_at(attr, None)? {
        None => None,
        Some(Value::Token(t)) => Some(t.as_str().to_string()),
        Some(Value::String(s)) => Some(s),
        Some(v) => return Err(wrong(attr, "a token", &v)),
    })
}

/// A scalar number of any USD numeric type.
pub(crate) fn number(v: &Value) -> Option<f64> {
    Some(match v {
        Value::Float(x) => f64::from(*x),
        Value::Double(x) => *x,
        Value::Half(x) => f64::from(x.to_f32()),
        Value::Int(x) => f64::from(*x),
        Value::Int64(x) => *x as f64,
        Value::Uint(x) => f64::from(*x),
        _ => return None,
    })
}

/// A metadata value of a prim's attribute (`interpolation`, `elementSize`).
pub(crate) fn attr_metadata(attr: &Attribute, key: &str) -> Result<Option<Value>> {
    let what = attr.path().as_str().to_string();
    attr.get_metadata::<Value>(key).map_err(|e| usd_err(&what, e))
}

/// A stage-level metadata value (`upAxis`, `metersPerUnit`).
pub(crate) fn stage_metadata(stage: &Stage, key: &str) -> Result<Option<Value>> {
    stage.stage_metadata(key).map_err(|e| usd_err(&format!("the stage's {key}"), e))
}

/// A quaternion of openusd's (w, x, y, z) as glam's.
pub(crate) fn quat(q: &gf::Quatf) -> DQuat {
    DQuat::from_xyzw(f64::from(q.x), f64::from(q.y), f64::from(q.z), f64::from(q.w))
}

/// A 3-vector of openusd's as glam's (f64).
pub(crate) fn dvec3(v: &gf::Vec3f) -> DVec3 {
    DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// `path` as an sdf path, with the importer's error.
pub(crate) fn sdf_path(path: &str) -> Result<sdf::Path> {
    sdf::Path::new(path).map_err(|e| usd_err(&format!("path '{path}'"), e))
}
