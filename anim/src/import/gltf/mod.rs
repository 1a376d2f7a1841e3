//! glTF 2.0 rigs through the `gltf` crate: the node tree as the skeleton, every skinned
//! primitive instance, the file's animations.
//!
//! The crate panics on some invalid files (a JOINTS_0 accessor of UNSIGNED_INT makes
//! `Reader::read_joints` hit `unreachable!()`; an accessor with `count: 0` underflows), so
//! every accessor is validated here, component type, dimensions, count and buffer bounds,
//! before any reader touches it. Errors name the accessor, mesh, node or animation.

mod buffers;
pub mod camera;
pub mod material;

use std::collections::HashMap;
use std::path::Path;

use glam::{DAffine3, DMat4, DQuat, DVec3, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::animation::util::ReadOutputs;
use gltf::animation::{Interpolation as GltfInterpolation, Property};
use gltf::mesh::Mode;

use crate::clip::Clip;
use crate::clip::gltf_clip::{GltfClip, WeightsChannel};
use crate::error::{Error, Result};
use crate::import::Sandbox;
use crate::joint::JointKind;
use crate::mesh::{Influences, MorphTarget, SkinnedMesh};
use crate::rig::{NamedClip, Rig, RigSource};
use crate::skeleton::{Joint, Skeleton, uniquify_names};
use crate::track::{Interpolation, Track};
use crate::transform::Transform;

/// What an accessor must look like to be read as a given attribute.
pub(crate) struct Expect {
    pub(crate) what: &'static str,
    pub(crate) types: &'static [DataType],
    pub(crate) dims: &'static [Dimensions],
    /// `Some(true)`: integer types must be normalized; `Some(false)`: must not be.
    pub(crate) normalized_ints: Option<bool>,
}

/// Checks everything the `gltf` readers assume about an accessor.
pub(crate) fn check_accessor(acc: &gltf::Accessor, expect: &Expect, buffers: &[gltf::buffer::Data]) -> Result<()> {
    let name = match acc.name() {
        Some(n) => format!("accessor {} ('{n}')", acc.index()),
        None => format!("accessor {}", acc.index()),
    };
    let fail = |m: String| Err(Error::new(format!("{name}, used as {}: {m}", expect.what)));
    if !expect.types.contains(&acc.data_type()) {
        return fail(format!("component type {:?} is not allowed here (allowed: {:?})", acc.data_type(), expect.types));
    }
    if !expect.dims.contains(&acc.dimensions()) {
        return fail(format!("type {:?} is not allowed here (allowed: {:?})", acc.dimensions(), expect.dims));
    }
    if let Some(norm) = expect.normalized_ints
        && acc.data_type() != DataType::F32
        && acc.normalized() != norm
    {
        return fail(format!("integer components must {}be normalized", if norm { "" } else { "not " }));
    }
    if acc.count() == 0 {
        return fail("has count 0".into());
    }
    let elem = acc.size();
    let in_bounds = |view: &gltf::buffer::View, offset: usize, count: usize, elem: usize| -> Result<()> {
        let stride = view.stride().unwrap_or(elem);
        if stride < elem {
            return Err(Error::new(format!(
                "buffer view {} has stride {stride}, smaller than the element size {elem}",
                view.index()
            )));
        }
        let end = offset
            .checked_add(stride.checked_mul(count - 1).ok_or_else(|| Error::new("size overflows"))?)
            .and_then(|x| x.checked_add(elem))
            .ok_or_else(|| Error::new("size overflows"))?;
        if end > view.length() {
            return Err(Error::new(format!(
                "needs {end} bytes but buffer view {} has {}",
                view.index(),
                view.length()
            )));
        }
        let buf_len = buffers.get(view.buffer().index()).map_or(0, |b| b.len());
        if view.offset().checked_add(view.length()).is_none_or(|e| e > buf_len) {
            return Err(Error::new(format!(
                "buffer view {} runs past the end of buffer {} ({buf_len} bytes)",
                view.index(),
                view.buffer().index()
            )));
        }
        Ok(())
    };
    match (acc.view(), acc.sparse()) {
        (Some(view), _) => in_bounds(&view, acc.offset(), acc.count(), elem).or_else(|e| fail(e.message))?,
        (None, None) => return fail("has no buffer view and no sparse data".into()),
        (None, Some(_)) => {}
    }
    if let Some(sparse) = acc.sparse() {
        if sparse.count() == 0 || sparse.count() > acc.count() {
            return fail(format!("sparse count {} must be between 1 and {}", sparse.count(), acc.count()));
        }
        let idx = sparse.indices();
        let idx_size = match idx.index_type() {
            gltf::accessor::sparse::IndexType::U8 => 1,
            gltf::accessor::sparse::IndexType::U16 => 2,
            gltf::accessor::sparse::IndexType::U32 => 4,
        };
        in_bounds(&idx.view(), idx.offset(), sparse.count(), idx_size)
            .or_else(|m| fail(format!("sparse indices: {m}")))?;
        let vals = sparse.values();
        in_bounds(&vals.view(), vals.offset(), sparse.count(), elem)
            .or_else(|m| fail(format!("sparse values: {m}")))?;
    }
    Ok(())
}

const F32: &[DataType] = &[DataType::F32];
const POSITION: Expect = Expect { what: "POSITION", types: F32, dims: &[Dimensions::Vec3], normalized_ints: None };
const NORMAL: Expect = Expect { what: "NORMAL", types: F32, dims: &[Dimensions::Vec3], normalized_ints: None };
const INDICES: Expect = Expect {
    what: "indices",
    types: &[DataType::U8, DataType::U16, DataType::U32],
    dims: &[Dimensions::Scalar],
    normalized_ints: Some(false),
};
const JOINTS: Expect = Expect {
    what: "JOINTS_n",
    types: &[DataType::U8, DataType::U16],
    dims: &[Dimensions::Vec4],
    normalized_ints: Some(false),
};
const WEIGHTS: Expect = Expect {
    what: "WEIGHTS_n",
    types: &[DataType::F32, DataType::U8, DataType::U16],
    dims: &[Dimensions::Vec4],
    normalized_ints: Some(true),
};
const IBM: Expect =
    Expect { what: "inverseBindMatrices", types: F32, dims: &[Dimensions::Mat4], normalized_ints: None };
const TIMES: Expect =
    Expect { what: "animation input", types: F32, dims: &[Dimensions::Scalar], normalized_ints: None };
const VEC3_OUT: Expect = Expect {
    what: "animation output (translation/scale)",
    types: F32,
    dims: &[Dimensions::Vec3],
    normalized_ints: None,
};
const ROT_OUT: Expect = Expect {
    what: "animation output (rotation)",
    types: &[DataType::F32, DataType::I8, DataType::U8, DataType::I16, DataType::U16],
    dims: &[Dimensions::Vec4],
    normalized_ints: Some(true),
};
const WEIGHTS_OUT: Expect = Expect {
    what: "animation output (weights)",
    types: &[DataType::F32, DataType::I8, DataType::U8, DataType::I16, DataType::U16],
    dims: &[Dimensions::Scalar],
    normalized_ints: Some(true),
};

/// Loads a .gltf or .glb file as a rig; its buffers and images may be read only from the
/// file's own folder (see [`load_gltf_rig_in`]).
pub fn load_gltf_rig(path: &Path) -> Result<Rig> {
    let sandbox = Sandbox::of_file(path).map_err(|e| e.in_file(path))?;
    load_gltf_rig_in(path, &sandbox)
}

/// Loads a .gltf or .glb file that is inside `sandbox`; its external buffers and images are
/// read through it, relative to the file's folder, and every byte counts against its budget.
pub fn load_gltf_rig_in(path: &Path, sandbox: &Sandbox) -> Result<Rig> {
    let bytes = sandbox.read(path).map_err(|e| e.in_file(path))?;
    let folder = path.parent().unwrap_or(Path::new("."));
    load_gltf_bytes(&bytes, Some((sandbox, folder)), path).map_err(|e| e.in_file(path))
}

/// Loads a glTF (text or binary, told apart by content) from memory. `resources` is where
/// external URIs may be read: the sandbox and the glTF's folder they are relative to; with
/// `None` only the GLB's own chunk and `data:` URIs can be used. `name` names the rig.
pub fn load_gltf_bytes(bytes: &[u8], resources: Option<(&Sandbox, &Path)>, name: &Path) -> Result<Rig> {
    precheck_json(bytes)?;
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| Error::new(format!("not a valid glTF file: {e}")))?;
    let doc = gltf.document;
    let buffers = buffers::load_buffers(&doc, gltf.blob, resources)?;
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d.0[..]);

    // Skeleton: the nodes of the default scene (or of every scene), depth first.
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut is_child = vec![false; doc.nodes().len()];
            doc.nodes().flat_map(|n| n.children()).for_each(|c| is_child[c.index()] = true);
            doc.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    };
    let mut order: Vec<(gltf::Node, Option<usize>)> = Vec::new();
    let mut joint_of_node: Vec<Option<usize>> = vec![None; doc.nodes().len()];
    let mut stack: Vec<(gltf::Node, Option<usize>)> = roots.into_iter().rev().map(|n| (n, None)).collect();
    while let Some((node, parent)) = stack.pop() {
        if joint_of_node[node.index()].is_some() {
            return Err(Error::new(format!(
                "node {} is reached twice: the node hierarchy has a cycle or a node with two parents",
                node.index()
            )));
        }
        joint_of_node[node.index()] = Some(order.len());
        let me = order.len();
        let children: Vec<gltf::Node> = node.children().collect();
        order.push((node, parent));
        stack.extend(children.into_iter().rev().map(|c| (c, Some(me))));
    }
    let mut names: Vec<String> =
        order.iter().map(|(n, _)| n.name().map_or_else(|| format!("node{}", n.index()), str::to_string)).collect();
    uniquify_names(&mut names);
    let mut joints = Vec::with_capacity(order.len());
    let mut warnings = Vec::new();
    for ((node, parent), name) in order.iter().zip(names) {
        let (t, r, s) = node.transform().decomposed();
        let (rotation, off) = near_unit(DQuat::from_array(r.map(f64::from)))
            .map_err(|m| Error::new(format!("node {} ('{name}'): rotation {m}", node.index())))?;
        if let Some(len) = off {
            warnings.push(format!("node {} ('{name}'): rotation has length {len}; normalised", node.index()));
        }
        let rest =
            Transform { translation: DVec3::from(t.map(f64::from)), rotation, scale: DVec3::from(s.map(f64::from)) };
        if !rest.is_finite() {
            return Err(Error::new(format!("node {} ('{name}') has a non-finite transform", node.index())));
        }
        joints.push(Joint { name, parent: *parent, rest, kind: JointKind::Free });
    }
    let skeleton = Skeleton::new(joints)?;

    // Materials (with their decoded images), then meshes: every primitive of every mesh node
    // in the scene.
    let materials = material::load_materials(&doc, &buffers, resources)?;
    let mut meshes = Vec::new();
    let mut meshes_of_node: HashMap<usize, Vec<usize>> = HashMap::new();
    for (j, (node, _)) in order.iter().enumerate() {
        let Some(mesh) = node.mesh() else { continue };
        let node_name = skeleton.joint(j).name.clone();
        for prim in mesh.primitives() {
            let what = format!("mesh {} primitive {} (node '{node_name}')", mesh.index(), prim.index());
            if prim.mode() != Mode::Triangles {
                warnings.push(format!("{what}: mode {:?} is not triangles; skipped", prim.mode()));
                continue;
            }
            let m = read_primitive(&prim, node, j, &node_name, &joint_of_node, &buffers, &mut warnings)
                .and_then(|mut m| {
                    material::attach_material(&mut m, &prim, &buffers, &materials)?;
                    Ok(m)
                })
                .map_err(|e| Error::new(format!("{what}: {}", e.message)))?;
            meshes_of_node.entry(node.index()).or_default().push(meshes.len());
            meshes.push(m);
        }
    }

    // Animations.
    let mut animations = Vec::new();
    for anim in doc.animations() {
        // Unnamed animations are called `animation_<index>`, the name three.js's GLTFLoader gives
        // them, so clip names in the reference files and in jobs mean the same thing everywhere.
        let aname = anim.name().map_or_else(|| format!("animation_{}", anim.index()), str::to_string);
        let mut clip = GltfClip { mesh_count: meshes.len(), ..Default::default() };
        for (ci, channel) in anim.channels().enumerate() {
            let at = || format!("animation {} ('{aname}') channel {ci}", anim.index());
            let target = channel.target().node();
            let Some(joint) = joint_of_node[target.index()] else {
                warnings.push(format!("{}: targets node {}, which is not in the scene; ignored", at(), target.index()));
                continue;
            };
            let sampler = channel.sampler();
            check_accessor(&sampler.input(), &TIMES, &buffers)
                .map_err(|e| Error::new(format!("{}: {}", at(), e.message)))?;
            let property = channel.target().property();
            let out_expect = match property {
                Property::Translation | Property::Scale => &VEC3_OUT,
                Property::Rotation => &ROT_OUT,
                Property::MorphTargetWeights => &WEIGHTS_OUT,
            };
            check_accessor(&sampler.output(), out_expect, &buffers)
                .map_err(|e| Error::new(format!("{}: {}", at(), e.message)))?;
            let reader = channel.reader(get);
            let times: Vec<f64> = reader
                .read_inputs()
                .ok_or_else(|| Error::new(format!("{}: cannot read its input", at())))?
                .map(f64::from)
                .collect();
            let interpolation = match sampler.interpolation() {
                GltfInterpolation::Step => Interpolation::Step,
                GltfInterpolation::Linear => Interpolation::Linear,
                GltfInterpolation::CubicSpline => Interpolation::CubicSpline,
            };
            let cubic = interpolation == Interpolation::CubicSpline;
            let per_key = if cubic { 3 } else { 1 };
            let outputs =
                reader.read_outputs().ok_or_else(|| Error::new(format!("{}: cannot read its output", at())))?;
            let bad = |e: Error| e.context(at());
            match outputs {
                ReadOutputs::Translations(it) => {
                    let track =
                        vec3_track(&times, it.map(|v| DVec3::from(v.map(f64::from))).collect(), interpolation, per_key)
                            .map_err(bad)?;
                    clip.translations.push((joint, track));
                }
                ReadOutputs::Scales(it) => {
                    let track =
                        vec3_track(&times, it.map(|v| DVec3::from(v.map(f64::from))).collect(), interpolation, per_key)
                            .map_err(bad)?;
                    clip.scales.push((joint, track));
                }
                ReadOutputs::Rotations(r) => {
                    let raw: Vec<DQuat> = r.into_f32().map(|q| DQuat::from_array(q.map(f64::from))).collect();
                    let track = split_keys(&times, raw, interpolation, per_key).map_err(bad)?;
                    let mut renormalised = 0;
                    let track = track
                        .map_values(|k, q| {
                            let (unit, off) =
                                near_unit(q).map_err(|e| Error::new(format!("rotation key {k} {}", e.message)))?;
                            renormalised += usize::from(off.is_some());
                            Ok::<DQuat, Error>(unit)
                        })
                        .map_err(bad)?;
                    if renormalised > 0 {
                        warnings.push(format!(
                            "{}: {renormalised} rotation keys were not unit quaternions; normalised",
                            at()
                        ));
                    }
                    clip.rotations.push((joint, track));
                }
                ReadOutputs::MorphTargetWeights(w) => {
                    let raw: Vec<f64> = w.into_f32().map(f64::from).collect();
                    let n_targets =
                        target.mesh().and_then(|m| m.primitives().next()).map_or(0, |p| p.morph_targets().len());
                    if n_targets == 0 {
                        return Err(bad(Error::new("animates morph weights of a node without morph targets")));
                    }
                    if raw.len() != times.len() * per_key * n_targets {
                        return Err(bad(Error::new(format!(
                            "has {} weight values for {} keys of {n_targets} targets",
                            raw.len(),
                            times.len()
                        ))));
                    }
                    let targets = (0..n_targets)
                        .map(|t| {
                            let vals: Vec<f64> = raw.chunks(n_targets).map(|c| c[t]).collect();
                            split_keys(&times, vals, interpolation, per_key)
                        })
                        .collect::<std::result::Result<Vec<_>, _>>()
                        .map_err(bad)?;
                    let meshes = meshes_of_node.get(&target.index()).cloned().unwrap_or_default();
                    clip.weights.push(WeightsChannel { meshes, targets });
                }
            }
        }
        animations.push(NamedClip { name: aname, clip: Clip::Gltf(clip) });
    }
    let rig_name = name.file_stem().map_or("gltf".into(), |s| s.to_string_lossy().into_owned());
    let cameras = camera::read_cameras(&doc, &joint_of_node, &skeleton);
    Ok(Rig { name: rig_name, source: RigSource::Gltf, skeleton, meshes, animations, cameras, materials, warnings })
}

