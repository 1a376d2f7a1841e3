//! `Mesh` prims as skinned meshes: geometry, primvars, and their `SkelBindingAPI` influences.
//!
//! **Vertex order.** When every primvar the importer uses (`normals`, `primvars:normals`,
//! `primvars:st`) is `constant`, `uniform`-free, `vertex` or `varying`, the mesh's vertices
//! are its `points` in order, one to one. When one of them is `faceVarying`, each face
//! corner becomes a vertex and equal corners (same point, same normal and texture
//! coordinate) are merged, in the order corners first appear in `faceVertexIndices`.
//! Polygons are triangulated as fans from their first corner; `orientation = "leftHanded"`
//! reverses the winding, so front faces are counter-clockwise as in glTF.
//!
//! **Skinning** (UsdSkel, "Skinning"): a point `p` of the mesh is taken to skeleton space by
//! `primvars:skel:geomBindTransform`, and skinned by `sum_i w_i * joint_i * inverse(bind_i)`
//! there. The mesh's own transform is ignored, as UsdSkel ignores it. Here the bind space of
//! the kinetrace mesh is kinetrace world space at bind time: positions are stored as
//! `W * geomBind * p` and each joint's inverse bind matrix as `inverse(W * bind_i)`, with `W`
//! the Skeleton's world transform (conversion included), which gives UsdSkel's result
//! exactly. `jointIndices` index the mesh's `skel:joints` when it has one (mapped to the
//! Skeleton's joints by path), else the Skeleton's joints. `constant` interpolation gives
//! every point the same influences. A mesh without a binding moves rigidly with joint 0.

use std::collections::HashMap;

use glam::{DAffine3, DMat4, Vec2, Vec3};
use openusd::schemas::skel;
use openusd::sdf::Value;
use openusd::usd::{Attribute, Stage};

use super::blend_shape::BindSpace;
use super::skeleton::{UsdSkeleton, affine};
use super::values::{attr_metadata, floats, ints, matrix, number, token, tokens, usd_err, vec2s, vec3s};
use crate::error::{Error, Result};
use crate::mesh::{Influences, SkinnedMesh};
use crate::skinning::Skinning;

/// The most points, face-vertex indices or influences per point one mesh may have.
const MAX_ELEMENTS: usize = 1 << 26;
/// How far a point's joint weights may sum from one; within it they are renormalised.
const WEIGHT_SUM_TOLERANCE: f32 = 1e-3;
/// The most influences a point may have (`elementSize`).
const MAX_ELEMENT_SIZE: usize = 64;

/// A mesh as read, before materials are attached.
pub(crate) struct UsdMesh {
    /// The kinetrace mesh.
    pub(crate) mesh: SkinnedMesh,
    /// The blend shape names (`skel:blendShapes`), in morph target order.
    pub(crate) blend_shapes: Vec<String>,
}

/// What a mesh is read against.
pub(crate) struct MeshContext<'a> {
    /// The skeleton the stage's meshes bind to, if any.
    pub(crate) skeleton: Option<&'a UsdSkeleton>,
    /// The Skeleton prim's path.
    pub(crate) skeleton_path: Option<&'a str>,
    /// Kinetrace world of joint 0 (the Skeleton, conversion included).
    pub(crate) root_world: DMat4,
    /// Stage space to kinetrace space.
    pub(crate) to_kinetrace: DMat4,
}

/// A primvar's values per point or per corner.
#[derive(Clone, Copy, PartialEq)]
enum Interp {
    Constant,
    Uniform,
    Vertex,
    FaceVarying,
}

fn interpolation(attr: &Attribute, default: Interp) -> Result<Interp> {
    Ok(match attr_metadata(attr, "interpolation")? {
        None => default,
        Some(v) => match v.as_str() {
            Some("constant") => Interp::Constant,
            Some("uniform") => Interp::Uniform,
            Some("vertex" | "varying") => Interp::Vertex,
            Some("faceVarying") => Interp::FaceVarying,
            other => {
                return Err(Error::new(format!("{} has interpolation {other:?}", attr.path().as_str())));
            }
        },
    })
}

/// A primvar resolved to one value per point or per corner.
struct Primvar<T> {
    values: Vec<T>,
    interp: Interp,
}

impl<T: Copy> Primvar<T> {
    /// The value at `corner` of `face` (whose `point` is given).
    fn at(&self, face: usize, corner: usize, point: usize) -> T {
        match self.interp {
            Interp::Constant => self.values[0],
            Interp::Uniform => self.values[face],
            Interp::Vertex => self.values[point],
            Interp::FaceVarying => self.values[corner],
        }
    }
}

