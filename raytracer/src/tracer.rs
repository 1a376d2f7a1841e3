//! Ray queries against the whole scene: the triangle BVH, the analytic ground plane and the
//! rect and sphere lights (which are opaque, one-sided emitters: black from behind or inside,
//! and they block shadow rays toward other lights).

use glam::{Vec3, Vec3A};
use obvhs::ray::Ray;

use crate::{
    GroundPlane, Material, RenderError, Scene, SceneAccel,
    accel::{
        TriangleHit,
        frustum::{Frustum, PixelLeaves},
        packet::{LANES, RayPacket},
    },
    emitters::Emitters,
    envmap::EnvironmentLight,
    geometry::{make_ray, offset_ray_origin},
    light::PreparedLight,
    material::{check_texcoords, perturb_normal, resolve, validate_materials},
    simd::Simd,
    texture::Texture,
};

/// A validated scene ready for ray queries.
pub(crate) struct SceneTracer<'a> {
    accel: &'a SceneAccel,
    materials: &'a [Material],
    textures: &'a [Texture],
    ground: Option<GroundPlane>,
    pub(crate) lights: Vec<PreparedLight>,
    /// Emissive mesh triangles, sampled as lights.
    pub(crate) emitters: Emitters<'a>,
    /// What escaped rays see; a map is also sampled by next-event estimation.
    pub(crate) environment: EnvironmentLight<'a>,
}

/// What a ray hit first.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Hit {
    /// A reflecting surface (mesh triangle or ground).
    Surface(Surface),
    /// Rect light `index`; `front` when the emitting side was hit.
    Light { t: f32, index: usize, front: bool },
}

/// What a ray hits first before shading (the intersect stage's result, small enough to keep
/// for a packet of rays): the closest ground or light hit and, when one is closer, the mesh
/// triangle.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct FirstHit {
    analytic: Analytic,
    mesh: Option<TriangleHit>,
}

/// The closest analytic primitive a ray hits.
#[derive(Debug, Clone, Copy, Default)]
enum Analytic {
    #[default]
    None,
    /// The ground plane at distance `t`.
    Ground(f32),
    /// A light, as in [`Hit::Light`].
    Light { t: f32, index: usize, front: bool },
}

/// A reflecting surface point, normals already turned toward the incoming ray.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Surface {
    pub(crate) t: f32,
    pub(crate) p: Vec3,
    /// Unit geometric normal on the incoming side.
    pub(crate) ng: Vec3,
    /// Unit shading normal on the incoming side (equal to `ng` without vertex normals).
    pub(crate) ns: Vec3,
    /// The material at this point, textures read (never `Material::Pbr`).
    pub(crate) material: Material,
    /// Radiance the point emits toward the ray's origin (zero from the back of a one-sided
    /// emitter).
    pub(crate) emission: Vec3,
    /// Mesh index; `None` for the ground.
    pub(crate) mesh: Option<u32>,
    /// BVH slot of the triangle; `None` for the ground.
    pub(crate) slot: Option<u32>,
    /// Skeleton joint of the hit (dominant vertex, see `SurfacePoint::joint`); `u32::MAX` for
    /// the ground and meshes without joint ids.
    pub(crate) joint: u32,
}

impl<'a> SceneTracer<'a> {
    /// Validates everything of `scene` that [`SceneAccel::build`] did not (materials, lights,
    /// ground, environment) and checks that `accel` fits it.
    pub(crate) fn new(scene: &'a Scene, accel: &'a SceneAccel) -> Result<Self, RenderError> {
        validate_materials(&scene.materials, &scene.textures)?;
        check_texcoords(scene)?;
        if let Some(m) = accel.max_material()
            && m as usize >= scene.materials.len()
        {
            return Err(RenderError::AccelMismatch {
                reason: format!("triangles use material {m} but the scene has {} materials", scene.materials.len()),
            });
        }
        let lights = crate::light::prepare_lights(&scene.lights)?;
        if let Some(g) = scene.ground {
            let ok = g.height.is_finite()
                && g.albedo.is_finite()
                && g.albedo.min_element() >= 0.0
                && g.albedo.max_element() <= 1.0;
            if !ok {
                return Err(RenderError::scene(format!(
                    "ground plane needs a finite height and an albedo in [0, 1], got {g:?}"
                )));
            }
        }
        let environment = EnvironmentLight::new(&scene.environment)?;
        let emitters = Emitters::new(accel, &scene.materials, &scene.textures);
        Ok(Self {
            accel,
            materials: &scene.materials,
            textures: &scene.textures,
            ground: scene.ground,
            lights,
            emitters,
            environment,
        })
    }

