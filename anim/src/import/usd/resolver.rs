//! The asset resolver openusd opens every layer through: every sublayer, reference, payload
//! and package entry must be a file inside the job's sandbox, and every byte is counted
//! against its budget.
//!
//! openusd's `DefaultResolver` reads any path on the file system (absolute paths, `..`, the
//! working directory, search paths); this one keeps its identifier rules (anchoring relative
//! paths to the layer that names them, `pkg.usdz[inner]` for package entries) and replaces
//! resolution and reading: a path resolves only when [`Sandbox::check`] accepts it, packages
//! are checked by [`package::check_package`] before openusd's zip reader sees them, and what
//! was refused is kept so the importer can name it (openusd reports an unresolved arc as a
//! composition error, or ignores it).

use std::collections::HashMap;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use openusd::ar::{self, Asset, ResolvedPath, Resolver};

use super::package;
use crate::import::Sandbox;

/// A resolver confined to a sandbox (see the module docs). Clones share their state, so
/// the importer keeps one while the stage owns another.
#[derive(Clone)]
pub(crate) struct SandboxResolver(Arc<Inner>);

struct Inner {
    sandbox: Sandbox,
    identifiers: ar::DefaultResolver,
    /// Files read so far, by canonical path (openusd opens a package once per entry).
    files: Mutex<HashMap<PathBuf, Arc<Vec<u8>>>>,
    /// Why assets were refused, for the importer's error.
    refused: Mutex<Vec<String>>,
}

impl SandboxResolver {
    /// A resolver reading through `sandbox` (a copy: its bytes read are the caller's to
    /// count, see [`bytes_read`](Self::bytes_read)).
    pub(crate) fn new(sandbox: Sandbox) -> SandboxResolver {
        SandboxResolver(Arc::new(Inner {
            sandbox,
            identifiers: ar::DefaultResolver::new(),
            files: Mutex::new(HashMap::new()),
            refused: Mutex::new(Vec::new()),
        }))
    }

    /// What was refused so far, one reason per asset.
    pub(crate) fn refused(&self) -> Vec<String> {
        self.0.refused.lock().map(|r| r.clone()).unwrap_or_default()
    }

    /// The bytes of an asset path authored in the layer `anchor` (a texture's
    /// `inputs:file`): anchored like a reference, then read like a layer.
    pub(crate) fn read_asset(&self, authored: &str, anchor: &str) -> crate::error::Result<Vec<u8>> {
        let id = self.create_identifier(authored, Some(&ResolvedPath::new(anchor)));
        let resolved = self.resolve(&id).ok_or_else(|| {
            let why = self.refused().pop().unwrap_or_else(|| format!("{id} does not exist"));
            crate::error::Error::new(format!("'{authored}' cannot be read: {why}"))
        })?;
        let mut asset = self
            .open_asset(&resolved)
            .map_err(|e| crate::error::Error::new(format!("'{authored}' cannot be read: {e}")))?;
        asset.read_all().map_err(|e| crate::error::Error::new(format!("'{authored}' cannot be read: {e}")))
    }

    fn refuse(&self, why: String) {
        tracing::debug!("USD asset refused: {why}");
        if let Ok(mut r) = self.0.refused.lock()
            && !r.contains(&why)
        {
            r.push(why);
        }
    }

    /// The bytes of a file inside the sandbox, read once; a usdz is checked on first read.
    fn file(&self, path: &Path) -> io::Result<Arc<Vec<u8>>> {
        let canonical = self.0.sandbox.check(path).map_err(|e| {
            self.refuse(e.message.clone());
            io::Error::new(io::ErrorKind::PermissionDenied, e.message)
        })?;
        if let Some(b) = self.0.files.lock().ok().and_then(|f| f.get(&canonical).cloned()) {
            return Ok(b);
        }
        let bytes = self.0.sandbox.read(&canonical).map_err(|e| {
            self.refuse(e.message.clone());
            io::Error::other(e.message)
        })?;
        if package::looks_like_usdz(&bytes) || is_usdz_name(&canonical) {
            package::check_package(&bytes).map_err(|e| {
                let why = format!("{} {}", path.display(), e.message);
                self.refuse(why.clone());
                io::Error::new(io::ErrorKind::InvalidData, why)
            })?;
        }
        let bytes = Arc::new(bytes);
        if let Ok(mut f) = self.0.files.lock() {
            f.insert(canonical, bytes.clone());
        }
        Ok(bytes)
    }
}

