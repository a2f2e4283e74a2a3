//! Installing the 1000 procedural objects PyPI's `pybullet==3.2.7` ships
//! (`pybullet_data/random_urdfs/NNN/NNN.{urdf,obj}`): each OBJ is already a convex
//! decomposition (`o convex_K` parts), and each URDF scales it by 0.015 to 6–15 cm. They are
//! the diffusion sampler's training objects at scale; nothing in them is built or run.
//!
//! `pip download` fetches one fixed wheel (the data is the same in every wheel; pinning the
//! platform and Python version makes the download the same on every machine) and Python's
//! `zipfile` unpacks the URDF and OBJ files, so the crate needs no archive dependencies.
use std::path::{Path, PathBuf};

/// The package that carries the objects.
pub const PYBULLET_PACKAGE: &str = "pybullet==3.2.7";

/// How many objects the package holds.
pub const PYBULLET_OBJECTS: usize = 1000;

/// Errors of [`fetch`], each with the way out.
#[derive(Debug, thiserror::Error)]
pub enum FetchError {
    #[error(transparent)]
    Pypi(#[from] crate::pypi::PypiError),
    #[error("only {0} of the {PYBULLET_OBJECTS} objects are complete (URDF and OBJ) after the install; run it again")]
    Incomplete(usize),
}

/// The folder of object `index` (0…999) under `dir`: `dir/NNN/`, holding `NNN.urdf` and `NNN.obj`.
pub fn object_dir(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("{index:03}"))
}

/// How many of the objects are complete in `dir`.
pub fn count_present(dir: &Path) -> usize {
    (0..PYBULLET_OBJECTS)
        .filter(|&i| {
            let d = object_dir(dir, i);
            d.join(format!("{i:03}.urdf")).is_file() && d.join(format!("{i:03}.obj")).is_file()
        })
        .count()
}

/// Installs the 1000 objects into `dir` (created if needed) as `dir/NNN/NNN.urdf` and
/// `NNN.obj` (their `.mtl` files are left out: looks do not matter). Does nothing when all are
/// there. Each file is written under a temporary name and renamed into place, so an
/// interrupted install leaves no half-written file. Returns the number installed (0 when all
/// were present).
pub fn fetch(dir: &Path) -> Result<usize, FetchError> {
    if count_present(dir) == PYBULLET_OBJECTS {
        return Ok(0);
    }
    let script = r#"
import sys, zipfile, os, glob
work, dest = sys.argv[1], sys.argv[2]
wheels = glob.glob(os.path.join(work, "*.whl"))
if not wheels:
    sys.exit("no .whl in " + work)
n = 0
with zipfile.ZipFile(wheels[0]) as z:
    for name in z.namelist():
        parts = name.split("/")
        if len(parts) == 4 and parts[:2] == ["pybullet_data", "random_urdfs"] and parts[3].endswith((".urdf", ".obj")):
            folder = os.path.join(dest, parts[2])
            os.makedirs(folder, exist_ok=True)
            tmp = os.path.join(folder, "." + parts[3] + ".partial")
            with z.open(name) as src, open(tmp, "wb") as out:
                out.write(src.read())
            os.replace(tmp, os.path.join(folder, parts[3]))
            n += 1
if n == 0:
    sys.exit("no pybullet_data/random_urdfs/*/*.urdf in " + wheels[0])
print(n)
"#;
    crate::pypi::install(
        PYBULLET_PACKAGE,
        &[
            "--only-binary=:all:",
            "--platform",
            "manylinux2014_x86_64",
            "--python-version",
            "3.11",
            "--implementation",
            "cp",
        ],
        script,
        dir,
    )?;
    let present = count_present(dir);
    if present != PYBULLET_OBJECTS {
        return Err(FetchError::Incomplete(present));
    }
    Ok(present)
}