    /// The first thing `ray` hits, if any.
    pub(crate) fn closest(&self, ray: Ray) -> Option<Hit> {
        self.closest_among(ray, None)
    }

    /// Collects the mesh leaves that the camera rays inside `frustum` may hit (see
    /// `accel::frustum`); false when there are too many to be worth it.
    pub(crate) fn gather_pixel_leaves(&self, frustum: &Frustum, leaves: &mut PixelLeaves) -> bool {
        leaves.gather(self.accel, frustum)
    }

    /// [`Self::closest`], testing only the mesh leaves `leaves` (gathered for a frustum that
    /// holds `ray`) when given: the same hit either way.
    pub(crate) fn closest_among(&self, ray: Ray, leaves: Option<&PixelLeaves>) -> Option<Hit> {
        let (analytic, tmax) = self.closest_analytic(&ray);
        let mesh = match leaves {
            Some(l) => l.intersect(self.accel, Ray { tmax, ..ray }),
            None => self.accel.intersect(Ray { tmax, ..ray }),
        };
        self.resolve(&ray, FirstHit { analytic, mesh })
    }

    /// What `ray` hits first, not yet shaded: [`Self::resolve`] makes it the [`Hit`] that
    /// [`Self::closest`] returns.
    pub(crate) fn first_hit(&self, ray: &Ray) -> FirstHit {
        let (analytic, tmax) = self.closest_analytic(ray);
        FirstHit { analytic, mesh: self.accel.intersect(Ray { tmax, ..*ray }) }
    }

    /// [`Self::first_hit`] of each of `rays` (at most [`LANES`], all inside the frustum
    /// `leaves` was gathered for) into `out`: the analytic primitives ray by ray, then the
    /// mesh leaves for all rays at once (`accel::packet`), each ray with its own distance to
    /// beat. The same hits as one by one, bit for bit.
    pub(crate) fn first_hits_packet(
        &self,
        rays: &[Ray],
        leaves: &PixelLeaves,
        kernel: Simd,
        out: &mut [FirstHit; LANES],
    ) {
        let mut shortened = [Ray::new(Vec3A::ZERO, Vec3A::X, 0.0, 0.0); LANES];
        for (k, ray) in rays.iter().enumerate() {
            let (analytic, tmax) = self.closest_analytic(ray);
            out[k].analytic = analytic;
            shortened[k] = Ray { tmax, ..*ray };
        }
        let packet = RayPacket::new(&shortened[..rays.len()]);
        let mesh = leaves.intersect_packet(self.accel, &packet, kernel);
        for (o, m) in out.iter_mut().zip(mesh) {
            o.mesh = m;
        }
    }

    /// The hit `first` of `ray` with its surface shaded (the mesh triangle when there is one:
    /// it was searched only closer than the analytic hit).
    #[inline]
    pub(crate) fn resolve(&self, ray: &Ray, first: FirstHit) -> Option<Hit> {
        if let Some(h) = first.mesh {
            return Some(self.mesh_surface(ray, h));
        }
        match first.analytic {
            Analytic::None => None,
            Analytic::Ground(t) => Some(self.ground_surface(ray, t)),
            Analytic::Light { t, index, front } => Some(Hit::Light { t, index, front }),
        }
    }

    /// The closest of the ground and the lights along `ray`, and the distance a mesh hit must
    /// beat (`ray.tmax`, or that hit's). They go first so the BVH traversal starts with a
    /// short ray.
    #[inline]
    fn closest_analytic(&self, ray: &Ray) -> (Analytic, f32) {
        let mut best = Analytic::None;
        let mut tmax = ray.tmax;
        if let Some(t) = self.ground.and_then(|g| ground_t(g.height, ray, tmax)) {
            tmax = t;
            best = Analytic::Ground(t);
        }
        for (index, light) in self.lights.iter().enumerate() {
            let r = Ray { tmax, ..*ray };
            if let Some((t, front)) = light.intersect(&r) {
                tmax = t;
                best = Analytic::Light { t, index, front };
            }
        }
        (best, tmax)
    }

