//! USD rigs (`.usd`, `.usda`, `.usdc`, `.usdz`) through `openusd` 0.6.0, the pure-Rust USD
//! library: its layer readers (text, crate, zip package), its composition engine (sublayers,
//! references, payloads, variants, inherits, with LIVRPS strength order) and its UsdSkel
//! schemas; what it lacks is done here and said in each file.
//!
//! How a stage becomes a [`Rig`]:
//! * the **skeleton** is the `Skeleton` the first skinned mesh binds to (else the first in the
//!   stage), with the Skeleton prim as joint 0 ([`skeleton`]); other Skeletons are reported
//!   and not used. A stage without one gets a single joint 0 named after the stage;
//! * **meshes** are the stage's active, loaded `Mesh` prims of default or render purpose
//!   ([`mesh`]: vertex order, skinning, blend shapes); their materials ([`material`]);
//! * **clips** are the `SkelAnimation` prims ([`animation`]), named by prim name, the one the
//!   Skeleton's (inherited) `skel:animationSource` binds first, so it is the rig's default;
//! * **cameras** are the `Camera` prims ([`camera`]);
//! * `upAxis` and `metersPerUnit` are converted once, by joint 0's rest transform
//!   ([`units`]); `timeCodesPerSecond` and `startTimeCode` make clip times seconds from the
//!   start.
//!
//! Every layer, reference, payload and texture is read through the job's sandbox
//! ([`resolver`]); `.usdz` packages are checked before use ([`package`]). openusd 0.6.0
//! panics on some malformed crate files (`todo!()` for crate versions before 0.4.0, slicing
//! on bad offsets), so reading runs under `catch_unwind` and a panic becomes an error naming
//! the file. It also allocates the element counts a crate file declares before checking them
//! against the file's size; [`crate_check`] checks a crate file's table of contents, section
//! sizes, every value's counts and nesting ([`crate_values`]) and its path tree
//! ([`crate_paths`]) before openusd reads it.

mod animation;
mod blend_shape;
mod camera;
mod crate_check;
mod crate_paths;
mod crate_values;
mod dependencies;
pub use dependencies::layer_dependencies;
mod material;
mod mesh;
pub mod motion;
mod package;
mod resolver;
mod skeleton;
mod text_check;
mod units;
mod values;
mod xform;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use openusd::usd::{PrimPredicate, Stage};

use crate::camera::RigCamera;
use crate::clip::Clip;
use crate::error::{Error, Result};
use crate::import::Sandbox;
use crate::joint::JointKind;
use crate::rig::{NamedClip, Rig, RigSource};
use crate::skeleton::{Joint, Skeleton, uniquify_names};
use crate::transform::Transform;

use animation::StageTime;
use mesh::MeshContext;
use resolver::SandboxResolver;
use units::StageUnits;

/// Which USD encoding a file's bytes are (told apart by content).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UsdEncoding {
    /// Text: starts with `#usda 1.0`.
    Usda,
    /// Binary crate file: starts with `PXR-USDC`.
    Usdc,
    /// A zip package whose first entry is a USD layer.
    Usdz,
}

impl UsdEncoding {
    /// The encoding of a file that starts with `head` (its first few hundred bytes), if any.
    pub fn sniff(head: &[u8]) -> Option<UsdEncoding> {
        if head.starts_with(b"PXR-USDC") {
            Some(UsdEncoding::Usdc)
        } else if head.starts_with(b"#usda ") {
            Some(UsdEncoding::Usda)
        } else if package::looks_like_usdz(head) {
            Some(UsdEncoding::Usdz)
        } else {
            None
        }
    }

    /// `usda`, `usdc` or `usdz`.
    pub fn name(self) -> &'static str {
        match self {
            UsdEncoding::Usda => "usda",
            UsdEncoding::Usdc => "usdc",
            UsdEncoding::Usdz => "usdz",
        }
    }
}

