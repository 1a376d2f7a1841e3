//! A crate file's (`.usdc`) structure checked before openusd reads it.
//!
//! openusd 0.6.0's crate reader allocates what a file declares before it reads it:
//! `vec![Path::default(); path_count]` for PATHS, `vec![0; compressed_size]` and
//! `vec![T::default(); uncompressed_count]` for every compressed block, with the counts read
//! straight from the file. A file of a few bytes that declares 2^60 paths makes it abort
//! the process (an allocation failure is not a panic, so `catch_unwind` cannot help). It
//! also `todo!()`s on crate versions before 0.4.0.
//!
//! Checked here, from the layout of the crate format (openusd's `usdc/reader.rs`, Pixar's
//! `crateFile.cpp`): the 88-byte bootstrap header (magic, version >= 0.4.0, table of contents
//! offset inside the file), the table of contents (1 to 63 sections, each inside the file),
//! and the leading counts and compressed blocks of the TOKENS, STRINGS, FIELDS, FIELDSETS,
//! PATHS and SPECS sections: every block must lie inside its section, and no count may exceed
//! what the section's bytes could hold after decompression, that is `MAX_EXPANSION` elements
//! per byte (LZ4 expands at most 255 times, and the integer
//! coding packs up to four small integers per byte), nor `MAX_ELEMENTS`. That bounds memory
//! by a constant times the file's size. The element counts of the array values the FIELDS
//! section names (attribute defaults: points, indices, weights) are checked the same way.
//! Not checked: arrays inside time samples and dictionaries, which are reached through
//! nested value representations; decoding those is the reader's whole job.

use crate::error::{Error, Result};

/// Elements one byte of a section may decode to, at most (see the module docs).
const MAX_EXPANSION: u64 = 1024;
/// The most elements any table may have.
const MAX_ELEMENTS: u64 = 1 << 27;

fn u64_at(b: &[u8], at: u64) -> Option<u64> {
    let at = usize::try_from(at).ok()?;
    Some(u64::from_le_bytes(b.get(at..at.checked_add(8)?)?.try_into().ok()?))
}

/// Walks the leading counts and compressed blocks of a section, in openusd's reading order
/// (`usdc/reader.rs`: `read_tokens`, `read_strings`, `read_fields`, `read_fieldsets`,
/// `read_paths` + `read_compressed_paths`, `read_specs`): every count within what the
/// section could hold, every block (`u64` compressed size, then the bytes) inside it.
fn check_section(bytes: &[u8], name: &str, start: u64, end: u64) -> Result<()> {
    // C: an element count; U: a byte count of decompressed text; B: a compressed block;
    // S: the strings table (count * 4 bytes).
    let layout: &[u8] = match name {
        "TOKENS" => b"CUB",
        "STRINGS" => b"S",
        "FIELDS" => b"CBB",
        "FIELDSETS" => b"CB",
        "PATHS" => b"CCBBB",
        "SPECS" => b"CBBB",
        _ => return Ok(()),
    };
    let size = end - start;
    let most = size.saturating_mul(MAX_EXPANSION).min(MAX_ELEMENTS);
    let bad = |what: String| Error::new(format!("is a malformed usdc file: section {name} {what}"));
    let mut pos = start;
    for step in layout {
        let v = (pos + 8 <= end)
            .then(|| u64_at(bytes, pos))
            .flatten()
            .ok_or_else(|| bad(format!("ends at byte {pos}, inside its own header")))?;
        pos += 8;
        match step {
            b'C' | b'U' => {
                if v > most {
                    return Err(bad(format!("declares {v} elements in {size} bytes (at most {most})")));
                }
            }
            b'S' => {
                if v.checked_mul(4).is_none_or(|n| n > end - pos) {
                    return Err(bad(format!("declares {v} strings, more than its {size} bytes hold")));
                }
                pos += v * 4;
            }
            _ => {
                if v > end - pos {
                    return Err(bad(format!("declares a compressed block of {v} bytes with {} left", end - pos)));
                }
                pos += v;
            }
        }
    }
    Ok(())
}

/// The array values the FIELDS section's value representations point to: each array's
/// element count (read by openusd's `unpack_array_len` into `vec![T; count]`) must fit in the
/// bytes after it. The representations are one LZ4 block (openusd's `read_compressed`: a
/// chunk-count byte, 0, then the block), 8 bytes each: bit 63 array, bit 62 inlined, the low
/// 48 bits the payload offset.
fn check_field_arrays(bytes: &[u8], version: (u8, u8), start: u64, end: u64) -> Result<()> {
    let bad = |what: String| Error::new(format!("is a malformed usdc file: {what}"));
    let count = u64_at(bytes, start).unwrap_or(0);
    let indices = u64_at(bytes, start + 8).unwrap_or(0);
    let reps_at = start + 16 + indices;
    let reps_size = u64_at(bytes, reps_at).unwrap_or(0);
    let (from, to) = (reps_at + 8, (reps_at + 8).saturating_add(reps_size));
    let Some(block) =
        usize::try_from(from).ok().zip(usize::try_from(to.min(end)).ok()).and_then(|(a, b)| bytes.get(a..b))
    else {
        return Ok(());
    };
    // Chunked blocks (a non-zero first byte) are openusd's todo!() (caught); nothing to check.
    let Some((&0, lz4)) = block.split_first() else { return Ok(()) };
    let mut reps = vec![0u8; (count as usize).saturating_mul(8)];
    let Ok(n) = lz4_flex::decompress_into(lz4, &mut reps) else {
        return Err(bad("the FIELDS section's value representations do not decompress".into()));
    };
    let len = bytes.len() as u64;
    for rep in reps[..n - n % 8].chunks_exact(8) {
        let rep = u64::from_le_bytes(rep.try_into().unwrap_or([0; 8]));
        let (array, inlined, payload) = (rep >> 63 == 1, (rep >> 62) & 1 == 1, rep & ((1 << 48) - 1));
        if !array || inlined || payload == 0 {
            continue;
        }
        let at = if version < (0, 5) { payload + 4 } else { payload };
        let declared = if version < (0, 7) {
            usize::try_from(at)
                .ok()
                .and_then(|a| bytes.get(a..a + 4))
                .map(|b| u64::from(u32::from_le_bytes(b.try_into().unwrap_or([0; 4]))))
        } else {
            u64_at(bytes, at)
        };
        let Some(declared) = declared else {
            return Err(bad(format!("an array value at byte {payload} is past the end ({len} bytes)")));
        };
        let most = (len - at.min(len)).saturating_mul(MAX_EXPANSION).min(MAX_ELEMENTS);
        if declared > most {
            return Err(bad(format!("an array value at byte {payload} declares {declared} elements (at most {most})")));
        }
    }
    Ok(())
}

