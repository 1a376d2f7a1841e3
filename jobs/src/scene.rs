//! From an evaluated rig to the renderer's scene: meshes, materials, camera, lights, ground.

use anim::Rig;
use glam::Vec3;
use raytracer::{Environment, FaceChannel, GroundPlane, Light, Material, Scene, TriangleMesh};

use crate::checks::FaceMasks;
use crate::error::{ErrorKind, FieldPath, InputError, Problem};
use crate::evaluate::Evaluator;
use crate::spec::{EnvironmentSpec, MaterialSpec, RenderSpec};

/// The job's lights; a default sun from the upper front left when none are given, unless
/// an environment map lights the scene (then the map is the only light).
pub(crate) fn plan_lights(spec: &RenderSpec) -> Vec<Light> {
    if spec.lights.is_empty() && matches!(spec.environment, EnvironmentSpec::Constant(_)) {
        return vec![Light::Sun {
            direction: Vec3::new(0.45, -1.0, -0.55).normalize(),
            irradiance: Vec3::splat(2.6),
            angular_diameter_deg: 2.0,
        }];
    }
    spec.lights.iter().map(Light::from).collect()
}

/// The job's environment, with a map read from its EXR file (relative paths against
/// `base`). Called once per job at load time; each frame's scene gets a cheap clone (the
/// texels are shared). Errors name the field and the file:
/// `render.environment.path: cannot read 'sky.exr': ...`.
pub(crate) fn load_environment(spec: &EnvironmentSpec, base: &std::path::Path) -> Result<Environment, Problem> {
    match spec {
        EnvironmentSpec::Constant(c) => Ok(Environment::Constant(Vec3::from(*c))),
        EnvironmentSpec::Map(m) => {
            let file = crate::inputs::resolve(base, &m.path);
            let cannot = |why: &str| {
                Problem::field("render.environment.path", format!("cannot read '{}': {why}", file.display()))
            };
            if !file.is_file() {
                return Err(cannot("no such file").kind(ErrorKind::NotFound));
            }
            let mut map = raytracer::EnvironmentMap::load_exr(&file).map_err(|e| {
                let why = match &e {
                    raytracer::RenderError::InvalidEnvironmentMap { reason, .. } => reason.clone(),
                    other => other.to_string(),
                };
                cannot(&why).with_source(e)
            })?;
            map.intensity = m.intensity;
            map.rotation_deg = m.rotation_deg;
            Ok(Environment::Map(map))
        }
    }
}

/// The checks' per-face masks of one mesh as renderer channels (`check.intersection`: 1 on
/// flagged faces; `check.volume`: the signed local volume change of the face's region).
fn face_channels(masks: Option<&FaceMasks>, faces: usize) -> Vec<FaceChannel> {
    let Some(m) = masks else { return Vec::new() };
    [("check.intersection", &m.intersection), ("check.volume", &m.volume)]
        .into_iter()
        .filter(|(_, v)| v.len() == faces)
        .map(|(name, v)| FaceChannel { name: name.into(), values: v.clone() })
        .collect()
}

/// Per vertex, the skeleton joint of its heaviest skin influence (`u32::MAX` for a vertex
/// without influences), for the film's `id.joint` AOV.
pub(crate) fn vertex_joints(mesh: &anim::SkinnedMesh) -> Vec<u32> {
    (0..mesh.positions.len())
        .map(|v| mesh.dominant_slot(v).and_then(|s| mesh.joints.get(s)).map_or(u32::MAX, |&j| j as u32))
        .collect()
}

/// The rig's glTF textures as renderer textures, indexed like
/// [`anim::material::MaterialLibrary::textures`]; the texels were decoded once when the
/// rig was loaded and are shared (`Arc`), not copied.
/// `None` for a texture the renderer refuses (it cannot happen for images the loader decoded).
pub(crate) fn rig_textures(rig: &Rig) -> Vec<Option<raytracer::Texture>> {
    use anim::material::{MagFilter, WrapMode as W};
    use raytracer::{TextureFilter, WrapMode};
    let wrap = |w: W| match w {
        W::Repeat => WrapMode::Repeat,
        W::ClampToEdge => WrapMode::ClampToEdge,
        W::MirroredRepeat => WrapMode::MirroredRepeat,
    };
    let lib = &rig.materials;
    lib.textures
        .iter()
        .map(|t| {
            let img = lib.images.get(t.image)?;
            let filter = match t.sampler.mag_filter {
                MagFilter::Nearest => TextureFilter::Nearest,
                MagFilter::Linear => TextureFilter::Linear,
            };
            let (ws, wt) = (wrap(t.sampler.wrap_s), wrap(t.sampler.wrap_t));
            raytracer::Texture::new(img.width, img.height, img.rgba.clone(), ws, wt, filter)
                .map_err(|e| tracing::warn!("texture of image '{}' not used: {e}", img.name))
                .ok()
        })
        .collect()
}

