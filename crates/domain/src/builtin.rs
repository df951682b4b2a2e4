//! The project files built into the program: the default scenario, its
//! URDF, the presets, the example study and observations, and the
//! validation data. A command given no `--scenario` outside a folder that
//! has `assets/scenario.toml` reads these, never the tree the binary was
//! built in; `needle-twin init` writes them out as files to edit.
//!
//! A built-in file has a path under [`ROOT`] (`<built-in>/assets/...`),
//! which names it in every message and resolves relative paths between
//! built-in files as on disk (the scenario's `../urdf/needle_guide.urdf`).
//! [`read_to_string`] is the one reader of both kinds of path.

use std::path::{Component, Path, PathBuf};

/// The first component of a built-in file's path.
pub const ROOT: &str = "<built-in>";

/// The default scenario, relative to a project folder (and to [`ROOT`]).
pub const SCENARIO: &str = "assets/scenario.toml";

/// The published experiments `validate` runs, relative to a project folder.
pub const PUBLISHED: &str = "assets/validation/published.toml";

/// The fitted free parameters the tissue presets read.
pub const FITTED: &str = include_str!("../../../assets/validation/fitted.toml");

/// Every built-in file: its path in a project folder and its text.
pub const FILES: [(&str, &str); 12] = [
    (SCENARIO, include_str!("../../../assets/scenario.toml")),
    (
        "assets/clinical.toml",
        include_str!("../../../assets/clinical.toml"),
    ),
    (
        "assets/phantom.toml",
        include_str!("../../../assets/phantom.toml"),
    ),
    (
        "assets/rigid.toml",
        include_str!("../../../assets/rigid.toml"),
    ),
    (
        "assets/fired.toml",
        include_str!("../../../assets/fired.toml"),
    ),
    (
        "assets/study.toml",
        include_str!("../../../assets/study.toml"),
    ),
    (
        "assets/needle_angle_study.toml",
        include_str!("../../../assets/needle_angle_study.toml"),
    ),
    (
        "assets/imaging_study.toml",
        include_str!("../../../assets/imaging_study.toml"),
    ),
    (
        "assets/observations.csv",
        include_str!("../../../assets/observations.csv"),
    ),
    (
        PUBLISHED,
        include_str!("../../../assets/validation/published.toml"),
    ),
    ("assets/validation/fitted.toml", FITTED),
    (
        "urdf/needle_guide.urdf",
        include_str!("../../../urdf/needle_guide.urdf"),
    ),
];

/// The built-in path of a project file: `<built-in>/relative`.
pub fn path(relative: &str) -> PathBuf {
    Path::new(ROOT).join(relative)
}

/// Whether `path` names a built-in file (its first component is [`ROOT`]).
pub fn is_builtin(path: &Path) -> bool {
    path.components().next() == Some(Component::Normal(ROOT.as_ref()))
}

/// The text of the built-in file `path` names (`..` resolved by name), or
/// none when it names no built-in file.
pub fn text(path: &Path) -> Option<&'static str> {
    if !is_builtin(path) {
        return None;
    }
    let mut parts: Vec<&str> = Vec::new();
    for c in path.components().skip(1) {
        match c {
            Component::Normal(s) => parts.push(s.to_str()?),
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::CurDir => {}
            _ => return None,
        }
    }
    let relative = parts.join("/");
    FILES
        .iter()
        .find(|(name, _)| *name == relative)
        .map(|(_, text)| *text)
}

/// The text of `path`: a built-in file's, else the file's on disk.
pub fn read_to_string(path: &Path) -> std::io::Result<String> {
    if is_builtin(path) {
        return text(path).map(str::to_string).ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!(
                    "no such built-in file (the program holds {})",
                    FILES.map(|(name, _)| name).join(", ")
                ),
            )
        });
    }
    std::fs::read_to_string(path)
}

/// A project file as a command with no path for it takes it: `relative`
/// in the working folder when it is there, else the built-in one; and
/// whether the built-in one was taken.
pub fn default_path(relative: &str) -> (PathBuf, bool) {
    let here = Path::new(relative);
    if here.exists() {
        (here.to_path_buf(), false)
    } else {
        (path(relative), true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scenario names its URDF relative to itself; resolved by name
    /// from the built-in scenario it is the built-in URDF, byte for byte
    /// the file in the repository (read here from disk, the second path).
    #[test]
    fn a_relative_path_between_built_in_files_resolves_as_on_disk() {
        let urdf = path(SCENARIO)
            .parent()
            .unwrap()
            .join("../urdf/needle_guide.urdf");
        let on_disk = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../urdf/needle_guide.urdf"
        ))
        .unwrap();
        assert_eq!(text(&urdf), Some(on_disk.as_str()));
        assert_eq!(text(&path("assets/../../urdf/needle_guide.urdf")), None);
        assert_eq!(text(Path::new("assets/scenario.toml")), None);
        assert!(read_to_string(&path("assets/nothing.toml")).is_err());
    }

    /// Every file under assets/ and urdf/ that a scenario or `validate`
    /// reads is built in: a preset added to assets/ without its line here
    /// fails.
    #[test]
    fn every_asset_is_built_in() {
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
        let mut on_disk = Vec::new();
        for dir in ["assets", "assets/validation", "urdf"] {
            for e in std::fs::read_dir(root.join(dir)).unwrap() {
                let p = e.unwrap().path();
                let ext = p.extension().and_then(|e| e.to_str());
                if matches!(ext, Some("toml" | "csv" | "urdf")) {
                    on_disk.push(format!(
                        "{dir}/{}",
                        p.file_name().unwrap().to_str().unwrap()
                    ));
                }
            }
        }
        on_disk.sort();
        let mut built: Vec<String> = FILES.iter().map(|(n, _)| n.to_string()).collect();
        built.sort();
        assert_eq!(built, on_disk);
        for (name, text) in FILES {
            assert_eq!(
                std::fs::read_to_string(root.join(name)).unwrap(),
                text,
                "{name}"
            );
        }
    }
}
