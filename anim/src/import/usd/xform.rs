//! Local-to-world transforms of prims (UsdGeomXformCache's rule: each prim's `xformOpOrder`
//! composed onto its parent's, up to the root or a `!resetXformStack!`).
//!
//! openusd 0.6.0 composes one prim's ops (`Xformable::local_to_parent_transform`) but has no
//! world transform, and its `Xformable` trait is implemented only on typed schemas; this view
//! gives any prim the trait so the walk can use openusd's op evaluation unchanged.

use glam::DMat4;
use openusd::schemas::geom::{Imageable, Xformable};
use openusd::usd::{Prim, SchemaBase, SchemaKind, Stage, TimeCode};

use super::values::{mat, sdf_path, usd_err};
use crate::error::Result;

/// Any prim seen as `Xformable` (see the module docs).
struct AnyXformable(Prim);

impl SchemaBase for AnyXformable {
    const KIND: SchemaKind = SchemaKind::ConcreteTyped;
    fn prim(&self) -> &Prim {
        &self.0
    }
}
impl Imageable for AnyXformable {}
impl Xformable for AnyXformable {}

/// The most ancestors a path may have (namespace depth), a bound on the walk.
const MAX_DEPTH: usize = 1024;

/// The local-to-world transform of the prim at `path` at `time` (the earliest when
/// `None`), in the stage's own space, as a column-vector matrix.
pub(crate) fn local_to_world(stage: &Stage, path: &str, time: Option<f64>) -> Result<DMat4> {
    let mut world = DMat4::IDENTITY;
    let mut cur = sdf_path(path)?;
    for _ in 0..MAX_DEPTH {
        if cur.is_abs_root() {
            return Ok(world);
        }
        let x = AnyXformable(stage.prim(cur.clone()));
        let what = format!("the transform of {}", cur.as_str());
        let t = time.map_or(TimeCode::EARLIEST, TimeCode::new);
        let local = x.local_to_parent_transform(t).map_err(|e| usd_err(&what, e))?;
        world = mat(&local) * world;
        if x.resets_xform_stack().map_err(|e| usd_err(&what, e))? {
            return Ok(world);
        }
        match cur.parent() {
            Some(p) => cur = p,
            None => return Ok(world),
        }
    }
    Ok(world)
}
