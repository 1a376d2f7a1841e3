//! The files a USD layer may read besides itself (sublayers, references, payloads, textures),
//! found without composing the stage: what the service lets an upload bring with a USD rig.
//!
//! Every asset path of a text layer is written between `@` (or `@@@` when it holds an `@`),
//! whatever it is for (USD's text format, "Asset paths"). A crate layer keeps every string,
//! asset paths among them, in its TOKENS section; those that end in a file extension USD or
//! kinetrace reads are taken. Both lists may name more than composition will open (a
//! variant not selected, a texture of an unused material): they say what an upload may hold,
//! and loading the job then says what is missing. A usdz package holds its own layers and
//! textures, so it lists none.

use super::UsdEncoding;
use super::crate_values::u64_at;
use crate::error::Result;

/// The extensions of files a layer may name that the loader reads: layers and images.
const FILE_EXTENSIONS: &[&str] =
    &["usd", "usda", "usdc", "usdz", "png", "jpg", "jpeg", "exr", "hdr", "tga", "bmp", "tif", "tiff"];

/// The relative and absolute asset paths the layer `bytes` names, in order of first
/// appearance, without duplicates (see the module docs). A crate file is checked first
/// (`crate_check`), so a malformed one is an error here too.
pub fn layer_dependencies(bytes: &[u8]) -> Result<Vec<String>> {
    let mut out: Vec<String> = Vec::new();
    let mut add = |s: String| {
        if !s.is_empty() && !out.contains(&s) {
            out.push(s);
        }
    };
    match UsdEncoding::sniff(bytes) {
        Some(UsdEncoding::Usda) => text_asset_paths(&String::from_utf8_lossy(bytes)).into_iter().for_each(&mut add),
        Some(UsdEncoding::Usdc) => {
            super::crate_check::check_crate(bytes)?;
            for token in crate_tokens(bytes) {
                let looks_like_file = token.rsplit_once('.').is_some_and(|(stem, ext)| {
                    !stem.is_empty() && FILE_EXTENSIONS.contains(&ext.to_ascii_lowercase().as_str())
                });
                if looks_like_file && !token.contains(['\n', '\0']) {
                    add(token);
                }
            }
        }
        Some(UsdEncoding::Usdz) | None => {}
    }
    Ok(out)
}

/// The `@path@` and `@@@path@@@` asset paths of a text layer, outside comments (`#` to the
/// end of the line) and strings (`"..."`, `'...'` and their triple-quoted forms), where an
/// `@` is only text.
fn text_asset_paths(text: &str) -> Vec<String> {
    let b = text.as_bytes();
    let find = |from: usize, what: &[u8]| b[from..].windows(what.len()).position(|w| w == what).map(|k| from + k);
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'#' => i = find(i, b"\n").unwrap_or(b.len()),
            q @ (b'"' | b'\'') => {
                if b[i..].starts_with(&[q; 3]) {
                    i = find(i + 3, &[q; 3]).map_or(b.len(), |e| e + 3);
                } else {
                    let mut j = i + 1;
                    while j < b.len() && b[j] != q && b[j] != b'\n' {
                        j += if b[j] == b'\\' { 2 } else { 1 };
                    }
                    i = j + 1;
                }
            }
            b'@' => {
                let delim: &[u8] = if b[i..].starts_with(b"@@@") { b"@@@" } else { b"@" };
                let start = i + delim.len();
                let Some(end) = find(start, delim) else { break };
                let path = &text[start..end];
                if !path.contains('\n') {
                    out.push(path.to_string());
                }
                i = end + delim.len();
            }
            _ => i += 1,
        }
    }
    out
}

/// Every token of a crate file, in order (empty when its TOKENS section cannot be read).
fn crate_tokens(bytes: &[u8]) -> Vec<String> {
    let Some(toc) = u64_at(bytes, 16) else { return Vec::new() };
    let count = u64_at(bytes, toc).unwrap_or(0).min(64);
    for s in 0..count {
        let at = toc + 8 + s * 32;
        let name = usize::try_from(at).ok().and_then(|a| bytes.get(a..a + 16)).unwrap_or(&[]);
        if name.starts_with(b"TOKENS\0")
            && let Some(start) = u64_at(bytes, at + 16)
        {
            return super::crate_paths::tokens(bytes, start)
                .unwrap_or_default()
                .into_iter()
                .map(|t| String::from_utf8_lossy(&t).into_owned())
                .collect();
        }
    }
    Vec::new()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_text_layer_names_its_sublayers_references_payloads_and_textures() {
        let text = r#"#usda 1.0
(
    subLayers = [@./units.usda@, @shared/base.usdc@]
)
# a comment with an e-mail, someone@example.com, is not an asset
def Xform "A" (
    prepend references = @./asset.usda@</A>
    prepend payload = @@@odd@name.usdz@@@
)
{
    asset inputs:file = @tex/skin.png@
    asset inputs:again = @./units.usda@
    string note = "not @an asset@ in a string"
    custom string doc = """three quotes, @not one either@"""
}
"#;
        assert_eq!(
            layer_dependencies(text.as_bytes()).unwrap(),
            ["./units.usda", "shared/base.usdc", "./asset.usda", "odd@name.usdz", "tex/skin.png"]
        );
        assert!(layer_dependencies(b"PK\x03\x04 a zip").unwrap().is_empty());
        assert!(layer_dependencies(b"PXR-USDC truncated").is_err());
    }
}
