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
    /// Ray and sample counters of the render.
    pub stats: RenderStats,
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
        ];
        if n == 0 {
            return Err(crate::RenderError::InvalidFilm { reason: "film has no pixels".into() });
        }
        for (name, len) in lens {
            if len != n {
                return Err(crate::RenderError::InvalidFilm {
                    reason: format!("{name} has {len} entries, expected {}x{} = {n}", self.width, self.height),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_film_is_valid_and_mismatches_are_caught() {
        let mut f = Film::new(3, 2);
        assert!(f.validate().is_ok());
        assert_eq!(f.index(2, 1), 5);
        f.depth.pop();
        assert!(f.validate().unwrap_err().to_string().contains("depth"));
        assert!(Film::new(0, 2).validate().is_err());
    }
}