/// Reads a primvar's values, flattening `:indices`, and checks their count.
fn primvar<T: Copy>(
    stage: &Stage,
    attr: &Attribute,
    values: Option<Vec<T>>,
    default: Interp,
    counts: (usize, usize, usize),
) -> Result<Option<Primvar<T>>> {
    let Some(mut values) = values else { return Ok(None) };
    let name = attr.path().as_str().to_string();
    let interp = interpolation(attr, default)?;
    let indices_attr = stage.attribute(format!("{name}:indices").as_str());
    if let Some(idx) = ints(&indices_attr)? {
        values = idx
            .iter()
            .map(|&i| {
                values.get(i as usize).copied().ok_or_else(|| {
                    Error::new(format!("{name}:indices refers to value {i}, but {name} has {}", values.len()))
                })
            })
            .collect::<Result<_>>()?;
    }
    let (points, faces, corners) = counts;
    let need = match interp {
        Interp::Constant => 1,
        Interp::Uniform => faces,
        Interp::Vertex => points,
        Interp::FaceVarying => corners,
    };
    if values.len() < need {
        return Err(Error::new(format!("{name} has {} values, but its interpolation needs {need}", values.len())));
    }
    Ok(Some(Primvar { values, interp }))
}

/// Reads the Mesh at `path` (see the module docs).
pub(crate) fn read_mesh(stage: &Stage, path: &str, ctx: &MeshContext, warnings: &mut Vec<String>) -> Result<UsdMesh> {
    let at = |m: String| Error::new(format!("Mesh {path}: {m}"));
    let prim = stage.prim(path);
    let attr = |name: &str| prim.attribute(name);
    let points = vec3s(&attr("points"), None)?.ok_or_else(|| at("has no points".into()))?;
    let counts = ints(&attr("faceVertexCounts"))?.unwrap_or_default();
    let indices = ints(&attr("faceVertexIndices"))?.unwrap_or_default();
    if points.len() > MAX_ELEMENTS || indices.len() > MAX_ELEMENTS {
        return Err(at(format!(
            "has {} points and {} face-vertex indices, more than {MAX_ELEMENTS}",
            points.len(),
            indices.len()
        )));
    }
    let mut total = 0usize;
    for (f, &c) in counts.iter().enumerate() {
        if c < 0 {
            return Err(at(format!("face {f} has {c} vertices")));
        }
        total = total.saturating_add(c as usize);
    }
    if total != indices.len() {
        return Err(at(format!(
            "faceVertexCounts add up to {total}, but there are {} faceVertexIndices",
            indices.len()
        )));
    }
    if let Some((i, &v)) = indices.iter().enumerate().find(|(_, v)| **v < 0 || **v as usize >= points.len()) {
        return Err(at(format!("faceVertexIndices[{i}] is {v}, but the mesh has {} points", points.len())));
    }
    let left_handed = token(&attr("orientation"))?.as_deref() == Some("leftHanded");
    let shape = (points.len(), counts.len(), indices.len());
    let normals_attr = if prim.attribute("primvars:normals").get::<Value>().ok().flatten().is_some() {
        attr("primvars:normals")
    } else {
        attr("normals")
    };
    let normals =
        primvar(stage, &normals_attr, vec3s(&normals_attr, None)?, Interp::Vertex, shape).map_err(|e| at(e.message))?;
    let st_attr = attr("primvars:st");
    let st = primvar(stage, &st_attr, vec2s(&st_attr)?, Interp::Vertex, shape).map_err(|e| at(e.message))?;
    let per_corner = normals.as_ref().is_some_and(|n| matches!(n.interp, Interp::FaceVarying | Interp::Uniform))
        || st.as_ref().is_some_and(|s| matches!(s.interp, Interp::FaceVarying | Interp::Uniform));

    // Vertices: points one to one, or distinct corners.
    let mut vertex_point: Vec<usize> = Vec::new();
    let mut vertex_normal: Vec<Vec3> = Vec::new();
    let mut vertex_st: Vec<Vec2> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut corner_vertex: Vec<u32> = Vec::with_capacity(indices.len());
    if per_corner {
        let mut seen: HashMap<(usize, [u32; 3], [u32; 2]), u32> = HashMap::new();
        let mut corner = 0usize;
        for (f, &c) in counts.iter().enumerate() {
            for _ in 0..c {
                let p = indices[corner] as usize;
                let n = normals.as_ref().map_or(Vec3::ZERO, |n| n.at(f, corner, p));
                let t = st.as_ref().map_or(Vec2::ZERO, |s| s.at(f, corner, p));
                let key = (p, n.to_array().map(f32::to_bits), t.to_array().map(f32::to_bits));
                let v = *seen.entry(key).or_insert_with(|| {
                    vertex_point.push(p);
                    vertex_normal.push(n);
                    vertex_st.push(t);
                    (vertex_point.len() - 1) as u32
                });
                corner_vertex.push(v);
                corner += 1;
            }
        }
    } else {
        vertex_point = (0..points.len()).collect();
        if let Some(n) = &normals {
            vertex_normal = (0..points.len()).map(|p| n.at(0, 0, p)).collect();
        }
        if let Some(s) = &st {
            vertex_st = (0..points.len()).map(|p| s.at(0, 0, p)).collect();
        }
        corner_vertex = indices.iter().map(|&i| i as u32).collect();
    }
    let mut corner = 0usize;
    for &c in &counts {
        let c = c as usize;
        for k in 1..c.saturating_sub(1) {
            let (a, b, d) = (corner_vertex[corner], corner_vertex[corner + k], corner_vertex[corner + k + 1]);
            triangles.push(if left_handed { [a, d, b] } else { [a, b, d] });
        }
        corner += c;
    }
    if counts.iter().any(|&c| c < 3) {
        warnings.push(format!("Mesh {path}: faces with fewer than 3 vertices are skipped"));
    }

    // Binding.
    let binding = skel::SkelBindingAPI::get(stage, path).map_err(|e| usd_err(&format!("Mesh {path}"), e))?;
    let bound_skeleton = match &binding {
        Some(b) => b.inherited_skeleton().map_err(|e| usd_err(&format!("Mesh {path}: skel:skeleton"), e))?,
        None => None,
    };
    let skinned = match (&binding, bound_skeleton, ctx.skeleton, ctx.skeleton_path) {
        (Some(b), Some(target), Some(skel), Some(skel_path)) => {
            if target.as_str() != skel_path {
                warnings.push(format!(
                    "Mesh {path} is bound to Skeleton {} but the rig uses {skel_path}; it is read as rigid",
                    target.as_str()
                ));
                None
            } else {
                let ji = ints(&b.joint_indices_attr())?;
                let jw = floats(&b.joint_weights_attr(), None)?;
                match (ji, jw) {
                    (Some(ji), Some(jw)) => Some((b, skel, ji, jw)),
                    _ => None,
                }
            }
        }
        _ => None,
    };
    let (joints, inverse_bind, lists, to_bind) = match skinned {
        Some((b, skel, ji, jw)) => {
            let element =
                number(&attr_metadata(&b.joint_indices_attr(), "elementSize")?.unwrap_or(Value::Int(1))).unwrap_or(1.0);
            if !(1.0..=MAX_ELEMENT_SIZE as f64).contains(&element) || element.fract() != 0.0 {
                return Err(at(format!(
                    "primvars:skel:jointIndices has elementSize {element}, not 1 to {MAX_ELEMENT_SIZE}"
                )));
            }
            let k = element as usize;
            let interp = interpolation(&b.joint_indices_attr(), Interp::Vertex)?;
            let need = match interp {
                Interp::Constant => k,
                Interp::Vertex => points.len() * k,
                _ => return Err(at("primvars:skel:jointIndices must be constant or vertex interpolated".into())),
            };
            if ji.len() != need || jw.len() != need {
                return Err(at(format!(
                    "has {} joint indices and {} joint weights; {need} expected ({} points, elementSize {k})",
                    ji.len(),
                    jw.len(),
                    points.len()
                )));
            }
            // Slots: the mesh's skel:joints, or the skeleton's joints.
            let subset = tokens(&b.joints_attr())?;
            let slot_joint: Vec<usize> = match &subset {
                Some(names) => names
                    .iter()
                    .map(|n| {
                        skel.index
                            .get(n)
                            .copied()
                            .ok_or_else(|| at(format!("skel:joints names '{n}', which is not a joint of the Skeleton")))
                    })
                    .collect::<Result<_>>()?,
                None => (0..skel.paths.len()).collect(),
            };
            if slot_joint.len() > u16::MAX as usize {
                return Err(at(format!("binds {} joints, more than {}", slot_joint.len(), u16::MAX)));
            }
            let geom_bind = matrix(&b.geom_bind_transform_attr())?.unwrap_or(DMat4::IDENTITY);
            let to_bind = ctx.root_world * geom_bind;
            let inverse_bind = slot_joint
                .iter()
                .map(|&j| {
                    let m = skel.bind_world[j];
                    if m.determinant().abs() < 1e-300 || !m.is_finite() {
                        return Err(at(format!("the bind transform of joint '{}' is not invertible", skel.paths[j])));
                    }
                    affine(&m.inverse(), &format!("Mesh {path}: inverse bind of '{}'", skel.paths[j]))
                })
                .collect::<Result<Vec<DAffine3>>>()?;
            let mut lists: Vec<Vec<(u16, f32)>> = Vec::with_capacity(points.len());
            for p in 0..points.len() {
                let base = if interp == Interp::Constant { 0 } else { p * k };
                let mut list = Vec::with_capacity(k);
                let mut sum = 0.0f32;
                for e in base..base + k {
                    let (j, w) = (ji[e], jw[e]);
                    if !w.is_finite() || w < 0.0 {
                        return Err(at(format!(
                            "point {p} has joint weight {w}; weights must be finite and not negative"
                        )));
                    }
                    if w == 0.0 {
                        continue;
                    }
                    if j < 0 || j as usize >= slot_joint.len() {
                        return Err(at(format!(
                            "point {p} uses joint index {j}, but the mesh binds {} joints",
                            slot_joint.len()
                        )));
                    }
                    sum += w;
                    list.push((j as u16, w));
                }
                // UsdSkel skins with the weights as written, so a point whose weights do not sum
                // to one is drawn shrunk towards (or pushed away from) the skeleton's origin by
                // usdview; that is a broken asset, not a rounding error.
                if (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
                    return Err(at(format!(
                        "the joint weights of point {p} sum to {sum}, not 1 (UsdSkel needs normalised weights)"
                    )));
                }
                lists.push(list);
            }
            let joints = slot_joint.iter().map(|&j| j + 1).collect::<Vec<_>>();
            (joints, inverse_bind, lists, to_bind)
        }
        None => {
            // Rigid: the mesh's own world transform, bound to joint 0 at its rest.
            let l2w = super::xform::local_to_world(stage, path, None)?;
            let to_bind = ctx.to_kinetrace * l2w;
            let inv_root = affine(&ctx.root_world.inverse(), "the inverse of the Skeleton's transform")?;
            (vec![0], vec![inv_root], vec![vec![(0u16, 1.0f32)]; points.len()], to_bind)
        }
    };
    let normal_m = glam::DMat3::from_mat4(to_bind).inverse().transpose();
    let vpos: Vec<Vec3> =
        vertex_point.iter().map(|&p| to_bind.transform_point3(points[p].as_dvec3()).as_vec3()).collect();
    let vnorm = (!vertex_normal.is_empty())
        .then(|| vertex_normal.iter().map(|n| (normal_m * n.as_dvec3()).normalize_or_zero().as_vec3()).collect());
    let vlists: Vec<Vec<(u16, f32)>> = vertex_point.iter().map(|&p| lists[p].clone()).collect();
    // Sums are within WEIGHT_SUM_TOLERANCE of one (checked above); rounding is renormalised.
    let (influences, _) = Influences::from_lists(&vlists, WEIGHT_SUM_TOLERANCE);

    // Blend shapes.
    let mut morph_targets = Vec::new();
    let mut blend_names = Vec::new();
    if let Some(b) = &binding {
        let names = tokens(&b.blend_shapes_attr())?.unwrap_or_default();
        let targets =
            b.blend_shape_targets().map_err(|e| usd_err(&format!("Mesh {path}: skel:blendShapeTargets"), e))?;
        if names.len() != targets.len() {
            return Err(at(format!(
                "has {} skel:blendShapes but {} skel:blendShapeTargets",
                names.len(),
                targets.len()
            )));
        }
        let linear = glam::DMat3::from_mat4(to_bind);
        for (name, target) in names.iter().zip(&targets) {
            let shape = stage.prim(target.clone());
            let space = BindSpace { points: points.len(), vertex_point: &vertex_point, linear, normal_m };
            morph_targets.push(
                super::blend_shape::read_blend_shape(&shape, target.as_str(), &space, warnings)
                    .map_err(|e| at(e.message))?,
            );
            blend_names.push(name.clone());
        }
    }
    // UsdSkel's skinning method (`classicLinear`, the fallback, or `dualQuaternion`).
    let skinning = match token(&attr("primvars:skel:skinningMethod"))?.as_deref() {
        Some("dualQuaternion") => Some(Skinning::Dqs),
        Some("classicLinear") | None => None,
        Some(other) => {
            warnings.push(format!(
                "Mesh {path}: primvars:skel:skinningMethod '{other}' is not a UsdSkel method; skinned as the job says"
            ));
            None
        }
    };
    let name = path.rsplit('/').next().unwrap_or(path).to_string();
    let mesh = SkinnedMesh {
        name,
        primitive: 0,
        positions: vpos,
        normals: vnorm,
        indices: triangles,
        influences,
        joints,
        inverse_bind,
        default_morph_weights: vec![0.0; morph_targets.len()],
        morph_targets,
        base_color: [0.8, 0.8, 0.8],
        material: None,
        texcoords: [
            (!vertex_st.is_empty()).then(|| vertex_st.iter().map(|t| Vec2::new(t.x, 1.0 - t.y)).collect()),
            None,
        ],
        skinning,
    };
    mesh.validate().map_err(|e| at(e.message))?;
    Ok(UsdMesh { mesh, blend_shapes: blend_names })
}
