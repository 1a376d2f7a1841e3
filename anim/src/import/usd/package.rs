//! `.usdz` packages checked before any of their entries is read.
//!
//! A usdz is a zip archive whose entries are stored uncompressed (USDZ specification, "File
//! Layout": "the package must not be compressed or encrypted"), with a USD layer as its first
//! entry. openusd 0.6.0 reads entries with `read_to_end` and inflates deflated ones, so a
//! deflated entry declaring 1 KiB that inflates to gigabytes would be read whole; checking the
//! layout here makes that impossible: every entry must be stored, its declared compressed and
//! uncompressed sizes must agree, and its data must lie inside the package. The bytes of a
//! stored entry are bytes of the file, which the sandbox has already counted against the
//! job's budget, so the total read from a package is capped by the package's own size.

use std::io::{Cursor, Read};

use crate::error::{Error, Result};

/// The most entries a package may list (a central directory of millions of empty entries
/// would cost memory and time out of proportion to its size).
const MAX_ENTRIES: usize = 65_536;

/// Checks the package layout (see the module docs); returns the name of its first entry,
/// which must be a USD layer (`.usd`, `.usda` or `.usdc`).
pub(crate) fn check_package(bytes: &[u8]) -> Result<String> {
    let mut archive = zip::ZipArchive::new(Cursor::new(bytes))
        .map_err(|e| Error::new(format!("is not a readable usdz (zip) package: {e}")))?;
    if archive.is_empty() {
        return Err(Error::new("is an empty usdz package: it has no USD layer"));
    }
    if archive.len() > MAX_ENTRIES {
        return Err(Error::new(format!("is a usdz package of {} entries, more than {MAX_ENTRIES}", archive.len())));
    }
    let mut first = None;
    for i in 0..archive.len() {
        let entry = archive.by_index_raw(i).map_err(|e| Error::new(format!("usdz entry {i}: {e}")))?;
        let name = entry.name().to_string();
        if entry.compression() != zip::CompressionMethod::Stored {
            return Err(Error::new(format!(
                "usdz entry '{name}' is compressed ({}); a usdz package stores its files uncompressed \
                 (USDZ specification), and kinetrace does not inflate them",
                entry.compression()
            )));
        }
        if entry.encrypted() {
            return Err(Error::new(format!("usdz entry '{name}' is encrypted")));
        }
        if entry.size() != entry.compressed_size() {
            return Err(Error::new(format!(
                "usdz entry '{name}' declares {} bytes uncompressed but {} stored",
                entry.size(),
                entry.compressed_size()
            )));
        }
        let start = entry.data_start().unwrap_or(u64::MAX);
        if start.checked_add(entry.size()).is_none_or(|end| end > bytes.len() as u64) {
            return Err(Error::new(format!(
                "usdz entry '{name}' declares {} bytes, past the end of the {}-byte package",
                entry.size(),
                bytes.len()
            )));
        }
        if i == 0 {
            first = Some(name);
        }
    }
    let first = first.unwrap_or_default();
    let lower = first.to_ascii_lowercase();
    if !(lower.ends_with(".usd") || lower.ends_with(".usda") || lower.ends_with(".usdc")) {
        return Err(Error::new(format!(
            "is a usdz package whose first entry '{first}' is not a USD layer (.usd, .usda, .usdc)"
        )));
    }
    Ok(first)
}

/// The bytes of the entry `inner` of a package [`check_package`] accepted.
pub(crate) fn read_entry(bytes: &[u8], inner: &str) -> Result<Vec<u8>> {
    let mut archive =
        zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| Error::new(format!("is not a usdz package: {e}")))?;
    let mut entry = archive.by_name(inner).map_err(|e| Error::new(format!("has no entry '{inner}' ({e})")))?;
    // Stored and inside the package (checked): at most the package's own size.
    let size = entry.size();
    let mut out = Vec::with_capacity(size.min(bytes.len() as u64) as usize);
    entry
        .by_ref()
        .take(size)
        .read_to_end(&mut out)
        .map_err(|e| Error::new(format!("usdz entry '{inner}' cannot be read: {e}")))?;
    Ok(out)
}

/// Whether `bytes` is a zip archive whose first entry is a USD layer (how a `.usdz` is told
/// apart by content: the first local file header names the entry).
pub(crate) fn looks_like_usdz(bytes: &[u8]) -> bool {
    if bytes.len() < 30 || !bytes.starts_with(b"PK\x03\x04") {
        return false;
    }
    let name_len = u16::from_le_bytes([bytes[26], bytes[27]]) as usize;
    let Some(name) = bytes.get(30..30 + name_len) else { return false };
    let name = String::from_utf8_lossy(name).to_ascii_lowercase();
    name.ends_with(".usd") || name.ends_with(".usda") || name.ends_with(".usdc")
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;

    fn zip_of(entries: &[(&str, &[u8], zip::CompressionMethod)]) -> Vec<u8> {
        let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
        for (name, data, method) in entries {
            w.start_file(*name, zip::write::SimpleFileOptions::default().compression_method(*method)).unwrap();
            w.write_all(data).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    #[test]
    fn a_stored_package_with_a_layer_first_is_accepted_and_read() {
        let z = zip_of(&[
            ("root.usda", b"#usda 1.0\n", zip::CompressionMethod::Stored),
            ("tex.png", b"png", zip::CompressionMethod::Stored),
        ]);
        assert!(looks_like_usdz(&z));
        assert_eq!(check_package(&z).unwrap(), "root.usda");
        assert_eq!(read_entry(&z, "tex.png").unwrap(), b"png");
        assert!(read_entry(&z, "missing.usda").unwrap_err().message.contains("has no entry 'missing.usda'"));
    }

    #[test]
    fn deflated_entries_empty_packages_and_a_texture_first_are_refused() {
        // 64 MiB of zeros deflate to 64 KiB: a zip bomb in miniature.
        let bomb = vec![0u8; 64 << 20];
        let z = zip_of(&[("root.usda", &bomb, zip::CompressionMethod::Deflated)]);
        assert!(z.len() < 1 << 20);
        let e = check_package(&z).unwrap_err();
        assert!(e.message.contains("usdz entry 'root.usda' is compressed"), "{e}");
        let z = zip_of(&[("tex.png", b"png", zip::CompressionMethod::Stored)]);
        assert!(!looks_like_usdz(&z));
        assert!(check_package(&z).unwrap_err().message.contains("first entry 'tex.png' is not a USD layer"));
        assert!(check_package(b"PK\x05\x06garbage").unwrap_err().message.contains("not a readable usdz"));
    }

    #[test]
    fn a_declared_size_past_the_end_is_refused() {
        let mut z = zip_of(&[("root.usda", b"#usda 1.0\n", zip::CompressionMethod::Stored)]);
        // The central directory's sizes (compressed at +20, uncompressed at +24 of the
        // "PK\x01\x02" record): claim 1 GiB for both.
        let cd = z.windows(4).position(|w| w == b"PK\x01\x02").unwrap();
        for off in [20, 24] {
            z[cd + off..cd + off + 4].copy_from_slice(&(1u32 << 30).to_le_bytes());
        }
        let e = check_package(&z).unwrap_err();
        assert!(e.message.contains("past the end"), "{e}");
    }
}
