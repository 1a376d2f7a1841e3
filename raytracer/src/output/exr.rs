//! OpenEXR output: one part holding the beauty and every AOV as channels.
//!
//! Channels (names as Nuke/Houdini/Blender read them, dot-separated "layer.channel"):
//!
//! | channel | type | content |
//! |---|---|---|
//! | `R`, `G`, `B`, `A` | f16 or f32 ([`PixelType`]) | linear beauty radiance, alpha |
//! | `Z` | f32 | distance along the centre camera ray; `+inf` on a miss |
//! | `N.X`, `N.Y`, `N.Z` | f16 | world-space shading normal |
//! | `albedo.R`, `albedo.G`, `albedo.B` | f16 | material albedo |
//! | `id.mesh` | u32 | mesh index, `u32::MAX` (0xffffffff) on a miss/ground/light |
//! | `id.joint` | u32 | joint of the hit's dominant vertex, `u32::MAX` on a miss/ground/light/no joints |
//! | face channels, e.g. `check.intersection`, `check.volume` | f32 | [`Film::face_channels`] |
//!
//! `id.mesh` and `id.joint` are stored as OpenEXR `UINT` rather than float so indices stay exact at any scene
//! size (f32 is exact only up to 2^24) and nobody filters them.
//!
//! Reproducibility: the file is encoded single-threaded (`non_parallel`, which also avoids
//! the per-write thread pool of the `exr` crate), carries no timestamp, and its header
//! attributes are put in name order afterwards (see `canonicalise_header`), so identical
//! films and options give identical bytes.

use std::{io::Cursor, path::Path};

use ::exr::{
    meta::header::standard_names,
    prelude::{
        AnyChannel, AnyChannels, AttributeValue, Compression as ExrCompression, Encoding, FlatSamples, Image, Layer,
        LayerAttributes, LineOrder, SmallVec, Text, WritableImage, f16,
    },
};

use crate::{Film, RenderError, output::atomic::write_atomically};

/// Storage type of the beauty channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PixelType {
    /// 16-bit half float (the usual choice for beauty).
    #[default]
    Half,
    /// 32-bit float.
    Float,
}

/// Pixel data compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Uncompressed.
    None,
    /// Run-length encoding (lossless, fast, weak).
    Rle,
    /// zlib over blocks of 16 scanlines, `ZIP_COMPRESSION` (lossless; the default).
    #[default]
    Zip,
    /// Wavelet (lossless, good on noisy images).
    Piz,
    /// f32 rounded to 24 bits then zlib (lossy for f32 channels, lossless for f16/u32).
    Pxr24,
}

/// How [`write_exr`] encodes a film.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ExrOptions {
    /// Storage of `R`, `G`, `B`, `A` (the AOV channels have fixed types, see the module docs).
    pub pixel_type: PixelType,
    /// Compression of every channel.
    pub compression: Compression,
    /// Extra header attributes, each stored as an OpenEXR `string` attribute (job name,
    /// frame, spp, seed, kinetrace version...). Names and values must be Latin-1; names must
    /// be non-empty, at most 255 bytes and not a standard attribute name.
    pub attributes: Vec<(String, String)>,
}

/// Writes `film` to `path` as a single-part scanline OpenEXR file, atomically (temporary
/// sibling file + rename).
pub fn write_exr(path: &Path, film: &Film, options: &ExrOptions) -> Result<(), RenderError> {
    let bytes = encode_exr(film, options).map_err(|e| match e {
        EncodeError::Exr(source) => RenderError::Exr { path: path.to_path_buf(), source },
        EncodeError::Render(e) => e,
    })?;
    write_atomically(path, &bytes)
}

enum EncodeError {
    Exr(::exr::error::Error),
    Render(RenderError),
}

impl From<RenderError> for EncodeError {
    fn from(e: RenderError) -> Self {
        Self::Render(e)
    }
}

