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
//! by a constant times the file's size. Then every value the FIELDS section names is walked
//! the way openusd reads it, arrays, time samples, dictionaries and list ops included, with
//! every count against the file's bytes and nesting bounded ([`super::crate_values`]), and
//! the path tree is walked the way openusd builds it ([`super::crate_paths`]).

use super::crate_paths::check_paths;
use super::crate_values::{MAX_ELEMENTS, MAX_EXPANSION, Walker, u64_at};
use crate::error::{Error, Result};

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

/// Bytes openusd holds per element of a section once decoded (its `Vec` of tokens, fields,
/// field-set indices, and specs with the map it builds over them), a little over what the
/// types take, so the bound below errs on the side of refusing nothing real.
fn decoded_bytes_per_element(name: &str) -> Option<u64> {
    Some(match name {
        "TOKENS" => 32,
        "FIELDS" => 16,
        "FIELDSETS" => 4,
        "SPECS" => 64,
        _ => return None,
    })
}

/// A section's leading element count, decoded, fits in `max(64 MiB, 64 x the file's size)`:
/// the bound that `crate_paths` puts on the path tree, so that what openusd allocates when it
/// opens the file is a constant times the file's size, never gigabytes from a small section
/// whose compressed blocks may legally decode to a thousand elements per byte.
fn check_decoded_size(bytes: &[u8], name: &str, start: u64) -> Result<()> {
    let (Some(per), Some(count)) = (decoded_bytes_per_element(name), u64_at(bytes, start)) else { return Ok(()) };
    let budget = (bytes.len() as u64).saturating_mul(64).max(64 << 20);
    if count.saturating_mul(per) > budget {
        return Err(Error::new(format!(
            "is a malformed usdc file: section {name} declares {count} elements, more than a file of {} bytes may (at most {})",
            bytes.len(),
            budget / per
        )));
    }
    Ok(())
}