/// Checks what the `gltf` crate would panic on, before it sees the document (both found by
/// the `gltf` fuzz target): gltf-json 1.4.1's primitive validation indexes the accessor list
/// with the POSITION attribute's accessor index unchecked (`mesh.rs:151`), and an unknown
/// animation `target.path` (`"rotapion"`) passes validation, then `Target::property()`
/// unwraps it (`animation/mod.rs:217`); the sampler's `interpolation` is read the same way.
/// Anything this cannot read is left for the crate to report.
fn precheck_json(bytes: &[u8]) -> Result<()> {
    let json: &[u8] = if bytes.starts_with(b"glTF") {
        match gltf::Glb::from_slice(bytes) {
            Ok(glb) => return precheck_value(&glb.json),
            Err(_) => return Ok(()),
        }
    } else {
        bytes
    };
    precheck_value(json)
}

fn precheck_value(json: &[u8]) -> Result<()> {
    let Ok(doc) = serde_json::from_slice::<serde_json::Value>(json) else { return Ok(()) };
    let accessors = doc.get("accessors").and_then(|a| a.as_array()).map_or(0, Vec::len);
    let meshes = doc.get("meshes").and_then(|m| m.as_array()).map_or(&[][..], Vec::as_slice);
    for (m, mesh) in meshes.iter().enumerate() {
        let prims = mesh.get("primitives").and_then(|p| p.as_array()).map_or(&[][..], Vec::as_slice);
        for (p, prim) in prims.iter().enumerate() {
            if let Some(i) = prim.get("attributes").and_then(|a| a.get("POSITION")).and_then(|i| i.as_u64())
                && i as usize >= accessors
            {
                return Err(Error::new(format!(
                    "mesh {m} primitive {p}: attributes.POSITION refers to accessor {i}, but the file has {accessors} accessors"
                )));
            }
        }
    }
    let animations = doc.get("animations").and_then(|a| a.as_array()).map_or(&[][..], Vec::as_slice);
    for (a, anim) in animations.iter().enumerate() {
        let channels = anim.get("channels").and_then(|c| c.as_array()).map_or(&[][..], Vec::as_slice);
        for (c, channel) in channels.iter().enumerate() {
            if let Some(path) = channel.get("target").and_then(|t| t.get("path"))
                && !matches!(path.as_str(), Some("translation" | "rotation" | "scale" | "weights"))
            {
                return Err(Error::new(format!(
                    "animation {a} channel {c}: target.path {path} is not translation, rotation, scale or weights"
                )));
            }
        }
        let samplers = anim.get("samplers").and_then(|s| s.as_array()).map_or(&[][..], Vec::as_slice);
        for (i, sampler) in samplers.iter().enumerate() {
            if let Some(interp) = sampler.get("interpolation")
                && !matches!(interp.as_str(), Some("LINEAR" | "STEP" | "CUBICSPLINE"))
            {
                return Err(Error::new(format!(
                    "animation {a} sampler {i}: interpolation {interp} is not LINEAR, STEP or CUBICSPLINE"
                )));
            }
        }
    }
    Ok(())
}

