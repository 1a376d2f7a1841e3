//! A crate file's path tree (its PATHS section, with the TOKENS it names), walked the way
//! openusd 0.6.0 builds its paths (`usdc/reader.rs`: `read_compressed_paths`,
//! `build_compressed_paths`), before openusd does.
//!
//! openusd makes every path a `String`, its parent's text and the element's token, and
//! trusts both the tree's shape and the tokens' text:
//! * a prim or property name holding a `}` gives a path whose parent, by openusd's own
//!   `Path::parent`, is itself (`/A}` ends like a variant selection but has no `{`), so
//!   composition's ancestor walk (`pcp::instancing`'s `effective_path` ->
//!   `enclosing_instance` -> `is_instance` -> `effective_path`) recurses until the stack
//!   overflows, an abort. One corrupt byte of the TOKENS section (`RiggedSimple` ->
//!   `RiggedSi}ple`) did that;
//! * the jumps that shape the tree can send the walk over the same entries again (an entry
//!   with both a child and a sibling at the next entry doubles the walk at each step), in
//!   time exponential in the table's length;
//! * a chain of N nested prims costs N^2 / 2 bytes of path text, and openusd's
//!   `vec![Path::default(); path_count]` 24 bytes per declared path, from a section that
//!   integer coding and LZ4 shrink to a few bytes.
//!
//! So the tree is walked here over the decoded tables in openusd's order: each entry at
//! most once, no prim or property name with a `}` (a variant selection, `{set=sel}`, is
//! the one element that may hold one), and at most `max(64 MiB, 64 * file size)` bytes of
//! paths in all. Where openusd fails itself (a table that does not decode, an index past a
//! table's end, a panic that is caught), the walk stops and leaves the error to it.

use super::crate_values::u64_at;
use crate::error::{Error, Result};

/// An LZ4 block as openusd's `read_compressed` reads it at `at`: a u64 size, then a chunk
/// count byte (0: one block; openusd `todo!()`s on others), then the block, decompressed
/// into at most `most` bytes. Returns the bytes and where the block ends.
fn block(bytes: &[u8], at: u64, most: u64) -> Option<(Vec<u8>, u64)> {
    let size = u64_at(bytes, at)?;
    let from = usize::try_from(at + 8).ok()?;
    let data = bytes.get(from..from.checked_add(usize::try_from(size).ok()?)?)?;
    let Some((&0, lz4)) = data.split_first() else { return None };
    // LZ4 expands at most 255 times, so this bounds the buffer by the block, not the count.
    let cap = most.min(lz4.len() as u64 * 256 + 64);
    let mut out = vec![0u8; usize::try_from(cap).ok()?];
    let n = lz4_flex::decompress_into(lz4, &mut out).ok()?;
    out.truncate(n);
    Some((out, at + 8 + size))
}

/// Pixar's integer coding (openusd's `coding::decode_ints` for 32-bit integers): a common
/// i32, two bits per integer saying how its delta from the previous one is stored (the
/// common value, an i8, an i16, an i32), then the deltas.
fn decode_ints(data: &[u8], count: usize) -> Option<Vec<i32>> {
    let common = i32::from_le_bytes(data.get(..4)?.try_into().ok()?);
    let codes = data.get(4..4 + count.div_ceil(4))?;
    let mut at = 4 + codes.len();
    let (mut prev, mut out) = (0i32, Vec::with_capacity(count.min(4 * codes.len())));
    for i in 0..count {
        let code = (codes[i / 4] >> (2 * (i % 4))) & 3;
        let width = [0, 1, 2, 4][usize::from(code)];
        let delta = data.get(at..at + width)?;
        at += width;
        prev = prev.wrapping_add(match delta {
            [] => common,
            [a] => i32::from(*a as i8),
            [a, b] => i32::from(i16::from_le_bytes([*a, *b])),
            _ => i32::from_le_bytes(delta.try_into().ok()?),
        });
        out.push(prev);
    }
    Some(out)
}

/// The TOKENS section at `at` (a count, the text's size, the text's block: tokens each
/// ending in a NUL), as openusd splits it; `None` where openusd refuses it itself.
pub(super) fn tokens(bytes: &[u8], at: u64) -> Option<Vec<Vec<u8>>> {
    let size = u64_at(bytes, at + 8)?;
    let (text, _) = block(bytes, at + 16, size)?;
    if text.len() as u64 != size {
        return None;
    }
    match text.split_last() {
        None => Some(Vec::new()),
        Some((0, text)) => Some(text.split(|&c| c == 0).map(<[u8]>::to_vec).collect()),
        Some(_) => None,
    }
}

