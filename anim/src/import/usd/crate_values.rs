//! Every value representation a crate file's FIELDS section names, walked the way openusd
//! 0.6.0 reads it (`usdc/reader.rs`, `CrateFile::value`), before openusd does.
//!
//! openusd reads a value's counts from the file and allocates them before it reads the data:
//! `read_vec(count)` is `vec![T::default(); count]`; references, payloads and relocates get
//! `Vec::with_capacity(count)`; a compressed block gets a buffer of its declared size. And it
//! recurses without a bound: a dictionary's entries are values (`read_custom_data` ->
//! `value` -> `read_custom_data`), so are a time-samples value's times and samples, and a
//! reference's customData is a dictionary. A count of 2^40 aborts the process (an allocation
//! failure is not a panic), and so does a dictionary nested a million deep, or one that holds
//! itself (a stack overflow): `catch_unwind` can turn neither into an error.
//!
//! So each value is walked here as openusd would read it (a value representation: bit 63
//! array, bit 62 inlined, bit 61 compressed, bits 48..56 the type of openusd's
//! `usdc/layout.rs` `Type`, the low 48 bits the payload, a file offset unless inlined):
//! * every count against the bytes that must hold what it counts: uncompressed elements
//!   `count * size <= bytes left in the file`, integer-coded (compressed) arrays at most
//!   `MAX_EXPANSION` elements per byte left and their LZ4 block inside the file, a
//!   dictionary at most one entry per 12 bytes left, a reference list one per 32;
//! * nesting: values reached through other values at most [`MAX_DEPTH`] deep, which also
//!   catches a dictionary or time-samples value that holds itself;
//! * the whole walk: at most two visits (a value, a dictionary entry, a reference) per byte
//!   of the file plus 4096, and at most `max(1 GiB, 16 * file size)` bytes decoded in all, so
//!   values that share their data (a sample per frame pointing at one array, a dictionary
//!   entry that jumps back to itself) cannot make openusd's reading, or this walk, grow out
//!   of proportion to the file.
//!
//! Where openusd stops reading a value with an error (a read past the end, a seek before the
//! start, a type or flag it refuses, a count that disagrees with the times), the walk of that
//! value stops too: nothing after that point is read. That is the only shortcut: a walk that
//! passes means no read openusd makes for these values can allocate more than the file holds.

use crate::error::{Error, Result};

/// Elements one byte of a section or a compressed array may decode to, at most: LZ4 expands
/// at most 255 times, and the integer coding packs up to four small integers per byte
/// (`crate_check`'s section counts use the same bound).
pub(super) const MAX_EXPANSION: u64 = 1024;
/// The most elements any table or compressed array may have.
pub(super) const MAX_ELEMENTS: u64 = 1 << 27;

/// The little-endian u64 at `at`, if it is inside `b`.
pub(super) fn u64_at(b: &[u8], at: u64) -> Option<u64> {
    let at = usize::try_from(at).ok()?;
    Some(u64::from_le_bytes(b.get(at..at.checked_add(8)?)?.try_into().ok()?))
}

/// How deep values may nest inside values (a file's customData rarely nests more than 3).
pub(super) const MAX_DEPTH: u32 = 32;

const PAYLOAD: u64 = (1 << 48) - 1;

// openusd's `usdc::layout::Type` numbers this walk tells apart (the list ops are 32 to 39,
// 54 and 55).
const DOUBLE: u8 = 9;
const DICTIONARY: u8 = 31;
const TOKEN_LIST_OP: u8 = 32;
const REFERENCE_LIST_OP: u8 = 35;
const INT64_LIST_OP: u8 = 37;
const UINT64_LIST_OP: u8 = 39;
const PATH_VECTOR: u8 = 40;
const TOKEN_VECTOR: u8 = 41;
const VARIANT_SELECTION_MAP: u8 = 45;
const TIME_SAMPLES: u8 = 46;
const DOUBLE_VECTOR: u8 = 48;
const LAYER_OFFSET_VECTOR: u8 = 49;
const STRING_VECTOR: u8 = 50;
const UNREGISTERED_VALUE_LIST_OP: u8 = 54;
const PAYLOAD_LIST_OP: u8 = 55;
const RELOCATES: u8 = 58;

/// Why a walk ends early.
enum Halt {
    /// openusd stops here with an error of its own; it reads no more of this value.
    Stop,
    /// What openusd would do here aborts the process (the message, without the prefix).
    Bad(String),
}

type Walk<T = ()> = std::result::Result<T, Halt>;

fn bad<T>(what: String) -> Walk<T> {
    Err(Halt::Bad(what))
}