/// glTF rotations are unit quaternions (Specification §5.25, §3.11 "rotation: XYZW unit
/// quaternion"), but exporters write rounded values (SimpleSkin has `0, 0, 0.707, 0.707`,
/// length 0.99985, which glTF-Validator accepts). Like three.js we use a near-unit quaternion
/// exactly as stored, so rounding in the file shows up the same way in every viewer; one whose
/// length is off by more than 1e-3 is normalised and its length returned (the caller warns);
/// zero or non-finite ones are refused.
fn near_unit(q: DQuat) -> Result<(DQuat, Option<f64>)> {
    let len = q.length();
    if !q.is_finite() || !len.is_finite() {
        return Err(Error::new(format!("{:?} is not finite", q.to_array())));
    }
    if len < 1e-6 {
        return Err(Error::new(format!("{:?} has length {len}, not a rotation", q.to_array())));
    }
    Ok(if (len - 1.0).abs() <= 1e-3 { (q, None) } else { (q / len, Some(len)) })
}

fn vec3_track(times: &[f64], raw: Vec<DVec3>, interpolation: Interpolation, per_key: usize) -> Result<Track<DVec3>> {
    split_keys(times, raw, interpolation, per_key)
}

/// Builds a track from glTF sampler data; CUBICSPLINE outputs are `[a_k, v_k, b_k]` triplets.
fn split_keys<T: crate::track::Animatable>(
    times: &[f64],
    raw: Vec<T>,
    interpolation: Interpolation,
    per_key: usize,
) -> Result<Track<T>> {
    if raw.len() != times.len() * per_key {
        return Err(Error::new(format!(
            "has {} output values for {} input times (expected {})",
            raw.len(),
            times.len(),
            times.len() * per_key
        )));
    }
    if per_key == 3 && times.len() < 2 {
        return Err(Error::new("CUBICSPLINE needs at least two keys"));
    }
    let (values, tangents) = if per_key == 3 {
        (raw.chunks(3).map(|c| c[1]).collect(), raw.chunks(3).map(|c| (c[0], c[2])).collect())
    } else {
        (raw, Vec::new())
    };
    Track::new(times.to_vec(), values, tangents, interpolation)
}

