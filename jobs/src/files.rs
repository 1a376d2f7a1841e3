//! Files written whole or not at all, and the PNG encoder for 8-bit images: the one atomic
//! writer every output goes through (frames, records, reports, the service's blobs,
//! `submit`'s downloads), the renderer's, so two writers never disagree on what "atomic"
//! means.

use std::path::Path;

use crate::error::JobError;

/// Writes `bytes` to `path` crash-safely: a uniquely named temporary file in the same
/// folder, fsync, rename, fsync of the folder (the one atomic writer of the project, shared
/// with the EXR and PNG output; two processes writing into one folder never share a
/// temporary name).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), JobError> {
    raytracer::write_file_atomically(path, bytes).map_err(|e| JobError::output(path.to_path_buf(), e))
}

/// [`write_atomic`] of everything `reader` gives, streamed (a download of any size).
pub fn copy_atomic(path: &Path, reader: &mut dyn std::io::Read) -> Result<(), JobError> {
    raytracer::copy_file_atomically(path, reader).map_err(|e| JobError::output(path.to_path_buf(), e))
}

/// An 8-bit RGB image encoded as PNG (the renderer's encoder).
pub fn png_bytes(width: u32, height: u32, rgb: &[[u8; 3]]) -> Result<Vec<u8>, image::ImageError> {
    raytracer::output::png::encode_rgb8(width, height, rgb)
}