fn is_usdz_name(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("usdz"))
}

/// A refusal for asset paths that are URLs: the sandbox holds files only.
fn is_url(asset_path: &str) -> bool {
    asset_path.split_once("://").is_some_and(|(scheme, _)| scheme.chars().all(|c| c.is_ascii_alphanumeric()))
}

impl Resolver for SandboxResolver {
    fn create_identifier(&self, asset_path: &str, anchor: Option<&ResolvedPath>) -> String {
        self.0.identifiers.create_identifier(asset_path, anchor)
    }

    fn resolve(&self, asset_path: &str) -> Option<ResolvedPath> {
        if asset_path.is_empty() {
            return None;
        }
        if is_url(asset_path) {
            self.refuse(format!("'{asset_path}' is a URL; a USD file may use only files in the job's folder"));
            return None;
        }
        if ar::is_package_relative_path(asset_path) {
            let (outer, inner) = ar::split_package_relative_path_outer(asset_path)?;
            let bytes = self.file(Path::new(&outer)).ok()?;
            if package::read_entry(&bytes, &inner).is_err() {
                self.refuse(format!("{outer} has no entry '{inner}'"));
                return None;
            }
            let canonical = std::fs::canonicalize(&outer).ok()?;
            return Some(ResolvedPath::new(ar::join_package_relative_path(&canonical.to_string_lossy(), &inner)));
        }
        let path = Path::new(asset_path);
        match self.0.sandbox.check(path) {
            Ok(canonical) => Some(ResolvedPath::new(canonical)),
            Err(e) => {
                self.refuse(e.message);
                None
            }
        }
    }

    fn resolve_for_new_asset(&self, _asset_path: &str) -> Option<ResolvedPath> {
        // kinetrace never writes USD.
        None
    }

    fn open_asset(&self, resolved_path: &ResolvedPath) -> io::Result<Box<dyn Asset>> {
        let s = resolved_path.to_string_lossy();
        if ar::is_package_relative_path(&s) {
            let (outer, inner) = ar::split_package_relative_path_outer(&s)
                .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, format!("bad package path {s}")))?;
            let bytes = self.file(Path::new(&outer))?;
            let entry = package::read_entry(&bytes, &inner)
                .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("{outer} {}", e.message)))?;
            self.check_layer(&entry, &s)?;
            return Ok(Box::new(io::Cursor::new(entry)));
        }
        let bytes = self.file(resolved_path)?;
        self.check_layer(&bytes, &s)?;
        Ok(Box::new(io::Cursor::new(bytes.as_ref().clone())))
    }

    fn get_modification_timestamp(
        &self,
        _asset_path: &str,
        _resolved_path: &ResolvedPath,
    ) -> Option<std::time::SystemTime> {
        None
    }

    fn identity(&self) -> String {
        format!("kinetrace-sandbox:{:?}", self.0.sandbox.folder())
    }
}

impl SandboxResolver {
    /// Bytes this resolver's sandbox copy has read (the caller charges them to its own).
    pub(crate) fn bytes_read(&self) -> u64 {
        self.0.sandbox.bytes_read()
    }

    /// The first bytes of a file inside the sandbox (to tell its encoding), read whole once.
    pub(crate) fn read_head(&self, path: &Path) -> crate::error::Result<Vec<u8>> {
        let bytes = self.file(path).map_err(|e| crate::error::Error::new(e.to_string()))?;
        Ok(bytes[..bytes.len().min(512)].to_vec())
    }

    /// A layer is checked before openusd parses it: a crate layer's structure (see
    /// `crate_check`), a text layer's prim names (see `text_check`).
    fn check_layer(&self, bytes: &[u8], name: &str) -> io::Result<()> {
        let checked = if bytes.starts_with(b"PXR-USDC") {
            super::crate_check::check_crate(bytes)
        } else if bytes.starts_with(b"#usda") {
            super::text_check::check_text_layer(bytes)
        } else {
            Ok(())
        };
        if let Err(e) = checked {
            let why = format!("{name} {}", e.message);
            self.refuse(why.clone());
            return Err(io::Error::new(io::ErrorKind::InvalidData, why));
        }
        Ok(())
    }
}
