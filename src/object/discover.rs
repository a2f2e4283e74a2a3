//! Finding the objects of a run: a folder of mesh files, a folder of object folders (meshes,
//! or objects of the DexGraspNet/BimanGrasp layout with `coacd/coacd.urdf`), one such object
//! folder, or one mesh or URDF file.
use std::path::{Path, PathBuf};

use super::error::ObjectError;
use super::io::SUPPORTED_EXTENSIONS;

/// One object found on disk: its report name and its mesh file (or object URDF).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoundObject {
    /// The file stem, or the folder name for a folder holding one object.
    pub name: String,
    /// The mesh file, or the object URDF of a DexGraspNet/BimanGrasp-layout object.
    pub path: PathBuf,
}

fn is_mesh(p: &Path) -> bool {
    p.is_file()
        && p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
            SUPPORTED_EXTENSIONS
                .iter()
                .any(|s| s.eq_ignore_ascii_case(e))
        })
}

/// The objects at `path`, sorted by name:
/// - a mesh file: that one object;
/// - an object URDF (`.urdf`): that object, named by its object folder ([`super::urdf::object_name`]);
/// - a folder that is itself a DexGraspNet/BimanGrasp-layout object (holds `coacd/coacd.urdf`
///   or `urdf/coacd.urdf`), or holds exactly one `.urdf` file (pybullet's `NNN/NNN.urdf`):
///   that one object, named by the folder;
/// - a folder: every mesh file in it (named by file stem), and every sub-folder that is a
///   layout object or holds one URDF (its URDF) or holds mesh files (named by the folder; its `textured.obj`
///   if present, else its first mesh file by name, so a DexYCB-style `NNN_name/textured.obj`
///   tree works).
///
/// A folder with no mesh at all is an error naming the folder and the formats looked for.
pub fn discover(path: &Path) -> Result<Vec<FoundObject>, ObjectError> {
    let file = path.display().to_string();
    if !path.exists() {
        return Err(ObjectError::NotFound { file });
    }
    if path.is_file()
        && path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
    {
        return Ok(vec![FoundObject {
            name: super::urdf::object_name(path),
            path: path.to_path_buf(),
        }]);
    }
    if path.is_dir() {
        if let Some(urdf) = super::urdf::find_urdf(path) {
            let name = path
                .canonicalize()
                .ok()
                .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| file.clone());
            return Ok(vec![FoundObject { name, path: urdf }]);
        }
    }
    if path.is_file() {
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| file.clone());
        return Ok(vec![FoundObject {
            name,
            path: path.to_path_buf(),
        }]);
    }
    let read = |dir: &Path| -> Result<Vec<PathBuf>, ObjectError> {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| ObjectError::Unreadable {
                file: dir.display().to_string(),
                reason: e.to_string(),
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                !p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'))
            })
            .collect();
        entries.sort();
        Ok(entries)
    };
    let mut found = Vec::new();
    for entry in read(path)? {
        if is_mesh(&entry) {
            let name = entry
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            found.push(FoundObject { name, path: entry });
        } else if let Some(urdf) = entry
            .is_dir()
            .then(|| super::urdf::find_urdf(&entry))
            .flatten()
        {
            let name = entry
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            found.push(FoundObject { name, path: urdf });
        } else if entry.is_dir() {
            let meshes: Vec<PathBuf> = read(&entry)?.into_iter().filter(|p| is_mesh(p)).collect();
            let chosen = meshes
                .iter()
                .find(|p| p.file_name().is_some_and(|n| n == "textured.obj"))
                .or(meshes.first());
            if let Some(mesh) = chosen {
                let name = entry
                    .file_name()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                found.push(FoundObject {
                    name,
                    path: mesh.clone(),
                });
            }
        }
    }
    if found.is_empty() {
        return Err(ObjectError::InvalidOption {
            file,
            reason: format!(
                "no mesh files ({}) in this folder or its sub-folders, and no object folders with coacd/{}",
                SUPPORTED_EXTENSIONS.join(", "),
                super::urdf::URDF_FILE
            ),
        });
    }
    found.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(found)
}