/// A 1x1 black texture.
fn black_texture() -> raytracer::Texture {
    let (w, f) = (raytracer::WrapMode::Repeat, raytracer::TextureFilter::Linear);
    raytracer::Texture::new(1, 1, std::sync::Arc::from(vec![0u8; 4]), w, w, f).expect("1x1 RGBA8 is a valid texture")
}

/// A glTF material as the renderer's [`Material::Pbr`]: factors as they are (the loader
/// checked their ranges), emission = `emissiveFactor * emissiveStrength`, texture indices
/// as in [`rig_textures`] (a texture the renderer refused is dropped).
pub(crate) fn rig_material(m: &anim::material::MeshMaterial, textures: &[Option<raytracer::Texture>]) -> Material {
    let tex = |t: Option<anim::material::TextureRef>| {
        let t = t?;
        textures.get(t.texture)?.as_ref()?;
        let texture = u32::try_from(t.texture).ok()?;
        Some(raytracer::TextureRef { texture, texcoord: u8::try_from(t.tex_coord).ok()? })
    };
    let [r, g, b, _alpha] = m.base_color_factor;
    Material::Pbr(raytracer::PbrMaterial {
        base_color: Vec3::new(r, g, b),
        base_color_texture: tex(m.base_color_texture),
        metallic: m.metallic_factor,
        roughness: m.roughness_factor,
        metallic_roughness_texture: tex(m.metallic_roughness_texture),
        normal_texture: tex(m.normal_texture),
        normal_scale: m.normal_scale,
        emission: Vec3::from(m.emissive_factor) * m.emissive_strength,
        emissive_texture: tex(m.emissive_texture),
        double_sided: m.double_sided,
    })
}

/// The material of mesh `name`: the last override that applies to it, else `own`.
pub(crate) fn material_for(name: &str, own: Material, overrides: &[MaterialSpec]) -> Material {
    let applies = |o: &&MaterialSpec| o.mesh().is_none_or(|n| n == name);
    match overrides.iter().rev().find(applies) {
        None => own,
        Some(o) => Material::from(o),
    }
}

/// Checks that every material override naming a mesh names one of the rig's meshes; every
/// override that does not is a problem.
pub(crate) fn check_material_overrides(rig: &Rig, spec: &RenderSpec) -> Result<(), InputError> {
    let mut names: Vec<&str> = rig.meshes.iter().map(|m| m.name.as_str()).collect();
    names.dedup();
    let problems = spec
        .materials
        .iter()
        .enumerate()
        .filter_map(|(i, o)| o.mesh().filter(|name| !names.contains(name)).map(|name| (i, name)))
        .map(|(i, name)| {
            let field = FieldPath::root().key("render").key("materials").index(i).key("mesh");
            Problem::not_found(field, format!("the rig has no mesh '{name}' (it has {names:?})"))
        })
        .collect();
    InputError::new(problems).map_or(Ok(()), Err)
}

/// The parts of every frame's scene that depend only on the rig and the job's render
/// settings, derived once per job: the textures (their texels shared with the rig), each
/// mesh's material after the overrides, and each vertex's dominant joint (the `id.joint`
/// AOV). Cloning a texture for a frame shares its texels and its cached mean.
#[derive(Debug, Clone, Default)]
pub(crate) struct SceneAssets {
    /// The rig's textures, indexed as its materials refer to them.
    pub textures: Vec<raytracer::Texture>,
    /// Per rig mesh.
    pub materials: Vec<Material>,
    /// Per rig mesh, per vertex.
    pub vertex_joints: Vec<Vec<u32>>,
}

impl SceneAssets {
    /// Derives the assets of `rig` under the render settings `spec` (material overrides).
    pub(crate) fn new(rig: &Rig, spec: &RenderSpec) -> Self {
        let textures = rig_textures(rig);
        let materials = rig
            .meshes
            .iter()
            .map(|m| {
                // The glTF material with its textures; meshes without one (JSON rigs, BVH
                // capsules) are diffuse in their base colour. An override replaces either.
                let own = match m.material.and_then(|k| rig.materials.materials.get(k)) {
                    Some(gm) => rig_material(gm, &textures),
                    None => Material::Diffuse { albedo: Vec3::from(m.base_color).clamp(Vec3::ZERO, Vec3::ONE) },
                };
                material_for(&m.name, own, &spec.materials)
            })
            .collect();
        SceneAssets {
            // Unusable textures (none in practice) become 1x1 black ones so indices stay
            // valid; `rig_material` already dropped every reference to them.
            textures: textures.into_iter().map(|t| t.unwrap_or_else(black_texture)).collect(),
            materials,
            vertex_joints: rig.meshes.iter().map(vertex_joints).collect(),
        }
    }
}