/// Loads a USD file as a rig; it and everything it names may be read only from its own
/// folder (see [`load_usd_rig_in`]).
pub fn load_usd_rig(path: &Path) -> Result<Rig> {
    let sandbox = Sandbox::of_file(path).map_err(|e| e.in_file(path))?;
    load_usd_rig_in(path, &sandbox)
}

/// Loads a USD file that is inside `sandbox`; every layer, package entry and texture it
/// reaches is read through the sandbox and counts against its budget.
pub fn load_usd_rig_in(path: &Path, sandbox: &Sandbox) -> Result<Rig> {
    load(path, sandbox).map_err(|e| e.in_file(path))
}

fn load(path: &Path, sandbox: &Sandbox) -> Result<Rig> {
    let canonical = sandbox.check(path)?;
    let resolver = SandboxResolver::new(sandbox.clone());
    // Checked here so the error is about the file itself, before openusd sees it.
    let head = resolver.read_head(&canonical)?;
    let encoding = UsdEncoding::sniff(&head).ok_or_else(|| {
        Error::new("is not a USD file: it starts with neither '#usda 1.0' nor 'PXR-USDC' and is not a usdz package")
    })?;
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
    if !matches!(ext.as_str(), "usd" | "usda" | "usdc" | "usdz") {
        // openusd picks a layer's reader by its name's extension.
        return Err(Error::new(format!(
            "holds USD ({}) but is named '.{ext}'; name it .usd or .{} to read it",
            encoding.name(),
            encoding.name()
        )));
    }
    let before = resolver.bytes_read();
    let outcome = catch_unwind(AssertUnwindSafe(|| read_stage(&canonical, &resolver)));
    sandbox.charge(resolver.bytes_read().saturating_sub(before), "the USD layers")?;
    match outcome {
        Ok(r) => r,
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("no message");
            Err(Error::new(format!(
                "is a malformed {} file: the USD reader (openusd) failed on it: {msg}",
                encoding.name()
            )))
        }
    }
}

/// What `kinetrace inspect` says about a USD stage beside its rig (its `usd` object, in the
/// documented JSON form: these field names are that form's).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StageInfo {
    /// `usda`, `usdc` or `usdz` (by content).
    pub encoding: &'static str,
    /// `Y` or `Z`.
    pub up_axis: &'static str,
    /// Metres per stage unit (UsdGeom's fallback 0.01 when unauthored).
    pub meters_per_unit: f64,
    /// `timeCodesPerSecond`.
    pub time_codes_per_second: f64,
    /// `startTimeCode` (0 when unauthored): clip time 0.
    pub start_time_code: f64,
    /// The conversion into kinetrace's space, in words.
    pub conversion: String,
}

/// The stage metadata of the USD file at `path` (read from its folder only).
pub fn stage_info(path: &Path) -> Result<StageInfo> {
    let sandbox = Sandbox::of_file(path).map_err(|e| e.in_file(path))?;
    let inner = || -> Result<StageInfo> {
        let canonical = sandbox.check(path)?;
        let resolver = SandboxResolver::new(sandbox.clone());
        let head = resolver.read_head(&canonical)?;
        let encoding = UsdEncoding::sniff(&head).ok_or_else(|| Error::new("is not a USD file"))?;
        let stage = catch_unwind(AssertUnwindSafe(|| open_stage(&canonical, &resolver)))
            .map_err(|_| Error::new("is a malformed USD file: the USD reader (openusd) failed on it"))??;
        let units = StageUnits::of(&stage)?;
        let time = stage_time(&stage)?;
        Ok(StageInfo {
            encoding: encoding.name(),
            up_axis: if units.z_up { "Z" } else { "Y" },
            meters_per_unit: units.meters_per_unit,
            time_codes_per_second: time.codes_per_second,
            start_time_code: time.start,
            conversion: units.describe(),
        })
    };
    inner().map_err(|e| e.in_file(path))
}

fn stage_time(stage: &Stage) -> Result<StageTime> {
    let time = StageTime {
        codes_per_second: stage.time_codes_per_second(),
        start: if stage.has_authored_time_code_range() { stage.start_time_code() } else { 0.0 },
    };
    if !(time.codes_per_second.is_finite() && time.codes_per_second > 0.0) {
        return Err(Error::new(format!("has timeCodesPerSecond {}, not a positive number", time.codes_per_second)));
    }
    Ok(time)
}

