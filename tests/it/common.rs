//! Helpers shared by the integration tests.
#![allow(dead_code)]
use std::path::PathBuf;

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared/assets` beside this checkout (reference data of the workplace), or
/// `$DUALGRASP_ASSETS`. Users do not have it: tests that need it call this and return
/// early, printing why, when it is absent.
pub fn shared_assets() -> Option<PathBuf> {
    let dir = std::env::var_os("DUALGRASP_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("..").join("shared").join("assets"));
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: reference assets not found at {} (set DUALGRASP_ASSETS)",
            dir.display()
        );
        None
    }
}

/// The YCB meshes installed by `pipeline fetch-ycb` (`scripts/setup.sh --with-ycb` puts them
/// in `.cache/ycb`), or `$DUALGRASP_YCB`. Tests that need them skip when absent.
pub fn ycb_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("DUALGRASP_YCB")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".cache").join("ycb"));
    if dir.join("025_mug.stl").is_file() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: YCB meshes not found in {} (run `scripts/setup.sh --with-ycb`)",
            dir.display()
        );
        None
    }
}

/// A fresh empty directory under target/ for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = repo_root().join("target").join("test-tmp").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Both hand models, loaded once per test binary.
pub fn hands() -> dualgrasp::energy::Bimanual<&'static dualgrasp::hand::HandModel> {
    use dualgrasp::hand::{HandModel, Side};
    static H: std::sync::OnceLock<(HandModel, HandModel)> = std::sync::OnceLock::new();
    let (l, r) = H.get_or_init(|| {
        (
            HandModel::load(Side::Left).unwrap(),
            HandModel::load(Side::Right).unwrap(),
        )
    });
    dualgrasp::energy::Bimanual::new(l, r)
}

/// The embedded can (r 0.034 m, h 0.10 m, centred), 2 mm grid, default surface samples;
/// loaded once per test binary.
pub fn can() -> &'static dualgrasp::object::ObjectModel {
    use dualgrasp::object::{ObjectInput, ObjectModel, ObjectOptions, Scaling, SdfParams};
    static O: std::sync::OnceLock<ObjectModel> = std::sync::OnceLock::new();
    O.get_or_init(|| {
        let options = ObjectOptions {
            sdf: SdfParams {
                voxel: 0.002,
                ..Default::default()
            },
            ..Default::default()
        };
        ObjectModel::load(
            ObjectInput::parse("embedded:can"),
            "can",
            Scaling::Metric,
            &options,
        )
        .unwrap()
    })
}

/// Runs the `pipeline` binary from the repository root.
pub fn pipeline(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_pipeline"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("the pipeline binary runs")
}

/// Standard output and error of a finished command, for assertion messages.
pub fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Writes `mesh` as a Wavefront OBJ file.
pub fn write_obj(path: &std::path::Path, mesh: &dualgrasp::object::Mesh) {
    let mut s = String::new();
    for v in &mesh.vertices {
        s.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z));
    }
    for f in &mesh.faces {
        s.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
    }
    std::fs::write(path, s).unwrap();
}

/// Whether python3 runs here; says `SKIPPED` when it does not (the tests of the scripts).
pub fn python3() -> bool {
    let there = std::process::Command::new("python3")
        .arg("--version")
        .output()
        .is_ok();
    if !there {
        eprintln!("SKIPPED: no python3 on this machine");
    }
    there
}