/// The scene of the evaluator's current frame. Each rig mesh is one scene mesh with its own
/// material, so mesh ids in the AOVs match the rig's mesh order. `assets` must have been
/// made from the same rig and `spec`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn build_scene(
    rig: &Rig,
    assets: &SceneAssets,
    eval: &Evaluator,
    spec: &RenderSpec,
    ground_height: Option<f32>,
    lights: &[Light],
    environment: &Environment,
    masks: &[FaceMasks],
) -> Scene {
    let mut meshes = Vec::with_capacity(rig.meshes.len());
    for (i, m) in rig.meshes.iter().enumerate() {
        let sk = &eval.skinned[i];
        meshes.push(TriangleMesh {
            name: format!("{}#{}", m.name, m.primitive),
            positions: sk.positions.clone(),
            normals: (!sk.normals.is_empty()).then(|| sk.normals.clone()),
            indices: m.indices.clone(),
            material: i as u32,
            face_channels: face_channels(masks.get(i), m.indices.len()),
            vertex_joints: assets.vertex_joints.get(i).cloned(),
            // Texture coordinates do not change with skinning.
            uvs: m.texcoords[0].clone(),
            uvs1: m.texcoords[1].clone(),
            ..Default::default()
        });
    }
    let ground = match (&spec.ground, ground_height) {
        (Some(g), Some(h)) => Some(GroundPlane { height: g.height.unwrap_or(h), albedo: Vec3::from(g.albedo) }),
        (Some(g), None) => g.height.map(|h| GroundPlane { height: h, albedo: Vec3::from(g.albedo) }),
        (None, _) => None,
    };
    Scene {
        meshes,
        materials: assets.materials.clone(),
        textures: assets.textures.clone(),
        lights: lights.to_vec(),
        ground,
        environment: environment.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::LightSpec;

    #[test]
    fn material_overrides_apply_in_order_by_name() {
        let own = Material::Diffuse { albedo: Vec3::splat(0.3) };
        assert_eq!(material_for("a", own, &[]), own);
        let all = MaterialSpec::Diffuse { mesh: None, albedo: [0.9, 0.1, 0.1] };
        let b_only = MaterialSpec::MetallicRoughness {
            mesh: Some("b".into()),
            base_color: [1.0; 3],
            metallic: 1.0,
            roughness: 0.2,
        };
        let list = [all, b_only];
        assert_eq!(material_for("a", own, &list), Material::Diffuse { albedo: Vec3::new(0.9, 0.1, 0.1) });
        assert_eq!(
            material_for("b", own, &list),
            Material::MetallicRoughness { base_color: Vec3::ONE, metallic: 1.0, roughness: 0.2 }
        );
    }

    #[test]
    fn the_default_sun_is_added_only_without_lights_or_a_map() {
        let mut spec = RenderSpec::default();
        assert!(matches!(plan_lights(&spec)[..], [Light::Sun { .. }]));
        spec.environment = EnvironmentSpec::Map(crate::spec::EnvironmentMapSpec {
            kind: Default::default(),
            path: "sky.exr".into(),
            intensity: 1.0,
            rotation_deg: 0.0,
        });
        assert!(plan_lights(&spec).is_empty());
        spec.lights = vec![LightSpec::Sphere { center: [0.0, 2.0, 0.0], radius: 0.5, radiance: [1.0; 3] }];
        let lights = plan_lights(&spec);
        assert_eq!(lights, [Light::Sphere { center: Vec3::new(0.0, 2.0, 0.0), radius: 0.5, radiance: Vec3::ONE }]);
    }

    #[test]
    fn gltf_materials_map_to_pbr_with_their_textures() {
        use anim::material::{MeshMaterial, TextureRef};
        let t = |texture, tex_coord| Some(TextureRef { texture, tex_coord });
        let m = MeshMaterial {
            base_color_factor: [0.5, 0.25, 1.0, 0.3],
            base_color_texture: t(0, 0),
            metallic_factor: 0.1,
            roughness_factor: 0.7,
            normal_texture: t(1, 1),
            normal_scale: 0.5,
            emissive_factor: [1.0, 0.5, 0.0],
            emissive_strength: 4.0,
            emissive_texture: t(2, 0),
            double_sided: true,
            ..Default::default()
        };
        // Texture 1 is usable, 0 exists only as a refused one, 2 does not exist: dropped.
        let textures = vec![None, Some(black_texture())];
        let Material::Pbr(p) = rig_material(&m, &textures) else { panic!("not pbr") };
        assert_eq!(p.base_color, Vec3::new(0.5, 0.25, 1.0));
        assert_eq!((p.metallic, p.roughness, p.normal_scale), (0.1, 0.7, 0.5));
        assert_eq!(p.emission, Vec3::new(4.0, 2.0, 0.0));
        assert!(p.double_sided);
        assert_eq!(p.base_color_texture, None);
        assert_eq!(p.normal_texture, Some(raytracer::TextureRef { texture: 1, texcoord: 1 }));
        assert_eq!(p.emissive_texture, None);
        // Overrides still replace the whole material.
        let over = [MaterialSpec::Diffuse { mesh: None, albedo: [0.1, 0.2, 0.3] }];
        assert_eq!(material_for("a", Material::Pbr(p), &over), Material::Diffuse { albedo: Vec3::new(0.1, 0.2, 0.3) });
    }
}
