//! Paths as the CLI prints them: lexically normalised (`./out//a/../b` is `out/b`) with `/`
//! separators, so farm logs and CI output read the same whatever the job file wrote.

use std::path::{Component, Path, PathBuf};

pub(crate) fn normalised(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.components().next_back(), Some(Component::Normal(_))) => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    if out.as_os_str().is_empty() { PathBuf::from(".") } else { out }
}

/// `p` normalised, for messages.
pub(crate) fn shown(p: &Path) -> String {
    normalised(p).to_string_lossy().replace('\\', "/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_normalised_lexically() {
        assert_eq!(shown(Path::new("./out//a/../b/report.json")), "out/b/report.json");
        assert_eq!(shown(Path::new("../x/./y")), "../x/y");
        assert_eq!(shown(Path::new("/tmp/./a/..")), "/tmp");
        assert_eq!(shown(Path::new("./")), ".");
    }
}