/// Encodes `film` into the bytes of an EXR file.
fn encode_exr(film: &Film, options: &ExrOptions) -> Result<Vec<u8>, EncodeError> {
    film.validate()?;
    let size = (film.width as usize, film.height as usize);

    // f16 saturates at 65504; clamp so very bright pixels stay finite instead of +inf.
    let half = |v: f32| f16::from_f32(v.clamp(-65504.0, 65504.0));
    let beauty = |c: usize| match options.pixel_type {
        PixelType::Half => FlatSamples::F16(film.beauty.iter().map(|p| half(p[c])).collect()),
        PixelType::Float => FlatSamples::F32(film.beauty.iter().map(|p| p[c]).collect()),
    };
    let half3 = |v: &[[f32; 3]], c: usize| FlatSamples::F16(v.iter().map(|p| half(p[c])).collect());

    let mut channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::from_vec(vec![
        AnyChannel::new("R", beauty(0)),
        AnyChannel::new("G", beauty(1)),
        AnyChannel::new("B", beauty(2)),
        AnyChannel::new("A", beauty(3)),
        AnyChannel::new("Z", FlatSamples::F32(film.depth.clone())),
        AnyChannel::new("N.X", half3(&film.normal, 0)),
        AnyChannel::new("N.Y", half3(&film.normal, 1)),
        AnyChannel::new("N.Z", half3(&film.normal, 2)),
        AnyChannel::new("albedo.R", half3(&film.albedo, 0)),
        AnyChannel::new("albedo.G", half3(&film.albedo, 1)),
        AnyChannel::new("albedo.B", half3(&film.albedo, 2)),
        AnyChannel::new("id.mesh", FlatSamples::U32(film.mesh_id.clone())),
        AnyChannel::new("id.joint", FlatSamples::U32(film.joint_id.clone())),
    ]);
    // Face channels (check masks) in f32: their values are small signed fractions and flags
    // that should read back exactly. `Film::validate` checked names and lengths.
    for c in &film.face_channels {
        channels.push(AnyChannel::new(c.name.as_str(), FlatSamples::F32(c.values.clone())));
    }

    let mut attributes = LayerAttributes { software_name: Some(Text::from("kinetrace")), ..LayerAttributes::default() };
    for (key, value) in &options.attributes {
        let (k, v) = text_attribute(key, value)?;
        if attributes.other.insert(k, AttributeValue::Text(v)).is_some() {
            return Err(
                RenderError::InvalidAttribute { key: key.clone(), reason: "given more than once".into() }.into()
            );
        }
    }

    let compression = match options.compression {
        Compression::None => ExrCompression::Uncompressed,
        Compression::Rle => ExrCompression::RLE,
        Compression::Zip => ExrCompression::ZIP16,
        Compression::Piz => ExrCompression::PIZ,
        Compression::Pxr24 => ExrCompression::PXR24,
    };
    let encoding = Encoding { compression, blocks: ::exr::image::Blocks::ScanLines, line_order: LineOrder::Increasing };
    let layer = Layer::new(size, attributes, encoding, AnyChannels::sort(channels));
    let image = Image::from_layer(layer);

    let mut cursor = Cursor::new(Vec::new());
    image.write().non_parallel().to_buffered(&mut cursor).map_err(EncodeError::Exr)?;
    let mut bytes = cursor.into_inner();
    canonicalise_header(&mut bytes).map_err(EncodeError::Render)?;
    Ok(bytes)
}

/// Converts one user attribute, rejecting what OpenEXR cannot store.
fn text_attribute(key: &str, value: &str) -> Result<(Text, Text), RenderError> {
    let bad = |reason: &str| RenderError::InvalidAttribute { key: key.into(), reason: reason.into() };
    if key.is_empty() || key.len() > 255 {
        return Err(bad("name must be 1 to 255 bytes long"));
    }
    if key.contains('\0') || value.contains('\0') {
        return Err(bad("name and value must not contain NUL"));
    }
    if standard_names::ALL.contains(&key.as_bytes()) {
        return Err(bad("is a standard OpenEXR attribute name"));
    }
    let k = Text::new_or_none(key).ok_or_else(|| bad("name is not Latin-1 text"))?;
    let v = Text::new_or_none(value).ok_or_else(|| bad("value is not Latin-1 text"))?;
    Ok((k, v))
}

/// Sorts the header attributes of a single-part EXR file by name, in place.
///
/// The `exr` crate keeps custom attributes in a `std::collections::HashMap` whose iteration
/// order is randomised per map, so without this two writes of the same film could differ in
/// attribute order. The header is `magic (4) | version+flags (4) | attributes | 0`, each
/// attribute `name\0 type\0 size:i32le value[size]` (OpenEXR file layout, "Header"). Sorting
/// permutes attributes without changing the header's length, so the offset table and chunk
/// offsets that follow stay valid. (OpenEXR's own library also writes attributes in name
/// order, from a `std::map`.)
fn canonicalise_header(bytes: &mut [u8]) -> Result<(), RenderError> {
    // The bytes come from the `exr` crate: a malformed header is this crate's bug.
    let corrupt = |reason: &str| RenderError::InvalidFilm { reason: format!("internal: {reason}") };
    if bytes.len() < 8 || bytes[..4] != [0x76, 0x2f, 0x31, 0x01] {
        return Err(corrupt("not an exr file"));
    }
    let flags = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if flags & (1 << 12) != 0 || flags & (1 << 11) != 0 {
        return Err(corrupt("multi-part or deep file"));
    }
    let start = 8;
    let mut pos = start;
    let mut attrs: Vec<(usize, usize)> = Vec::new(); // (start, end) of each attribute
    let cstr_end = |from: usize| -> Result<usize, RenderError> {
        bytes[from..].iter().position(|&b| b == 0).map(|i| from + i).ok_or_else(|| corrupt("unterminated string"))
    };
    loop {
        if pos >= bytes.len() {
            return Err(corrupt("truncated header"));
        }
        if bytes[pos] == 0 {
            break; // End of header.
        }
        let name_end = cstr_end(pos)?;
        let type_end = cstr_end(name_end + 1)?;
        let size_at = type_end + 1;
        let size_bytes = bytes.get(size_at..size_at + 4).ok_or_else(|| corrupt("truncated attribute size"))?;
        let size = i32::from_le_bytes([size_bytes[0], size_bytes[1], size_bytes[2], size_bytes[3]]);
        let size = usize::try_from(size).map_err(|_| corrupt("negative attribute size"))?;
        let end = size_at + 4 + size;
        if end > bytes.len() {
            return Err(corrupt("truncated attribute value"));
        }
        attrs.push((pos, end));
        pos = end;
    }
    let header_end = pos;
    let mut sorted: Vec<&[u8]> = attrs.iter().map(|&(s, e)| &bytes[s..e]).collect();
    // Names are unique, so comparing whole attributes orders them by name (the name is
    // followed by its terminating NUL, which sorts before any character).
    sorted.sort_unstable();
    let rebuilt: Vec<u8> = sorted.concat();
    debug_assert_eq!(rebuilt.len(), header_end - start);
    bytes[start..header_end].copy_from_slice(&rebuilt);
    Ok(())
}

#[cfg(test)]
mod tests;