/// Checks the path tree of a crate file whose sections `check_crate` has checked, given
/// where its TOKENS and PATHS sections start (see the module docs).
pub(super) fn check_paths(bytes: &[u8], tokens_at: u64, paths_at: u64) -> Result<()> {
    let bad = |what: String| Error::new(format!("is a malformed usdc file: {what}"));
    let budget = (bytes.len() as u64).saturating_mul(64).max(64 << 20);
    let (Some(path_count), Some(count)) = (u64_at(bytes, paths_at), u64_at(bytes, paths_at + 8)) else {
        return Ok(());
    };
    for (n, what) in [(path_count, "paths"), (count, "encoded paths")] {
        if n.saturating_mul(24) > budget {
            let most = budget / 24;
            return Err(bad(format!("its PATHS section declares {n} {what} (at most {most} for its size)")));
        }
    }
    if count == 0 {
        return Ok(());
    }
    let Some(tokens) = tokens(bytes, tokens_at) else { return Ok(()) };
    // `read_encoded_ints`: each table decompressed into `encoded_buffer_size::<u32>(count)`.
    let most = 4 + count.div_ceil(4) + 4 * count;
    let mut tables = Vec::new();
    let mut at = paths_at + 16;
    for _ in 0..3 {
        let Some((data, next)) = block(bytes, at, most) else { return Ok(()) };
        let Some(ints) = decode_ints(&data, count as usize) else { return Ok(()) };
        tables.push(ints);
        at = next;
    }
    let tree = Tree { indexes: &tables[0], elements: &tables[1], jumps: &tables[2], tokens: &tokens };
    tree.walk(path_count, budget).map_err(bad)
}

/// The decoded PATHS tables: per entry the path's index, its element's token (negative for
/// a property), and its jump (-1: a child next and no sibling; 0: a sibling next and no
/// child; -2: neither; n > 0: a child next, and a sibling n entries on).
struct Tree<'a> {
    indexes: &'a [i32],
    elements: &'a [i32],
    jumps: &'a [i32],
    tokens: &'a [Vec<u8>],
}

