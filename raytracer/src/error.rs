//! The one error type of the crate.
//!
//! Every failure that bad input can cause (a NaN vertex, an index past the end of a mesh, a
//! zero-sized image, an unwritable path) comes back as a [`RenderError`]; nothing in the crate
//! panics on user data. Messages are lowercase without a trailing period and name the thing
//! that is wrong (the mesh, the light, the file path) so a job report can show them verbatim.

use std::path::PathBuf;

/// Everything that can go wrong while building, rendering or writing a frame.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A [`RenderSettings`](crate::RenderSettings) value is out of range (zero width, zero
    /// samples per pixel, ...).
    #[error("invalid render settings: {reason}")]
    InvalidSettings {
        /// What is wrong, e.g. "width is 0".
        reason: String,
    },

    /// A mesh has bad geometry: a non-finite vertex or normal, an index out of range, a
    /// material index past the end of the material list.
    #[error("invalid mesh `{mesh}` (mesh #{mesh_index}): {reason}")]
    InvalidMesh {
        /// [`TriangleMesh::name`](crate::TriangleMesh::name) of the offending mesh.
        mesh: String,
        /// Position of the mesh in [`Scene::meshes`](crate::Scene::meshes).
        mesh_index: usize,
        /// What is wrong and where, e.g. "vertex 12 is not finite: [NaN, 0.0, 1.0]".
        reason: String,
    },

    /// A material has a non-finite or out-of-range parameter.
    #[error("invalid material #{index}: {reason}")]
    InvalidMaterial {
        /// Position in [`Scene::materials`](crate::Scene::materials).
        index: usize,
        /// What is wrong.
        reason: String,
    },

    /// A light has a non-finite, negative or degenerate parameter.
    #[error("invalid light #{index}: {reason}")]
    InvalidLight {
        /// Position in [`Scene::lights`](crate::Scene::lights).
        index: usize,
        /// What is wrong.
        reason: String,
    },

    /// The camera, ground plane or environment is degenerate or not finite.
    #[error("invalid scene: {reason}")]
    InvalidScene {
        /// What is wrong.
        reason: String,
    },

    /// An environment map that cannot be used: the file cannot be read or decoded, it has no
    /// R, G, B channels, a texel is negative or not finite, or its intensity/rotation is bad.
    #[error("invalid environment map '{file}': {reason}")]
    InvalidEnvironmentMap {
        /// The EXR file (or `texels` for a map built in memory).
        file: String,
        /// What is wrong, e.g. "pixel (3, 0) (x, y from the top left) has G = NaN; ...".
        reason: String,
    },

    /// The [`SceneAccel`](crate::SceneAccel) passed to [`render`](crate::render()) was not built
    /// from a scene compatible with the one rendered (it references a material that does not
    /// exist).
    #[error("acceleration structure does not match the scene: {reason}")]
    AccelMismatch {
        /// What is wrong.
        reason: String,
    },

    /// A [`Film`](crate::Film) whose buffers do not match its width and height.
    #[error("invalid film: {reason}")]
    InvalidFilm {
        /// What is wrong.
        reason: String,
    },

    /// An EXR header attribute that OpenEXR cannot store (non-Latin-1 text, empty name).
    #[error("invalid exr attribute `{key}`: {reason}")]
    InvalidAttribute {
        /// The attribute name as given.
        key: String,
        /// What is wrong.
        reason: String,
    },

    /// The caller's stop flag was raised while the frame rendered (see
    /// [`render_motion_until`](crate::render::render_motion_until)); nothing was produced.
    #[error("rendering was stopped")]
    Stopped,

    /// Creating, writing or renaming an output file failed.
    #[error("i/o error on `{}`: {source}", path.display())]
    Io {
        /// The file (or its temporary sibling) that could not be written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The `exr` crate failed to encode the image.
    #[error("failed to encode exr `{}`: {source}", path.display())]
    Exr {
        /// Destination path.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: ::exr::error::Error,
    },

    /// The `image` crate failed to encode the PNG.
    #[error("failed to encode png `{}`: {source}", path.display())]
    Png {
        /// Destination path.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: ::image::ImageError,
    },
}

impl RenderError {
    pub(crate) fn settings(reason: impl Into<String>) -> Self {
        Self::InvalidSettings { reason: reason.into() }
    }

    pub(crate) fn scene(reason: impl Into<String>) -> Self {
        Self::InvalidScene { reason: reason.into() }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
}