fn read_primitive(
    prim: &gltf::Primitive,
    node: &gltf::Node,
    node_joint: usize,
    node_name: &str,
    joint_of_node: &[Option<usize>],
    buffers: &[gltf::buffer::Data],
    warnings: &mut Vec<String>,
) -> Result<SkinnedMesh> {
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d.0[..]);
    let pos_acc = prim.get(&gltf::Semantic::Positions).ok_or_else(|| Error::new("has no POSITION attribute"))?;
    check_accessor(&pos_acc, &POSITION, buffers)?;
    let reader = prim.reader(get);
    let positions: Vec<Vec3> =
        reader.read_positions().ok_or_else(|| Error::new("cannot read POSITION"))?.map(Vec3::from).collect();
    let n = positions.len();
    let normals = match prim.get(&gltf::Semantic::Normals) {
        Some(acc) => {
            check_accessor(&acc, &NORMAL, buffers)?;
            let v: Vec<Vec3> =
                reader.read_normals().ok_or_else(|| Error::new("cannot read NORMAL"))?.map(Vec3::from).collect();
            if v.len() != n {
                return Err(Error::new(format!("has {} normals for {n} positions", v.len())));
            }
            Some(v)
        }
        None => None,
    };
    let indices: Vec<[u32; 3]> = match prim.indices() {
        Some(acc) => {
            check_accessor(&acc, &INDICES, buffers)?;
            let flat: Vec<u32> =
                reader.read_indices().ok_or_else(|| Error::new("cannot read indices"))?.into_u32().collect();
            if !flat.len().is_multiple_of(3) {
                return Err(Error::new(format!("has {} indices, not a multiple of 3", flat.len())));
            }
            flat.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
        }
        None => {
            if !n.is_multiple_of(3) {
                return Err(Error::new(format!("has {n} vertices and no indices, not a multiple of 3")));
            }
            (0..n as u32 / 3).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect()
        }
    };

    // Morph targets (POSITION and NORMAL displacements).
    for (ti, target) in prim.morph_targets().enumerate() {
        if let Some(acc) = target.positions() {
            check_accessor(&acc, &POSITION, buffers)
                .map_err(|e| Error::new(format!("morph target {ti}: {}", e.message)))?;
        }
        if let Some(acc) = target.normals() {
            check_accessor(&acc, &NORMAL, buffers)
                .map_err(|e| Error::new(format!("morph target {ti}: {}", e.message)))?;
        }
    }
    let morph_reader = prim.reader(get);
    let mut targets_out = Vec::new();
    for (ti, it) in morph_reader.read_morph_targets().enumerate() {
        let (p, nrm, _t) = it;
        let positions: Vec<Vec3> = p.map_or_else(|| vec![Vec3::ZERO; n], |p| p.map(Vec3::from).collect());
        let normals: Option<Vec<Vec3>> = nrm.map(|x| x.map(Vec3::from).collect());
        if positions.len() != n || normals.as_ref().is_some_and(|v| v.len() != n) {
            return Err(Error::new(format!("morph target {ti} has a different vertex count than POSITION ({n})")));
        }
        targets_out.push(MorphTarget { positions, normals, inbetweens: Vec::new() });
    }
    let default_morph_weights: Vec<f32> = node
        .weights()
        .or_else(|| node.mesh().and_then(|m| m.weights()))
        .map(|w| w.to_vec())
        .unwrap_or_else(|| vec![0.0; targets_out.len()]);

    let base_color = {
        let c = prim.material().pbr_metallic_roughness().base_color_factor();
        [c[0], c[1], c[2]]
    };

    let (joints, inverse_bind, influences) = match node.skin() {
        None => {
            // A mesh without a skin moves rigidly with its node.
            let lists = vec![vec![(0u16, 1.0f32)]; n];
            (vec![node_joint], vec![DAffine3::IDENTITY], Influences::from_lists(&lists, 1e-6).0)
        }
        Some(skin) => {
            let mut joints = Vec::new();
            for jn in skin.joints() {
                let j = joint_of_node[jn.index()].ok_or_else(|| {
                    Error::new(format!(
                        "skin {} uses node {} as a joint, but that node is not in the scene",
                        skin.index(),
                        jn.index()
                    ))
                })?;
                joints.push(j);
            }
            if joints.len() > u16::MAX as usize {
                return Err(Error::new(format!(
                    "skin {} has {} joints; at most 65535 are supported",
                    skin.index(),
                    joints.len()
                )));
            }
            let inverse_bind: Vec<DAffine3> = match skin.inverse_bind_matrices() {
                Some(acc) => {
                    check_accessor(&acc, &IBM, buffers)
                        .map_err(|e| Error::new(format!("skin {}: {}", skin.index(), e.message)))?;
                    let mats: Vec<[[f32; 4]; 4]> = skin
                        .reader(get)
                        .read_inverse_bind_matrices()
                        .ok_or_else(|| Error::new("cannot read inverse bind matrices"))?
                        .collect();
                    if mats.len() < joints.len() {
                        return Err(Error::new(format!(
                            "skin {} has {} inverse bind matrices for {} joints",
                            skin.index(),
                            mats.len(),
                            joints.len()
                        )));
                    }
                    mats.iter()
                        .take(joints.len())
                        .map(|m| DAffine3::from_mat4(DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from)))))
                        .collect()
                }
                None => vec![DAffine3::IDENTITY; joints.len()],
            };
            if inverse_bind.iter().any(|m| !m.is_finite()) {
                return Err(Error::new(format!("skin {} has a non-finite inverse bind matrix", skin.index())));
            }
            let mut lists: Vec<Vec<(u16, f32)>> = vec![Vec::with_capacity(4); n];
            let mut set = 0;
            loop {
                let (ja, wa) = (prim.get(&gltf::Semantic::Joints(set)), prim.get(&gltf::Semantic::Weights(set)));
                let (ja, wa) = match (ja, wa) {
                    (Some(j), Some(w)) => (j, w),
                    (None, None) => break,
                    _ => {
                        return Err(Error::new(format!(
                            "has JOINTS_{set} without WEIGHTS_{set} or the other way round"
                        )));
                    }
                };
                check_accessor(&ja, &JOINTS, buffers)?;
                check_accessor(&wa, &WEIGHTS, buffers)?;
                let js: Vec<[u16; 4]> = reader
                    .read_joints(set)
                    .ok_or_else(|| Error::new(format!("cannot read JOINTS_{set}")))?
                    .into_u16()
                    .collect();
                let ws: Vec<[f32; 4]> = reader
                    .read_weights(set)
                    .ok_or_else(|| Error::new(format!("cannot read WEIGHTS_{set}")))?
                    .into_f32()
                    .collect();
                if js.len() != n || ws.len() != n {
                    return Err(Error::new(format!(
                        "JOINTS_{set}/WEIGHTS_{set} have {}/{} entries for {n} vertices",
                        js.len(),
                        ws.len()
                    )));
                }
                for (v, (jv, wv)) in js.iter().zip(&ws).enumerate() {
                    for k in 0..4 {
                        let w = wv[k];
                        if !w.is_finite() || w < 0.0 {
                            return Err(Error::new(format!(
                                "vertex {v} has weight {w} in WEIGHTS_{set}: weights must be finite and >= 0"
                            )));
                        }
                        if w > 0.0 {
                            if jv[k] as usize >= joints.len() {
                                return Err(Error::new(format!(
                                    "vertex {v} uses joint {} in JOINTS_{set}, but skin {} has {} joints",
                                    jv[k],
                                    skin.index(),
                                    joints.len()
                                )));
                            }
                            lists[v].push((jv[k], w));
                        }
                    }
                }
                set += 1;
            }
            if set == 0 {
                return Err(Error::new(format!(
                    "node '{node_name}' has a skin but the primitive has no JOINTS_0/WEIGHTS_0"
                )));
            }
            // glTF-Validator's tolerance for float weights is 2e-7 per non-zero weight; we warn past 1e-4.
            let (influences, off) = Influences::from_lists(&lists, 1e-4);
            if off > 0 {
                warnings.push(format!(
                    "node '{node_name}' primitive {}: {off} of {n} vertices had weights not summing to 1; renormalised",
                    prim.index()
                ));
                tracing::warn!(
                    "node '{node_name}' primitive {}: {off} of {n} vertices had weights not summing to 1; renormalised",
                    prim.index()
                );
            }
            (joints, inverse_bind, influences)
        }
    };
    let mesh = SkinnedMesh {
        name: node_name.to_string(),
        primitive: prim.index(),
        positions,
        normals,
        indices,
        influences,
        joints,
        inverse_bind,
        morph_targets: targets_out,
        default_morph_weights,
        base_color,
        // Set by `gltf_material::attach_material`.
        material: None,
        texcoords: [None, None],
        // glTF has no skinning method: the job's.
        skinning: None,
    };
    mesh.validate()?;
    Ok(mesh)
}
