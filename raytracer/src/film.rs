//! The rendered frame: beauty plus arbitrary output variables (AOVs), row-major with pixel
//! (0, 0) at the top-left.

/// Counters gathered while rendering.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Rays leaving the camera: `spp` per pixel plus the one pixel-centre ray for the AOVs.
    pub camera_rays: u64,
    /// Every ray traced: camera rays, path continuations and shadow rays.
    pub total_rays: u64,
    /// Camera samples whose radiance was NaN or infinite; they are dropped, not averaged in.
    pub nonfinite_samples: u64,
}

/// A rendered frame. Every buffer has `width * height` entries, index `y * width + x`.
#[derive(Debug, Clone, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Linear RGB radiance (box-filtered mean over the pixel's finite samples) and alpha, the
    /// fraction of the pixel's camera samples that hit geometry (meshes, the ground, rect
    /// lights).
    pub beauty: Vec<[f32; 4]>,
    /// Distance along the pixel-centre camera ray to its first hit (not view-space z);
    /// `f32::INFINITY` on a miss.
    pub depth: Vec<f32>,
    /// World-space unit shading normal at the centre hit, facing the camera; zero on a miss.
    pub normal: Vec<[f32; 3]>,
    /// Material albedo at the centre hit (zero for a light or a miss).
    pub albedo: Vec<[f32; 3]>,
    /// Index into `Scene::meshes` of the mesh hit by the centre ray; `u32::MAX` on a miss, the
    /// ground or a light.
    pub mesh_id: Vec<u32>,
    /// Skeleton joint index at the centre hit: the joint of the hit triangle's vertex with the
    /// largest barycentric weight ([`crate::TriangleMesh::vertex_joints`]); `u32::MAX` on a
    /// miss, the ground, a light or a mesh without joint ids.
    pub joint_id: Vec<u32>,
    /// Per-triangle channels of the meshes ([`crate::FaceChannel`]), sampled at the
    /// pixel-centre hit: one entry per channel name found in any mesh, in order of first
    /// appearance (mesh order, then channel order). A pixel whose centre ray misses, hits
    /// the ground, a light, or a mesh without that channel holds 0.
    pub face_channels: Vec<FilmChannel>,
    /// Ray and sample counters of the render.
    pub stats: RenderStats,
}

/// One named per-pixel value plane of a [`Film`].
#[derive(Debug, Clone, PartialEq)]
pub struct FilmChannel {
    /// The channel's name, also its EXR channel name (`check.intersection`, `id.joint`, ...).
    pub name: String,
    /// `width * height` values, row-major.
    pub values: Vec<f32>,
}

/// Channel names of the EXR that a face channel must not take, and prefixes it must not
/// start with (see `output::exr`).
const RESERVED_NAMES: [&str; 5] = ["R", "G", "B", "A", "Z"];
const RESERVED_PREFIXES: [&str; 3] = ["N.", "albedo.", "id."];

/// Checks a face/film channel name: non-empty, at most 255 bytes, printable ASCII without
/// spaces, and not one of the built-in EXR channels. Returns the reason when it is not.
pub(crate) fn channel_name_problem(name: &str) -> Option<String> {
    if name.is_empty() || name.len() > 255 {
        return Some(format!("channel name `{name}` must be 1 to 255 bytes long"));
    }
    if !name.bytes().all(|b| b.is_ascii_graphic()) {
        return Some(format!("channel name `{name}` must be printable ASCII without spaces"));
    }
    if RESERVED_NAMES.contains(&name) || RESERVED_PREFIXES.iter().any(|p| name.starts_with(p)) {
        return Some(format!("channel name `{name}` is taken by a built-in channel"));
    }
    None
}

impl Film {
    /// An all-miss film of the given size.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            beauty: vec![[0.0; 4]; n],
            depth: vec![f32::INFINITY; n],
            normal: vec![[0.0; 3]; n],
            albedo: vec![[0.0; 3]; n],
            mesh_id: vec![u32::MAX; n],
            joint_id: vec![u32::MAX; n],
            face_channels: Vec::new(),
            stats: RenderStats::default(),
        }
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Buffer index of pixel `(x, y)`.
    pub fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }

    /// Checks that every buffer holds `width * height` entries.
    pub fn validate(&self) -> Result<(), crate::RenderError> {
        let n = self.pixel_count();
        let lens = [
            ("beauty", self.beauty.len()),
            ("depth", self.depth.len()),
            ("normal", self.normal.len()),
            ("albedo", self.albedo.len()),
            ("mesh_id", self.mesh_id.len()),
            ("joint_id", self.joint_id.len()),
        ];
        if n == 0 {
            return Err(crate::RenderError::InvalidFilm { reason: "film has no pixels".into() });
        }
        let channels = self.face_channels.iter().map(|c| (c.name.as_str(), c.values.len()));
        for (name, len) in lens.into_iter().chain(channels) {
            if len != n {
                return Err(crate::RenderError::InvalidFilm {
                    reason: format!("{name} has {len} entries, expected {}x{} = {n}", self.width, self.height),
                });
            }
        }
        for (i, c) in self.face_channels.iter().enumerate() {
            if let Some(reason) = channel_name_problem(&c.name) {
                return Err(crate::RenderError::InvalidFilm { reason });
            }
            if self.face_channels[..i].iter().any(|o| o.name == c.name) {
                return Err(crate::RenderError::InvalidFilm { reason: format!("channel `{}` appears twice", c.name) });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