    /// The shaded surface of mesh hit `h` of `ray`: normals faced toward the ray, material
    /// and normal map resolved, emission on the emitting side.
    fn mesh_surface(&self, ray: &Ray, h: TriangleHit) -> Hit {
        let s = self.accel.surface(ray, h);
        let d = Vec3::from(ray.direction);
        // Two-sided: face the geometric normal toward the ray, then put the shading
        // normal on the same side (pbrt-v4 §3.9.4 `FaceForward`).
        let front = s.ng.dot(d) <= 0.0;
        let ng = if front { s.ng } else { -s.ng };
        // Slots always carry a material checked against `materials` in `new`.
        let own = &self.materials[s.material as usize];
        let r = resolve(own, self.textures, |set| s.uv[set as usize].map(|t| t.uv));
        // Normal map: bend the interpolated normal in its tangent frame; a normal bent past
        // the geometric horizon is not used (the unbent one is, see `material`).
        let mut shading = s.ns;
        if let Some(ts) = r.normal_ts
            && let Some(tex) = s.uv[r.normal_set as usize]
        {
            let base = s.ns.unwrap_or(s.ng);
            if let Some(n) = perturb_normal(base, tex.dpdu, tex.dpdv, ts)
                && n.dot(s.ng) * base.dot(s.ng) > 0.0
            {
                shading = Some(n);
            }
        }
        let ns = shading.map_or(ng, |n| if n.dot(ng) < 0.0 { -n } else { n });
        let two_sided = matches!(own, Material::Pbr(p) if p.double_sided);
        let emission = if front || two_sided { r.emission } else { Vec3::ZERO };
        Hit::Surface(Surface {
            t: h.t,
            p: s.p,
            ng,
            ns,
            material: r.material,
            emission,
            mesh: Some(s.mesh),
            slot: Some(s.slot),
            joint: s.joint,
        })
    }

    /// True when nothing blocks the segment from `origin` along unit `dir` up to `dist`,
    /// ignoring the rect or sphere light `skip` (the light being sampled).
    pub(crate) fn unoccluded(&self, origin: Vec3, dir: Vec3, dist: f32, skip: Option<usize>) -> bool {
        // Stop just short of the sampled point so the light's own surface does not count.
        let tmax = if dist.is_finite() { dist * (1.0 - 1e-4) } else { f32::INFINITY };
        let ray = make_ray(origin, dir, tmax);
        if self.ground.is_some_and(|g| ground_t(g.height, &ray, tmax).is_some()) {
            return false;
        }
        for (i, light) in self.lights.iter().enumerate() {
            if Some(i) != skip && light.intersect(&ray).is_some() {
                return false;
            }
        }
        !self.accel.occluded(ray)
    }

    fn ground_surface(&self, ray: &Ray, t: f32) -> Hit {
        let g = self.ground.unwrap_or(GroundPlane { height: 0.0, albedo: Vec3::ZERO });
        let o = Vec3::from(ray.origin);
        let d = Vec3::from(ray.direction);
        let mut p = o + t * d;
        p.y = g.height; // Exactly on the plane; the offset below then clears it.
        let n = if d.y > 0.0 { Vec3::NEG_Y } else { Vec3::Y };
        Hit::Surface(Surface {
            t,
            p,
            ng: n,
            ns: n,
            material: Material::Diffuse { albedo: g.albedo },
            emission: Vec3::ZERO,
            mesh: None,
            slot: None,
            joint: u32::MAX,
        })
    }
}

/// Ray parameter of the plane `y = height` in `(tmin, tmax)`.
fn ground_t(height: f32, ray: &Ray, tmax: f32) -> Option<f32> {
    if ray.direction.y == 0.0 {
        return None;
    }
    let t = (height - ray.origin.y) / ray.direction.y;
    (t > ray.tmin && t < tmax).then_some(t)
}

/// Origin for a ray leaving `s` along `dir` (on the side of `s.ng` or below it).
pub(crate) fn spawn_origin(s: &Surface, dir: Vec3) -> Vec3 {
    let n = if dir.dot(s.ng) >= 0.0 { s.ng } else { -s.ng };
    offset_ray_origin(s.p, n)
}