/// Checks a crate file (see the module docs).
pub(crate) fn check_crate(bytes: &[u8]) -> Result<()> {
    let len = bytes.len() as u64;
    if bytes.len() < 88 || !bytes.starts_with(b"PXR-USDC") {
        return Err(Error::new(format!("is a truncated usdc file ({} bytes; the header alone is 88)", bytes.len())));
    }
    let (major, minor, patch) = (bytes[8], bytes[9], bytes[10]);
    if (major, minor) < (0, 4) {
        return Err(Error::new(format!(
            "is a usdc file of crate version {major}.{minor}.{patch}; versions before 0.4.0 are not supported"
        )));
    }
    let toc = u64_at(bytes, 16).unwrap_or(0);
    let count = u64_at(bytes, toc).ok_or_else(|| {
        Error::new(format!(
            "is a truncated usdc file: its table of contents at byte {toc} is past the end ({len} bytes)"
        ))
    })?;
    if !(1..64).contains(&count) {
        return Err(Error::new(format!("is a malformed usdc file: its table of contents lists {count} sections")));
    }
    for s in 0..count {
        let at = toc + 8 + s * 32;
        let name_bytes = usize::try_from(at).ok().and_then(|a| bytes.get(a..a + 16)).ok_or_else(|| {
            Error::new(format!("is a truncated usdc file: section {s} of its table of contents is past the end"))
        })?;
        let name: String = name_bytes.iter().take_while(|&&c| c != 0).map(|&c| c as char).collect();
        let (start, size) = (u64_at(bytes, at + 16).unwrap_or(u64::MAX), u64_at(bytes, at + 24).unwrap_or(u64::MAX));
        if start.checked_add(size).is_none_or(|end| end > len) {
            return Err(Error::new(format!(
                "is a truncated usdc file: section {name} declares bytes {start}..+{size}, past the end ({len} bytes)"
            )));
        }
        check_section(bytes, &name, start, start + size)?;
        if name == "FIELDS" {
            check_field_arrays(bytes, (major, minor), start, start + size)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header and a one-section table of contents (at 200): PATHS at 96, `size` bytes,
    /// declaring `declared` paths, then 10 encoded paths in three empty blocks.
    fn crate_file(declared: u64, size: u64) -> Vec<u8> {
        let mut b = vec![0u8; 256];
        b[..8].copy_from_slice(b"PXR-USDC");
        b[8..11].copy_from_slice(&[0, 8, 0]);
        b[16..24].copy_from_slice(&200u64.to_le_bytes());
        b[96..104].copy_from_slice(&declared.to_le_bytes());
        b[104..112].copy_from_slice(&10u64.to_le_bytes());
        b[200..208].copy_from_slice(&1u64.to_le_bytes());
        b[208..213].copy_from_slice(b"PATHS");
        b[224..232].copy_from_slice(&96u64.to_le_bytes());
        b[232..240].copy_from_slice(&size.to_le_bytes());
        b
    }

    #[test]
    fn huge_declared_counts_truncation_and_old_versions_are_refused() {
        assert!(check_crate(&crate_file(10, 64)).is_ok());
        let e = check_crate(&crate_file(1 << 60, 64)).unwrap_err();
        assert!(e.message.contains("section PATHS declares 1152921504606846976 elements in 64 bytes"), "{e}");
        let mut block = crate_file(10, 64);
        block[112..120].copy_from_slice(&1000u64.to_le_bytes());
        let e = check_crate(&block).unwrap_err();
        assert!(e.message.contains("compressed block of 1000 bytes with 40 left"), "{e}");
        let e = check_crate(&crate_file(10, 24)).unwrap_err();
        assert!(e.message.contains("inside its own header"), "{e}");
        let e = check_crate(&crate_file(10, 1 << 40)).unwrap_err();
        assert!(e.message.contains("past the end"), "{e}");
        let e = check_crate(&crate_file(10, 64)[..50]).unwrap_err();
        assert!(e.message.contains("truncated"), "{e}");
        let mut old = crate_file(10, 64);
        old[9] = 3;
        assert!(check_crate(&old).unwrap_err().message.contains("crate version 0.3.0"));
    }
}