/// How openusd reads the elements of an array of one type (`value`'s `is_array` arms).
#[derive(Clone, Copy)]
enum Elements {
    /// `read_vec_array`, `read_gf_array` and token arrays: never compressed, this many bytes each.
    Plain(u64),
    /// `read_ints`: integer-coded when the compressed bit is set (from crate version 0.5).
    Ints(u64),
    /// `read_floats`: integer-coded or a lookup table when compressed (from 0.6); refused inlined.
    Floats(u64),
    /// String, asset path and path expression arrays: `read_string_vec` at the payload, a u64
    /// count then u32 string indices, in every version.
    Strings,
}

fn array_elements(ty: u8) -> Option<Elements> {
    use Elements::{Floats, Ints, Plain, Strings};
    Some(match ty {
        1 | 2 => Plain(1),
        3 | 4 => Ints(4),
        5 | 6 => Ints(8),
        7 => Floats(2),
        8 => Floats(4),
        9 | 56 => Floats(8),
        10 | 12 | 57 => Strings,
        11 | 21 => Plain(4),
        25 => Plain(6),
        18 | 20 | 22 | 29 => Plain(8),
        24 | 26 => Plain(12),
        17 | 19 | 28 | 30 => Plain(16),
        23 => Plain(24),
        13 | 16 | 27 => Plain(32),
        14 => Plain(72),
        15 => Plain(128),
        _ => return None,
    })
}

/// The walk of one file's values (see the module docs); its budgets span all of them.
pub(super) struct Walker<'a> {
    bytes: &'a [u8],
    version: (u8, u8),
    visits_left: u64,
    decoded_left: u64,
}

impl<'a> Walker<'a> {
    pub(super) fn new(bytes: &'a [u8], version: (u8, u8)) -> Self {
        let len = bytes.len() as u64;
        Walker { bytes, version, visits_left: Self::visits(len), decoded_left: Self::decoded(len) }
    }

    fn visits(len: u64) -> u64 {
        len.saturating_mul(2).saturating_add(4096)
    }

    fn decoded(len: u64) -> u64 {
        len.saturating_mul(16).max(1 << 30)
    }

    /// Checks one value representation of the FIELDS section.
    pub(super) fn check_field(&mut self, rep: u64) -> Result<()> {
        match self.value(rep, 0) {
            Ok(_) | Err(Halt::Stop) => Ok(()),
            Err(Halt::Bad(what)) => Err(Error::new(format!("is a malformed usdc file: {what}"))),
        }
    }

    fn len(&self) -> u64 {
        self.bytes.len() as u64
    }

    fn read<const N: usize>(&self, at: u64) -> Walk<[u8; N]> {
        let at = usize::try_from(at).map_err(|_| Halt::Stop)?;
        let bytes = at.checked_add(N).and_then(|end| self.bytes.get(at..end)).ok_or(Halt::Stop)?;
        bytes.try_into().map_err(|_| Halt::Stop)
    }

    fn u32_at(&self, at: u64) -> Walk<u64> {
        Ok(u64::from(u32::from_le_bytes(self.read(at)?)))
    }

    fn u64_at(&self, at: u64) -> Walk<u64> {
        Ok(u64::from_le_bytes(self.read(at)?))
    }

    /// openusd's `apply_recursive_offset`: an i64 at `at`, relative to `at`.
    fn jump(&self, at: u64) -> Walk<u64> {
        let by = i64::from_le_bytes(self.read(at)?);
        at.checked_add_signed(by).ok_or(Halt::Stop)
    }

    fn visit(&mut self) -> Walk {
        if self.visits_left == 0 {
            let most = Self::visits(self.len());
            return bad(format!("reading its values visits more than {most} values (its values share or repeat data)"));
        }
        self.visits_left -= 1;
        Ok(())
    }

    fn decode(&mut self, bytes: u64) -> Walk {
        if bytes > self.decoded_left {
            let most = Self::decoded(self.len());
            return bad(format!("its values decode to more than {most} bytes (its values share or repeat data)"));
        }
        self.decoded_left -= bytes;
        Ok(())
    }

    /// `count` elements of `size` bytes each, read from `from` on (openusd's `read_vec`): they
    /// must be inside the file.
    fn elements(&mut self, what: &str, at: u64, count: u64, (size, unit): (u64, &str), from: u64) -> Walk {
        let left = self.len().saturating_sub(from);
        match count.checked_mul(size) {
            Some(n) if n <= left => self.decode(n),
            _ => bad(format!("{what} at byte {at} declares {count} {unit} (at most {})", left / size)),
        }
    }