/// Opens and composes the stage through the sandbox resolver.
fn open_stage(path: &Path, resolver: &SandboxResolver) -> Result<Stage> {
    let path_str = path.to_str().ok_or_else(|| Error::new("has a path that is not UTF-8"))?;
    let opened = Stage::builder().resolver(resolver.clone()).open(path_str);
    let refused = resolver.refused();
    let stage = match opened {
        Ok(s) => s,
        Err(e) if !refused.is_empty() => {
            return Err(Error::new(format!("{} (the USD reader: {e})", refused.join("; "))));
        }
        Err(e) => return Err(Error::new(format!("cannot be read as USD: {e:#}"))),
    };
    Ok(stage)
}

fn read_stage(path: &Path, resolver: &SandboxResolver) -> Result<Rig> {
    let stage = open_stage(path, resolver)?;
    // Collect prims; reference/payload errors accrue as prims are composed.
    let mut prims: Vec<(String, String)> = Vec::new();
    let mut type_err = None;
    stage
        .traverse(PrimPredicate::DEFAULT, |p| {
            let prim = stage.prim(p.clone());
            match prim.type_name() {
                Ok(t) => prims.push((p.as_str().to_string(), t.map(|t| t.as_str().to_string()).unwrap_or_default())),
                Err(e) => type_err = Some(format!("{}: {e}", p.as_str())),
            }
        })
        .map_err(|e| Error::new(format!("cannot be composed: {e:#}")))?;
    if let Some(e) = type_err {
        return Err(Error::new(e));
    }
    let refused = resolver.refused();
    if !refused.is_empty() {
        return Err(Error::new(refused.join("; ")));
    }
    let errors: Vec<String> = stage.composition_errors().iter().map(|e| e.to_string()).collect();
    if !errors.is_empty() {
        return Err(Error::new(format!("has composition errors: {}", errors.join("; "))));
    }
    let of_type = |t: &str| prims.iter().filter(|(_, ty)| ty == t).map(|(p, _)| p.clone()).collect::<Vec<_>>();
    let units = StageUnits::of(&stage)?;
    let to_kt = units.to_kinetrace();
    let mut warnings = Vec::new();
    let time = stage_time(&stage)?;
    let meshes_paths: Vec<String> = of_type("Mesh")
        .into_iter()
        .filter(|p| {
            let purpose = values::token(&stage.prim(p.as_str()).attribute("purpose")).ok().flatten();
            matches!(purpose.as_deref(), None | Some("default") | Some("render"))
        })
        .collect();
    let skeletons = of_type("Skeleton");
    // The skeleton: the first skinned mesh's, else the first.
    let mut skel_path = None;
    for m in &meshes_paths {
        if let Some(b) = openusd::schemas::skel::SkelBindingAPI::get(&stage, m.as_str()).ok().flatten()
            && let Some(s) = b.inherited_skeleton().ok().flatten()
        {
            skel_path = Some(s.as_str().to_string());
            break;
        }
    }
    let skel_path = skel_path.or_else(|| skeletons.first().cloned());
    for s in &skeletons {
        if Some(s) != skel_path.as_ref() {
            warnings.push(format!(
                "Skeleton {s} is not used: a rig has one skeleton (the one of {})",
                skel_path.as_deref().unwrap_or("-")
            ));
        }
    }
    let stem = path.file_stem().map_or("usd".into(), |s| s.to_string_lossy().into_owned());
    let (skel, root_world, mut joints) = match &skel_path {
        Some(sp) => {
            let root_world = to_kt * xform::local_to_world(&stage, sp, None)?;
            let name = sp.rsplit('/').next().unwrap_or("Skeleton");
            let s = skeleton::read_skeleton(&stage, sp, root_world, name)?;
            let joints = s.joints.clone();
            (Some(s), root_world, joints)
        }
        None => {
            let root = Joint {
                name: stem.clone(),
                parent: None,
                rest: Transform::from_affine(&skeleton::affine(&to_kt, "the unit conversion")?),
                kind: JointKind::Free,
            };
            (None, to_kt, vec![root])
        }
    };
    // Meshes and materials.
    let ctx =
        MeshContext { skeleton: skel.as_ref(), skeleton_path: skel_path.as_deref(), root_world, to_kinetrace: to_kt };
    let mut materials = material::Materials::new(&stage, resolver);
    let mut meshes = Vec::new();
    let mut mesh_shapes = Vec::new();
    for m in &meshes_paths {
        let mut read = mesh::read_mesh(&stage, m, &ctx, &mut warnings)?;
        read.mesh.material = materials.bound(m, &mut warnings)?;
        if let Some(mi) = read.mesh.material {
            let c = materials.library.materials[mi].base_color_factor;
            read.mesh.base_color = [c[0], c[1], c[2]];
        }
        meshes.push(read.mesh);
        mesh_shapes.push(read.blend_shapes);
    }
    let library = materials.library;
    // Cameras: root joints.
    let mut cameras = Vec::new();
    for c in of_type("Camera") {
        let projection = camera::read_projection(&stage, &c)?;
        let world = to_kt * xform::local_to_world(&stage, &c, None)?;
        let rest = Transform::from_affine(&skeleton::affine(&world, &format!("the transform of Camera {c}"))?);
        let name = c.rsplit('/').next().unwrap_or("Camera").to_string();
        joints.push(Joint { name: name.clone(), parent: None, rest, kind: JointKind::Free });
        cameras.push((name, joints.len() - 1, projection));
    }
    let mut names: Vec<String> = joints.iter().map(|j| j.name.clone()).collect();
    uniquify_names(&mut names);
    for (j, n) in joints.iter_mut().zip(names) {
        j.name = n;
    }
    let skeleton = Skeleton::new(joints)?;
    let cameras = cameras
        .into_iter()
        .map(|(name, joint, projection)| RigCamera {
            name: Some(name),
            node: skeleton.joint(joint).name.clone(),
            joint,
            projection,
        })
        .collect();
    // Animations: the bound one first.
    let bound = skel_path.as_deref().map(|s| bound_animation(&stage, s)).transpose()?.flatten();
    let mut anim_paths = of_type("SkelAnimation");
    if let Some(b) = &bound
        && let Some(i) = anim_paths.iter().position(|p| p == b)
    {
        let p = anim_paths.remove(i);
        anim_paths.insert(0, p);
    }
    let mut anim_names: Vec<String> =
        anim_paths.iter().map(|p| p.rsplit('/').next().unwrap_or(p).to_string()).collect();
    uniquify_names(&mut anim_names);
    let mut animations = Vec::new();
    for (p, name) in anim_paths.iter().zip(anim_names) {
        let clip = animation::read_animation(&stage, p, skel.as_ref(), &mesh_shapes, time, &mut warnings)?;
        animations.push(NamedClip { name, clip: Clip::Gltf(clip) });
    }
    Ok(Rig { name: stem, source: RigSource::Usd, skeleton, meshes, animations, cameras, materials: library, warnings })
}

/// The SkelAnimation the Skeleton at `skel` binds: `skel:animationSource` on it or its
/// nearest ancestor that authors one (UsdSkel's inheritance rule).
fn bound_animation(stage: &Stage, skel: &str) -> Result<Option<String>> {
    let mut cur = values::sdf_path(skel)?;
    loop {
        let rel =
            stage.relationship(cur.append_property("skel:animationSource").map_err(|e| values::usd_err(skel, e))?);
        if let Some(t) = rel.targets().map_err(|e| values::usd_err(skel, e))?.into_iter().next() {
            return Ok(Some(t.as_str().to_string()));
        }
        match cur.parent() {
            Some(p) if !cur.is_abs_root() && !p.as_str().is_empty() => cur = p,
            _ => return Ok(None),
        }
    }
}

#[cfg(test)]
mod tests;