/// The values the FIELDS section's value representations name, walked as openusd reads them
/// ([`Walker`]). The representations are one LZ4 block (openusd's `read_compressed`: a
/// chunk-count byte, 0, then the block), 8 bytes each, after the field count and the block of
/// token indices.
fn check_field_values(bytes: &[u8], version: (u8, u8), start: u64, end: u64) -> Result<()> {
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
    // LZ4 expands at most 255 times: the buffer is bounded by the block, not by the count.
    let mut reps = vec![0u8; (count as usize).saturating_mul(8).min(lz4.len().saturating_mul(256) + 64)];
    let Ok(n) = lz4_flex::decompress_into(lz4, &mut reps) else {
        return Err(Error::new(
            "is a malformed usdc file: the FIELDS section's value representations do not decompress",
        ));
    };
    let mut walker = Walker::new(bytes, version);
    for rep in reps[..n - n % 8].chunks_exact(8) {
        walker.check_field(u64::from_le_bytes(rep.try_into().unwrap_or([0; 8])))?;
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
    // The first of each name is the one openusd reads (`find_section`).
    let (mut tokens_at, mut paths_at) = (None, None);
    let (mut paths, mut specs) = (None, None);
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
        check_decoded_size(bytes, &name, start)?;
        match name.as_str() {
            "TOKENS" => tokens_at = tokens_at.or(Some(start)),
            "PATHS" => {
                paths_at = paths_at.or(Some(start));
                paths = paths.or(u64_at(bytes, start));
            }
            "SPECS" => specs = specs.or(u64_at(bytes, start)),
            _ => {}
        }
        if name == "FIELDS" {
            check_field_values(bytes, (major, minor), start, start + size)?;
        }
    }
    // A layer holds one spec per path (SdfLayer's data is a map from path to spec), so a crate
    // file declaring more specs than paths lies, and openusd would allocate for every one
    // (its spec list and a map of that capacity) before finding out.
    if let (Some(paths), Some(specs)) = (paths, specs)
        && specs > paths
    {
        return Err(Error::new(format!(
            "is a malformed usdc file: its SPECS section declares {specs} specs for {paths} paths (one spec per path at most)"
        )));
    }
    if let (Some(tokens_at), Some(paths_at)) = (tokens_at, paths_at) {
        check_paths(bytes, tokens_at, paths_at)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::crate_values::MAX_DEPTH;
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

    /// PATHS (10 paths) at 96 and SPECS (`specs` specs) at 160, each 64 bytes with empty
    /// blocks, listed in a table of contents at 240.
    fn paths_and_specs(specs: u64) -> Vec<u8> {
        let mut b = vec![0u8; 320];
        b[..8].copy_from_slice(b"PXR-USDC");
        b[8..11].copy_from_slice(&[0, 8, 0]);
        b[16..24].copy_from_slice(&240u64.to_le_bytes());
        b[96..104].copy_from_slice(&10u64.to_le_bytes());
        b[104..112].copy_from_slice(&10u64.to_le_bytes());
        b[160..168].copy_from_slice(&specs.to_le_bytes());
        b[240..248].copy_from_slice(&2u64.to_le_bytes());
        for (i, (name, start)) in [(&b"PATHS"[..], 96u64), (&b"SPECS"[..], 160)].into_iter().enumerate() {
            let at = 248 + 32 * i;
            b[at..at + name.len()].copy_from_slice(name);
            b[at + 16..at + 24].copy_from_slice(&start.to_le_bytes());
            b[at + 24..at + 32].copy_from_slice(&64u64.to_le_bytes());
        }
        b
    }

    /// A SPECS section of `size` bytes at 96 declaring `specs` specs (empty blocks), alone
    /// in the table of contents after it.
    fn big_specs(specs: u64, size: usize) -> Vec<u8> {
        let toc = 96 + size;
        let mut b = vec![0u8; toc + 8 + 32];
        b[..8].copy_from_slice(b"PXR-USDC");
        b[8..11].copy_from_slice(&[0, 8, 0]);
        b[16..24].copy_from_slice(&(toc as u64).to_le_bytes());
        b[96..104].copy_from_slice(&specs.to_le_bytes());
        b[toc..toc + 8].copy_from_slice(&1u64.to_le_bytes());
        b[toc + 8..toc + 13].copy_from_slice(b"SPECS");
        b[toc + 24..toc + 32].copy_from_slice(&96u64.to_le_bytes());
        b[toc + 32..toc + 40].copy_from_slice(&(size as u64).to_le_bytes());
        b
    }

    #[test]
    fn sections_that_would_decode_past_the_budget_are_refused() {
        // A 2 MiB file may decode to 128 MiB: 2M specs of 64 bytes. Its 2 MiB SPECS section
        // would hold 2^27 elements by the per-byte bound alone.
        let size = 2 << 20;
        if let Err(e) = check_crate(&big_specs(2 << 20, size)) {
            panic!("{e}");
        }
        let e = check_crate(&big_specs(3 << 20, size)).unwrap_err();
        assert!(e.message.contains("section SPECS declares 3145728 elements, more than a file of"), "{e}");
    }

    #[test]
    fn more_specs_than_paths_are_refused() {
        assert!(check_crate(&paths_and_specs(10)).is_ok());
        let e = check_crate(&paths_and_specs(11)).unwrap_err();
        assert!(e.message.contains("declares 11 specs for 10 paths"), "{e}");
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

    // Value representation flags and openusd's `usdc::layout::Type` numbers.
    const ARRAY: u64 = 1 << 63;
    const INLINED: u64 = 1 << 62;
    const DOUBLE: u8 = 9;
    const VEC3F: u8 = 24;
    const DICTIONARY: u8 = 31;
    const TOKEN_LIST_OP: u8 = 32;
    const REFERENCE_LIST_OP: u8 = 35;
    const TIME_SAMPLES: u8 = 46;

    fn rep(ty: u8, payload: u64, flags: u64) -> u64 {
        flags | (u64::from(ty) << 48) | payload
    }

    /// Values laid out from byte 88 of a crate file on (right after its header).
    #[derive(Default)]
    struct Values(Vec<u8>);

    impl Values {
        /// The file offset the next bytes go to.
        fn at(&self) -> u64 {
            88 + self.0.len() as u64
        }
        fn put(&mut self, bytes: &[u8]) -> u64 {
            let at = self.at();
            self.0.extend_from_slice(bytes);
            at
        }
        fn u64s(&mut self, words: &[u64]) -> u64 {
            let at = self.at();
            for w in words {
                self.put(&w.to_le_bytes());
            }
            at
        }
        /// An array of `count` elements of `size` bytes (zeros), at most `have` of them written.
        fn array(&mut self, count: u64, size: usize, have: usize) -> u64 {
            let at = self.u64s(&[count]);
            self.put(&vec![0; size * have]);
            at
        }
        /// Time samples: the times (a double array of `times` entries), then `samples`
        /// declared, `reps` written.
        fn time_samples(&mut self, times: u64, samples: u64, reps: &[u64]) -> u64 {
            let times_array = self.array(times, 8, times as usize);
            let at = self.u64s(&[8, rep(DOUBLE, times_array, ARRAY), 8, samples]);
            self.u64s(reps);
            at
        }
        /// A dictionary of one entry per rep (string index 0, the rep right after its jump).
        fn dictionary(&mut self, count: u64, reps: &[u64]) -> u64 {
            let at = self.u64s(&[count]);
            for r in reps {
                self.put(&0u32.to_le_bytes());
                self.u64s(&[8, *r]);
            }
            at
        }
    }

    /// A crate file (version 0.8.0) of `values`, then a FIELDS section naming `reps`, then
    /// its table of contents.
    fn fields_file(values: &Values, reps: &[u64]) -> Vec<u8> {
        let mut b = vec![0u8; 88];
        b[..8].copy_from_slice(b"PXR-USDC");
        b[8..11].copy_from_slice(&[0, 8, 0]);
        b.extend_from_slice(&values.0);
        let start = b.len() as u64;
        let raw: Vec<u8> = reps.iter().flat_map(|r| r.to_le_bytes()).collect();
        let lz4 = lz4_flex::compress(&raw);
        for w in [reps.len() as u64, 0, lz4.len() as u64 + 1] {
            b.extend_from_slice(&w.to_le_bytes());
        }
        b.push(0);
        b.extend_from_slice(&lz4);
        let (size, toc) = (b.len() as u64 - start, b.len() as u64);
        b[16..24].copy_from_slice(&toc.to_le_bytes());
        b.extend_from_slice(&1u64.to_le_bytes());
        b.extend_from_slice(b"FIELDS\0\0\0\0\0\0\0\0\0\0");
        b.extend_from_slice(&start.to_le_bytes());
        b.extend_from_slice(&size.to_le_bytes());
        b
    }

    fn refusal(values: &Values, reps: &[u64]) -> String {
        check_crate(&fields_file(values, reps)).unwrap_err().message
    }

    #[test]
    fn well_formed_values_pass() {
        let mut v = Values::default();
        let points = v.array(3, 12, 3);
        let samples = v.time_samples(2, 2, &[rep(VEC3F, points, ARRAY), rep(VEC3F, points, ARRAY)]);
        let inner = v.dictionary(1, &[rep(1, 1, INLINED)]);
        let outer = v.dictionary(2, &[rep(DICTIONARY, inner, 0), rep(TIME_SAMPLES, samples, 0)]);
        // A token list op: explicit items (3 tokens) and deleted items (none).
        let list = v.put(&[0b1011]);
        v.u64s(&[3]);
        v.put(&[0; 12]);
        v.u64s(&[0]);
        let fields = [
            rep(VEC3F, points, ARRAY),
            rep(VEC3F, 0, ARRAY),
            // An empty string array, as usd-core writes one: payload 0.
            rep(10, 0, ARRAY),
            rep(TIME_SAMPLES, samples, 0),
            rep(DICTIONARY, outer, 0),
            rep(TOKEN_LIST_OP, list, 0),
        ];
        assert!(check_crate(&fields_file(&v, &fields)).is_ok());
        // The same file with a field past the end: openusd's own (clean) error there.
        let past = rep(TIME_SAMPLES, 1 << 40, 0);
        assert!(check_crate(&fields_file(&v, &[fields[3], past])).is_ok());
    }

    #[test]
    fn a_huge_time_sample_count_is_refused() {
        let mut v = Values::default();
        let samples = v.time_samples(2, 1 << 40, &[rep(1, 1, INLINED), rep(1, 0, INLINED)]);
        let e = refusal(&v, &[rep(TIME_SAMPLES, samples, 0)]);
        assert!(
            e.contains(&format!("a time-samples value at byte {samples} declares 1099511627776 samples (at most")),
            "{e}"
        );
    }

    #[test]
    fn a_huge_array_inside_time_samples_is_refused() {
        let mut v = Values::default();
        let good = v.array(2, 12, 2);
        let huge = v.array(1 << 40, 12, 1);
        let samples = v.time_samples(2, 2, &[rep(VEC3F, good, ARRAY), rep(VEC3F, huge, ARRAY)]);
        let e = refusal(&v, &[rep(TIME_SAMPLES, samples, 0)]);
        assert!(e.contains(&format!("an array value at byte {huge} declares 1099511627776 elements")), "{e}");
    }

    #[test]
    fn a_huge_dictionary_is_refused() {
        let mut v = Values::default();
        let dict = v.dictionary(1 << 40, &[rep(1, 1, INLINED)]);
        let e = refusal(&v, &[rep(DICTIONARY, dict, 0)]);
        assert!(e.contains(&format!("a dictionary at byte {dict} declares 1099511627776 entries (at most")), "{e}");
    }

    /// A chain of `n` dictionaries, each the one entry of the one before.
    fn nested(n: u32) -> (Values, u64) {
        let mut v = Values::default();
        let mut inner = rep(1, 1, INLINED);
        for _ in 0..n {
            inner = rep(DICTIONARY, v.dictionary(1, &[inner]), 0);
        }
        (v, inner)
    }

    #[test]
    fn dictionaries_nested_deeper_than_the_limit_are_refused() {
        // The innermost value (a bool) is inside `n` dictionaries.
        let (v, top) = nested(MAX_DEPTH);
        assert!(check_crate(&fields_file(&v, &[top])).is_ok());
        let (v, top) = nested(MAX_DEPTH + 1);
        let e = refusal(&v, &[top]);
        assert!(e.contains("is nested more than 32 deep"), "{e}");
    }

    #[test]
    fn time_samples_that_hold_themselves_are_refused() {
        let mut v = Values::default();
        let times = v.array(1, 8, 1);
        // Jump 8 to the times, jump 8 to the count, one sample: this very value.
        let at = v.at();
        v.u64s(&[8, rep(DOUBLE, times, ARRAY), 8, 1, rep(TIME_SAMPLES, at, 0)]);
        let e = refusal(&v, &[rep(TIME_SAMPLES, at, 0)]);
        // The 33rd time-samples value reads its times 33 deep: those are refused.
        assert!(e.contains(&format!("a value at byte {times} is nested more than 32 deep")), "{e}");
    }

    #[test]
    fn a_huge_list_op_is_refused() {
        let mut v = Values::default();
        // Added items (bit 2): 2^40 tokens.
        let list = v.put(&[0b100]);
        v.u64s(&[1 << 40, 0]);
        let e = refusal(&v, &[rep(TOKEN_LIST_OP, list, 0)]);
        assert!(e.contains(&format!("a list op at byte {list} declares 1099511627776 items (at most")), "{e}");
        let mut v = Values::default();
        let list = v.put(&[0b10]);
        v.u64s(&[1 << 40]);
        let e = refusal(&v, &[rep(REFERENCE_LIST_OP, list, 0)]);
        assert!(e.contains(&format!("a list op at byte {list} declares 1099511627776 references (at most")), "{e}");
    }

    #[test]
    fn values_that_share_data_are_bounded() {
        // 2000 samples, each the same dictionary of 2000 entries: 4 million visits.
        let mut v = Values::default();
        let dict = v.dictionary(2000, &vec![rep(1, 1, INLINED); 2000]);
        let samples = v.time_samples(2000, 2000, &vec![rep(DICTIONARY, dict, 0); 2000]);
        let e = refusal(&v, &[rep(TIME_SAMPLES, samples, 0)]);
        assert!(e.contains("visits more than"), "{e}");
        // 20000 samples of one 100 KB array: 2 GB decoded.
        let mut v = Values::default();
        let big = v.array(100_000 / 12, 12, 100_000 / 12);
        let samples = v.time_samples(20_000, 20_000, &vec![rep(VEC3F, big, ARRAY); 20_000]);
        let e = refusal(&v, &[rep(TIME_SAMPLES, samples, 0)]);
        assert!(e.contains("decode to more than 1073741824 bytes"), "{e}");
    }
}