    /// A u64 count at `pos`, then that many elements (`read_indexed_vec`, `read_pod_vec`);
    /// returns where they end.
    fn counted(&mut self, what: &str, at: u64, pos: u64, element: (u64, &str)) -> Walk<u64> {
        let count = self.u64_at(pos)?;
        self.elements(what, at, count, element, pos + 8)?;
        Ok(pos + 8 + count * element.0)
    }

    /// One value, as openusd's `value` reads it; returns its element count if an array.
    fn value(&mut self, rep: u64, depth: u32) -> Walk<u64> {
        let at = rep & PAYLOAD;
        if depth > MAX_DEPTH {
            return bad(format!(
                "a value at byte {at} is nested more than {MAX_DEPTH} deep (inside dictionaries, time samples or references)"
            ));
        }
        self.visit()?;
        let (array, inlined, compressed) = (rep >> 63 == 1, (rep >> 62) & 1 == 1, (rep >> 61) & 1 == 1);
        let ty = ((rep >> 48) & 0xff) as u8;
        if array && let Some(elements) = array_elements(ty) {
            return self.array(elements, at, inlined, compressed);
        }
        let vector = (4, "elements");
        let none = |_| 0;
        match ty {
            DICTIONARY if inlined => Ok(0),
            DICTIONARY if compressed || array => Err(Halt::Stop),
            DICTIONARY => self.dictionary(at, depth).map(none),
            TIME_SAMPLES if inlined || compressed => Err(Halt::Stop),
            TIME_SAMPLES => self.time_samples(at, depth).map(|()| 0),
            DOUBLE_VECTOR => self.array(Elements::Floats(8), at, inlined, compressed),
            TOKEN_VECTOR | PATH_VECTOR | STRING_VECTOR | RELOCATES if inlined => Err(Halt::Stop),
            TOKEN_VECTOR | PATH_VECTOR | STRING_VECTOR => self.counted("a vector value", at, at, vector).map(none),
            RELOCATES => self.counted("a relocates value", at, at, (8, "relocations")).map(none),
            LAYER_OFFSET_VECTOR | VARIANT_SELECTION_MAP if inlined || array || compressed => Err(Halt::Stop),
            LAYER_OFFSET_VECTOR => self.counted("a layer offset vector", at, at, (16, "offsets")).map(none),
            VARIANT_SELECTION_MAP => self.counted("a variant selection map", at, at, (8, "selections")).map(none),
            TOKEN_LIST_OP..=UINT64_LIST_OP | UNREGISTERED_VALUE_LIST_OP if inlined => Err(Halt::Stop),
            TOKEN_LIST_OP..=UINT64_LIST_OP | UNREGISTERED_VALUE_LIST_OP | PAYLOAD_LIST_OP => {
                self.list_op(ty, at, depth).map(|()| 0)
            }
            // Scalars (inlined, or a fixed-size value at the payload), Specifier, Permission,
            // Variability, Payload (two indices and a layer offset), ValueBlock, Value,
            // UnregisteredValue: nothing counted. Types openusd does not know it refuses.
            _ => Ok(0),
        }
    }

    /// An array: openusd's `unpack_array_len` (0.4: a u32 shape first; before 0.7 a u32 count,
    /// then a u64), then `read_vec`, `read_ints` or `read_floats`. Returns the element count.
    fn array(&mut self, elements: Elements, at: u64, inlined: bool, compressed: bool) -> Walk<u64> {
        let what = "an array value";
        let (size, coded) = match elements {
            Elements::Strings => {
                // Payload 0 is an empty array (usd-core writes them so); openusd reads the
                // file's magic as the count there, 0x4344_5355_2D52_5850 u32s, more bytes than
                // a usize holds: a capacity-overflow panic (caught), not an allocation.
                if at == 0 {
                    return Ok(0);
                }
                let count = self.u64_at(at)?;
                self.elements(what, at, count, (4, "elements"), at + 8)?;
                return Ok(count);
            }
            Elements::Floats(_) if inlined => return Err(Halt::Stop),
            Elements::Plain(size) => (size, false),
            Elements::Ints(size) => (size, compressed && self.version >= (0, 5)),
            Elements::Floats(size) => (size, compressed && self.version >= (0, 6)),
        };
        if at == 0 {
            return Ok(0);
        }
        let mut pos = if self.version < (0, 5) { at + 4 } else { at };
        let count = if self.version < (0, 7) {
            pos += 4;
            self.u32_at(pos - 4)?
        } else {
            pos += 8;
            self.u64_at(pos - 8)?
        };
        if !coded || count < 4 {
            self.elements(what, at, count, (size, "elements"), pos)?;
            return Ok(count);
        }
        let most = self.len().saturating_sub(pos).saturating_mul(MAX_EXPANSION).min(MAX_ELEMENTS);
        if count > most {
            return bad(format!("{what} at byte {at} declares {count} elements (at most {most})"));
        }
        self.decode(count * size)?;
        if let Elements::Floats(_) = elements {
            match self.read::<1>(pos)?[0] {
                b'i' => pos += 1,
                b't' => {
                    let table = self.u32_at(pos + 1)?;
                    self.elements("an array value's lookup table", at, table, (size, "entries"), pos + 5)?;
                    pos += 5 + table * size;
                }
                _ => return Err(Halt::Stop),
            }
        }
        // `read_encoded_ints`: a u64 compressed size, the LZ4 block read whole into a buffer
        // of that size, decompressed into one of `encoded_buffer_size::<u32>(count)`.
        let block = self.u64_at(pos)?;
        let left = self.len() - (pos + 8);
        if block > left {
            return bad(format!("{what} at byte {at} declares a compressed block of {block} bytes with {left} left"));
        }
        self.decode(block + 4 + count.div_ceil(4) + 4 * count)?;
        Ok(count)
    }