impl Tree<'_> {
    /// openusd's `build_compressed_paths`, tracking only each path's length (0: the empty
    /// path openusd starts from); the paths' bytes in all, with 24 per declared path, at
    /// most `budget`.
    fn walk(&self, path_count: u64, budget: u64) -> std::result::Result<(), String> {
        let mut lengths = vec![0u64; path_count as usize];
        let mut spent = path_count * 24;
        let mut visits = 0usize;
        let mut pending = vec![(0usize, 0u64)];
        while let Some((mut next, mut parent)) = pending.pop() {
            loop {
                let index = next;
                next += 1;
                // Past a table's end or a token's: openusd panics there (caught).
                let (Some(&jump), Some(&element), Some(&slot)) =
                    (self.jumps.get(index), self.elements.get(index), self.indexes.get(index))
                else {
                    return Ok(());
                };
                visits += 1;
                if visits > self.jumps.len() {
                    return Err(format!("its path tree reaches entry {index} more than once (its jumps overlap)"));
                }
                // openusd reads the path indices as u32.
                let slot = slot as u32 as usize;
                let length = if parent == 0 {
                    // The root, "/", stored at `index` itself.
                    let Some(l) = lengths.get_mut(index) else { return Ok(()) };
                    *l = 1;
                    parent = 1;
                    1
                } else {
                    let Some(token) = self.tokens.get(element.unsigned_abs() as usize) else { return Ok(()) };
                    let variant = element >= 0 && token.first() == Some(&b'{');
                    if !variant && token.contains(&b'}') {
                        let name = String::from_utf8_lossy(token);
                        return Err(format!(
                            "path entry {index} is named '{name}'; no prim or property name holds a '}}'"
                        ));
                    }
                    let Some(l) = lengths.get_mut(slot) else { return Ok(()) };
                    *l = parent + u64::from(!variant) + token.len() as u64;
                    *l
                };
                spent += length;
                if spent > budget {
                    return Err(format!(
                        "its paths take more than {budget} bytes (a path tree {visits} entries into its table)"
                    ));
                }
                let (child, sibling) = (jump > 0 || jump == -1, jump >= 0);
                if child {
                    if sibling {
                        pending.push((index + jump as usize, parent));
                    }
                    let Some(&l) = lengths.get(slot) else { return Ok(()) };
                    parent = l;
                }
                if !child && !sibling {
                    break;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An LZ4 block as openusd reads it: its size, a chunk count of 0, the LZ4 data.
    fn block(raw: &[u8]) -> Vec<u8> {
        let lz4 = lz4_flex::compress(raw);
        let mut b = (lz4.len() as u64 + 1).to_le_bytes().to_vec();
        b.push(0);
        b.extend_from_slice(&lz4);
        b
    }

    /// Integers in Pixar's coding, every delta an i32 (code 3); padding codes 0.
    fn coded(ints: &[i32]) -> Vec<u8> {
        let mut b = 0i32.to_le_bytes().to_vec();
        b.extend(
            (0..ints.len().div_ceil(4))
                .map(|k| (0..4).filter(|i| k * 4 + i < ints.len()).fold(0u8, |c, i| c | 3 << (2 * i))),
        );
        let mut prev = 0i32;
        for &i in ints {
            b.extend_from_slice(&i.wrapping_sub(prev).to_le_bytes());
            prev = i;
        }
        b
    }

    /// TOKENS and PATHS sections (entries: path index, element token, jump), and where each
    /// starts.
    fn sections(tokens: &[&str], path_count: u64, entries: &[(i32, i32, i32)]) -> (Vec<u8>, u64, u64) {
        let text: Vec<u8> = tokens.iter().flat_map(|t| t.bytes().chain([0])).collect();
        let mut b = vec![0u8; 88];
        let tokens_at = b.len() as u64;
        b.extend_from_slice(&(tokens.len() as u64).to_le_bytes());
        b.extend_from_slice(&(text.len() as u64).to_le_bytes());
        b.extend(block(&text));
        let paths_at = b.len() as u64;
        b.extend_from_slice(&path_count.to_le_bytes());
        b.extend_from_slice(&(entries.len() as u64).to_le_bytes());
        for column in [|e: &(i32, i32, i32)| e.0, |e: &(i32, i32, i32)| e.1, |e: &(i32, i32, i32)| e.2] {
            b.extend(block(&coded(&entries.iter().map(column).collect::<Vec<_>>())));
        }
        (b, tokens_at, paths_at)
    }

    fn check(tokens: &[&str], path_count: u64, entries: &[(i32, i32, i32)]) -> Result<()> {
        let (b, t, p) = sections(tokens, path_count, entries);
        check_paths(&b, t, p)
    }

    #[test]
    fn a_well_formed_tree_passes_and_a_name_with_a_brace_is_refused() {
        // "/", "/A", "/A{v=s}", "/A{v=s}B", "/A{v=s}B.x", then "/C" as A's sibling.
        let tree = |a: &str| {
            let tokens = ["", a, "{v=s}", "B", "x", "C"];
            check(&tokens, 6, &[(0, 0, -1), (1, 1, 4), (2, 2, -1), (3, 3, -1), (4, -4, -2), (5, 5, -2)])
        };
        assert!(tree("A").is_ok());
        let e = tree("A}").unwrap_err();
        assert!(e.message.contains("path entry 1 is named 'A}'; no prim or property name holds a '}'"), "{e}");
        let e = check(&["", "A", "x}"], 3, &[(0, 0, -1), (1, 1, -1), (2, -2, -2)]).unwrap_err();
        assert!(e.message.contains("path entry 2 is named 'x}'"), "{e}");
    }

    #[test]
    fn jumps_that_revisit_entries_are_refused() {
        // Every entry but the last has a child and a sibling at the next one: openusd would
        // walk the last one 2^38 times.
        let mut entries: Vec<_> = (0..40).map(|i| (i, 1, 1)).collect();
        entries[39].2 = -2;
        let e = check(&["", "A"], 40, &entries).unwrap_err();
        assert!(e.message.contains("its path tree reaches entry 39 more than once"), "{e}");
    }

    #[test]
    fn paths_out_of_proportion_to_the_file_are_refused() {
        // A chain of 16384 nested prims: 2^27 bytes of path text from a few kilobytes.
        let n = 1 << 14;
        let mut entries: Vec<_> = (0..n).map(|i| (i, 1, -1)).collect();
        entries[n as usize - 1].2 = -2;
        let e = check(&["", "A"], n as u64, &entries).unwrap_err();
        assert!(e.message.contains("its paths take more than 67108864 bytes"), "{e}");
        let e = check(&["", "A"], 1 << 26, &entries[..2]).unwrap_err();
        assert!(e.message.contains("declares 67108864 paths (at most 2796202 for its size)"), "{e}");
        entries[3999].2 = -2;
        assert!(check(&["", "A"], n as u64, &entries[..4000]).is_ok());
    }
}
