//! A text layer's (`.usda`) prim names checked before openusd reads it.
//!
//! openusd 0.6.0 builds a prim's path from its name as written, so a name holding a path
//! delimiter (`}`, `/`, `.`, `[`, `<`) makes a path that does not say what it names: with
//! `def SkelRoot "Rigged}Simple"` its composition takes the prim for its own parent and
//! recurses until the stack overflows, which aborts the process (nothing to catch). USD
//! allows prim names that are identifiers only (`SdfPath::IsValidIdentifier`: a letter or `_`,
//! then letters, digits and `_`; UTF-8 letters since USD 24.03), so a layer naming a prim
//! otherwise is refused here, with its line. `crate_paths` does the same for crate files.
//!
//! The scan is by lines: a `def`, `over` or `class` that starts a line, an optional type
//! name, then the quoted name. Text inside a multi-line string that happens to look like a
//! prim definition is checked too; a valid name there passes, and a line that merely looks
//! like a definition with a bad name is refused (a false alarm costs a renamed doc string,
//! a miss costs the process).

use crate::error::{Error, Result};

/// Whether `name` is a USD identifier (see the module docs).
fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_alphabetic() || c == '_') && chars.all(|c| c.is_alphanumeric() || c == '_')
}

/// The prim name a line defines, when it starts a prim definition.
fn defined_name(line: &str) -> Option<&str> {
    let rest = line.trim_start();
    let keyword = ["def", "over", "class"].into_iter().find(|k| rest.starts_with(k))?;
    let rest = &rest[keyword.len()..];
    if !rest.starts_with(char::is_whitespace) {
        return None;
    }
    let open = rest.find('"')?;
    // Only a type name (or nothing) may stand between the keyword and the name.
    if !rest[..open].trim().chars().all(|c| c.is_alphanumeric() || c == '_' || c == ':') {
        return None;
    }
    let name = &rest[open + 1..];
    Some(&name[..name.find('"')?])
}

/// Checks a text layer (see the module docs).
pub(crate) fn check_text_layer(bytes: &[u8]) -> Result<()> {
    let text = String::from_utf8_lossy(bytes);
    for (i, line) in text.lines().enumerate() {
        if let Some(name) = defined_name(line)
            && !is_identifier(name)
        {
            return Err(Error::new(format!(
                "is a usda layer whose prim name '{name}' (line {}) is not a USD identifier (a letter or _, then letters, digits and _)",
                i + 1
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prim_names_must_be_identifiers() {
        let ok = "#usda 1.0\ndef SkelRoot \"Rigged_Simple\" {\n  def Xform \"Ünïcode2\" {}\n  over \"x\" {}\n}\n";
        assert!(check_text_layer(ok.as_bytes()).is_ok());
        for bad in ["Rigged}Simple", "a/b", "a.b", "9lives", "", "a[0]"] {
            let text = format!("#usda 1.0\n(\n)\n    def SkelRoot \"{bad}\" (\n    )\n");
            let e = check_text_layer(text.as_bytes()).unwrap_err();
            assert!(e.message.contains(&format!("prim name '{bad}' (line 4)")), "{bad}: {e}");
        }
        // Not definitions: a property, a string value, a keyword inside a word.
        let not_defs = "#usda 1.0\ndef Xform \"A\" {\n  string define = \"a}b\"\n  custom string d = \"def X \\\"y\\\"\"\n  defaultPrim = \"a}b\"\n}\n";
        assert!(check_text_layer(not_defs.as_bytes()).is_ok());
    }
}