    /// A dictionary at `start` (`read_custom_data`): a u64 count, then per entry a u32 string
    /// index and an i64 jump to the entry's value representation; the next entry follows
    /// that representation. Returns where the last one ends.
    fn dictionary(&mut self, start: u64, depth: u32) -> Walk<u64> {
        let count = self.u64_at(start)?;
        let mut pos = start + 8;
        let most = (self.len() - pos) / 12;
        if count > most {
            return bad(format!("a dictionary at byte {start} declares {count} entries (at most {most})"));
        }
        for _ in 0..count {
            self.visit()?;
            let rep_at = self.jump(pos + 4)?;
            let rep = self.u64_at(rep_at)?;
            let ty = (rep >> 48) & 0xff;
            if ty == 0 || ty > u64::from(RELOCATES) {
                return Err(Halt::Stop);
            }
            self.value(rep, depth + 1)?;
            pos = rep_at + 8;
        }
        Ok(pos)
    }

    /// Time samples at `at`: an i64 jump to the times' representation (a double array or
    /// DoubleVector), after it another jump to a u64 count and that many representations.
    fn time_samples(&mut self, at: u64, depth: u32) -> Walk {
        let times_at = self.jump(at)?;
        let times = self.u64_at(times_at)?;
        let ty = ((times >> 48) & 0xff) as u8;
        if !(ty == DOUBLE_VECTOR || (ty == DOUBLE && times >> 63 == 1)) {
            return Err(Halt::Stop);
        }
        let n = self.value(times, depth + 1)?;
        let reps_at = self.jump(times_at + 8)?;
        let count = self.u64_at(reps_at)?;
        self.elements("a time-samples value", at, count, (8, "samples"), reps_at + 8)?;
        if count != n {
            return Err(Halt::Stop);
        }
        for i in 0..count {
            let rep = self.u64_at(reps_at + 8 + 8 * i)?;
            self.value(rep, depth + 1)?;
        }
        Ok(())
    }

    /// A list op at `at` (`read_list_op`): a header byte, then one list per flag set, in
    /// openusd's order: explicit, added, prepended, appended, deleted, ordered.
    fn list_op(&mut self, ty: u8, at: u64, depth: u32) -> Walk {
        let header = self.read::<1>(at)?[0];
        let mut pos = at + 1;
        for bit in [1, 2, 5, 6, 3, 4] {
            if header & (1 << bit) != 0 {
                pos = self.list(ty, at, pos, depth)?;
            }
        }
        Ok(())
    }

    /// One list of a list op, at `pos`; returns where it ends.
    fn list(&mut self, ty: u8, at: u64, pos: u64, depth: u32) -> Walk<u64> {
        let what = "a list op";
        match ty {
            INT64_LIST_OP | UINT64_LIST_OP => self.counted(what, at, pos, (8, "items")),
            REFERENCE_LIST_OP => {
                // Each reference: string and path indices, a layer offset (two f64), then
                // its customData dictionary (at least its count).
                let count = self.u64_at(pos)?;
                self.elements(what, at, count, (32, "references"), pos + 8)?;
                let mut pos = pos + 8;
                for _ in 0..count {
                    self.visit()?;
                    pos = self.dictionary(pos + 24, depth)?;
                }
                Ok(pos)
            }
            PAYLOAD_LIST_OP => {
                // Each payload: string and path indices, from 0.8 a layer offset.
                let size = if self.version >= (0, 8) { 24 } else { 8 };
                self.counted(what, at, pos, (size, "payloads"))
            }
            // Token, string, path and unregistered-value lists (u32 indices), int and uint lists.
            _ => self.counted(what, at, pos, (4, "items")),
        }
    }
}
