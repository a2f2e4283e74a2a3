//! Objects in the processed layout of DexGraspNet and BimanGrasp: `<object>/coacd/` holding
//! `decomposed.obj` (the mesh), its CoACD convex pieces `coacd_convex_piece_K.obj` and
//! `coacd.urdf`, whose `<collision>` meshes are those pieces (the authors' validators
//! collide exactly them). DexGraspBench's layout, `<object>/urdf/coacd.urdf` with the pieces
//! in `urdf/meshes/` and the mesh in `<object>/mesh/simplified.obj`, is read the same way.
//!
//! The URDF is read for its collision meshes only ([`collision_meshes`] says which elements
//! count; the rest, `<inertial>` and `<visual>` among them, is ignored, so the files CoACD's
//! exporters write load as they are). Every collision mesh of every link is a piece (with its
//! link's fixed-joint pose, its `<origin>` and `scale`), checked to exist, to parse and to be
//! convex. The pieces are then
//! hulled (parry3d) so they are closed outward meshes, as [`super::decompose`]'s are.
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

use super::error::ObjectError;
use super::io::{load_mesh_with_report, load_obj_parts};
use super::mesh::Mesh;

/// The URDF file name of the layout.
pub const URDF_FILE: &str = "coacd.urdf";

/// Where the object's mesh is looked for, relative to the URDF's folder, in this order:
/// DexGraspNet/BimanGrasp's `decomposed.obj` beside it, DexGraspBench's `../mesh/simplified.obj`.
pub const MESH_CANDIDATES: [&str; 2] = ["decomposed.obj", "../mesh/simplified.obj"];

/// Relative tolerance of the convexity check: a piece is convex when no vertex lies more than
/// this fraction of its bounding-box diagonal outside the plane of any of its faces.
pub const CONVEX_TOLERANCE: f64 = 1e-4;

/// A layout object read from its URDF, in file coordinates (before centring and scaling).
#[derive(Debug, Clone)]
pub struct UrdfObject {
    /// The URDF file.
    pub urdf: PathBuf,
    /// The mesh the signed distance grid and the surface samples are built from.
    pub mesh: ObjectMesh,
    /// The collision pieces, in the URDF's order: the file each came from (as written in
    /// the URDF) and its convex hull in file coordinates.
    pub pieces: Vec<(String, Mesh)>,
}

/// The URDF of the layout object in folder `dir`, if there is one (`coacd/coacd.urdf`,
/// `urdf/coacd.urdf`, or `coacd.urdf` in `dir` itself; else the folder's only `.urdf` file).
pub fn find_urdf(dir: &Path) -> Option<PathBuf> {
    ["coacd", "urdf", "."]
        .iter()
        .map(|sub| dir.join(sub).join(URDF_FILE))
        .find(|p| p.is_file())
        .map(|p| clean(&p))
        .or_else(|| sole_urdf(dir))
}

/// The one `.urdf` file in `dir` (pybullet's `random_urdfs/NNN/NNN.urdf`), if it holds
/// exactly one.
fn sole_urdf(dir: &Path) -> Option<PathBuf> {
    let mut urdfs = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
        });
    let first = urdfs.next()?;
    urdfs.next().is_none().then(|| clean(&first))
}

fn clean(p: &Path) -> PathBuf {
    p.components()
        .filter(|c| !matches!(c, std::path::Component::CurDir))
        .collect()
}

/// The name of a layout object whose URDF is `urdf`: the object's folder (the one above
/// `coacd/` or `urdf/`), else the URDF's own folder, else its file stem.
pub fn object_name(urdf: &Path) -> String {
    let dir = urdf.parent().filter(|d| !d.as_os_str().is_empty());
    let dir_name = |d: &Path| d.file_name().map(|n| n.to_string_lossy().into_owned());
    match dir {
        Some(d) if matches!(dir_name(d).as_deref(), Some("coacd") | Some("urdf")) => {
            d.parent().and_then(dir_name).or_else(|| dir_name(d))
        }
        Some(d) => dir_name(d),
        None => None,
    }
    .unwrap_or_else(|| {
        urdf.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    })
}

/// Reads `urdf`, its mesh and its collision pieces (see the module doc). Errors name the file
/// at fault and the fix.
pub fn read(urdf: &Path) -> Result<UrdfObject, ObjectError> {
    let file = urdf.display().to_string();
    let fail = |reason: String| ObjectError::Urdf {
        file: file.clone(),
        reason,
    };
    let dir = urdf.parent().unwrap_or(Path::new(""));
    let mut pieces = Vec::new();
    for c in collision_meshes(urdf)? {
        let path = resolve(dir, &c.filename);
        if !path.is_file() {
            return Err(fail(format!(
                "collision piece `{}` of link `{}` is missing: {} does not exist (restore the file, or remove or correct its <collision> entry)",
                c.filename,
                c.link,
                path.display()
            )));
        }
        // An OBJ may hold a whole decomposition, one `o` part a piece (pybullet's and
        // V-HACD's exports); any other file, or an OBJ of one part, is one piece.
        let is_obj = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
        let parts: Vec<(String, Mesh)> = if is_obj {
            let parts = load_obj_parts(&path)
                .map_err(|e| fail(format!("collision piece `{}`: {e}", c.filename)))?;
            if parts.len() == 1 {
                vec![(c.filename.clone(), parts.into_iter().next().unwrap().1)]
            } else {
                parts
                    .into_iter()
                    .map(|(label, m)| (format!("{}#{label}", c.filename), m))
                    .collect()
            }
        } else {
            let (mesh, _) = load_mesh_with_report(&path)
                .map_err(|e| fail(format!("collision piece `{}`: {e}", c.filename)))?;
            vec![(c.filename.clone(), mesh)]
        };
        for (label, mut mesh) in parts {
            let s = c.scale;
            for v in &mut mesh.vertices {
                *v = c.pose * Point3::new(v.x * s[0], v.y * s[1], v.z * s[2]);
            }
            check_convex(&mesh).map_err(|(excess, tol)| ObjectError::NonConvexPiece {
                file: if label == c.filename {
                    path.display().to_string()
                } else {
                    format!(
                        "{} (part `{}`)",
                        path.display(),
                        &label[c.filename.len() + 1..]
                    )
                },
                urdf: file.clone(),
                excess,
                tol,
            })?;
            let Some(hull) = convex_hull_mesh(&mesh.vertices) else {
                return Err(fail(format!("collision piece `{label}` is flat or empty (its vertices span no volume); remove it from the URDF")));
            };
            pieces.push((label, hull));
        }
    }
    let mesh = match MESH_CANDIDATES
        .iter()
        .map(|c| clean(&dir.join(c)))
        .find(|p| p.is_file())
    {
        Some(path) => ObjectMesh::File(path),
        None => ObjectMesh::Pieces,
    };
    Ok(UrdfObject {
        urdf: urdf.to_path_buf(),
        mesh,
        pieces,
    })
}

/// The outer surface of a union of convex pieces: every face of every piece except those
/// whose centroid lies strictly inside another piece (the faces two touching or overlapping
/// pieces share inside the object). What remains is the object's skin, open only along the
/// seams where a face is partly covered; its winding number still tells inside from out.
pub fn pieces_surface(pieces: &[Mesh]) -> Mesh {
    let planes: Vec<Vec<(nalgebra::Vector3<f64>, f64)>> = pieces
        .iter()
        .map(|m| {
            let c = m
                .vertices
                .iter()
                .fold(nalgebra::Vector3::zeros(), |a, v| a + v.coords)
                / m.vertices.len().max(1) as f64;
            m.faces
                .iter()
                .filter_map(|f| {
                    let [a, b, d] = f.map(|i| m.vertices[i as usize]);
                    let n = (b - a).cross(&(d - a));
                    let len = n.norm();
                    (len > 0.0).then(|| {
                        let mut n = n / len;
                        // Outward whatever the winding: the centroid is behind the plane.
                        if n.dot(&(c - a.coords)) > 0.0 {
                            n = -n;
                        }
                        (n, n.dot(&a.coords))
                    })
                })
                .collect()
        })
        .collect();
    let mut out = Mesh::new(Vec::new(), Vec::new());
    for (k, m) in pieces.iter().enumerate() {
        let tol = 1e-9 * m.bounds().diagonal();
        let mut kept = Mesh::new(m.vertices.clone(), Vec::new());
        for f in &m.faces {
            let [a, b, d] = f.map(|i| m.vertices[i as usize]);
            let centroid = (a.coords + b.coords + d.coords) / 3.0;
            let covered = planes.iter().enumerate().any(|(j, p)| {
                j != k && !p.is_empty() && p.iter().all(|(n, off)| n.dot(&centroid) < off - tol)
            });
            if !covered {
                kept.faces.push(*f);
            }
        }
        out.append(&kept);
    }
    out
}

/// Where a URDF object's own mesh (the one the signed distance grid and the surface samples
/// are built from) comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectMesh {
    /// A mesh file of the layout beside the URDF ([`MESH_CANDIDATES`]), in file coordinates.
    File(PathBuf),
    /// No such file (a URDF that lists only its collision pieces, as pybullet's objects do):
    /// the pieces' outer surface ([`pieces_surface`]), in the URDF's coordinates.
    Pieces,
}

/// One `<collision>` mesh of an object URDF, placed in the object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionMesh {
    /// The link that holds it.
    pub link: String,
    /// Its `filename`, as written in the URDF.
    pub filename: String,
    /// The link's pose (through its fixed joints) composed with the collision's `<origin>`.
    pub pose: Isometry3<f64>,
    /// Its `scale` (x, y, z; one number is all three; 1 when absent).
    pub scale: [f64; 3],
}

/// The collision meshes `urdf` lists, in document order, read as CoACD's exporters and
/// hand-written object files write them. Read: `<robot>`, its `<link>`s and their
/// `<collision>` elements (`<origin xyz rpy>`, `<geometry><mesh filename scale>`), and its
/// `<joint>`s (which must be `fixed`; their `<parent>`, `<child>` and `<origin>` place the
/// links). Everything else — `<inertial>` whole or partial, `<visual>`, `<material>`,
/// `<gazebo>`, unknown elements and attributes — is ignored: the object's mass comes from
/// the run's density, its looks from nothing.
pub fn collision_meshes(urdf: &Path) -> Result<Vec<CollisionMesh>, ObjectError> {
    let file = urdf.display().to_string();
    let fail = |reason: String| ObjectError::Urdf {
        file: file.clone(),
        reason,
    };
    if !urdf.is_file() {
        return Err(ObjectError::NotFound { file });
    }
    let text = std::fs::read_to_string(urdf).map_err(|e| ObjectError::Unreadable {
        file: file.clone(),
        reason: e.to_string(),
    })?;
    let doc = roxmltree::Document::parse(&text)
        .map_err(|e| fail(format!("does not parse as URDF ({e}); fix the XML (a <robot> with <link>s whose <collision> elements hold <mesh filename=…>)")))?;
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(fail(format!(
            "its root element is <{}>, not <robot>; fix the XML (a <robot> with <link>s)",
            robot.tag_name().name()
        )));
    }
    let pose_of = |origin: Option<roxmltree::Node<'_, '_>>,
                   what: &str|
     -> Result<Isometry3<f64>, ObjectError> {
        let Some(o) = origin else {
            return Ok(Isometry3::identity());
        };
        let xyz = numbers(o.attribute("xyz"), 3, 0.0)
            .map_err(|v| fail(format!("{what}: <origin xyz=\"{v}\"> is not three numbers")))?;
        let rpy = numbers(o.attribute("rpy"), 3, 0.0)
            .map_err(|v| fail(format!("{what}: <origin rpy=\"{v}\"> is not three numbers")))?;
        Ok(Isometry3::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        ))
    };

    // Each link's pose: the composition of the fixed joints from a root link down to it.
    let mut parent_of: Vec<(String, String, Isometry3<f64>)> = Vec::new(); // (child, parent, origin)
    for j in children(robot, "joint") {
        let name = j.attribute("name").unwrap_or("");
        let kind = j.attribute("type").unwrap_or("");
        if kind != "fixed" {
            return Err(fail(format!(
                "joint `{name}` is `{kind}`, not fixed; an object URDF here is rigid: one link, or links joined by fixed joints (merge the links' collision meshes into one link)"
            )));
        }
        let link = |tag| {
            children(j, tag)
                .next()
                .and_then(|n| n.attribute("link"))
                .map(str::to_string)
        };
        let (Some(parent), Some(child)) = (link("parent"), link("child")) else {
            return Err(fail(format!(
                "joint `{name}` lacks <parent link=…> or <child link=…>; name both links it joins"
            )));
        };
        parent_of.push((
            child,
            parent,
            pose_of(children(j, "origin").next(), &format!("joint `{name}`"))?,
        ));
    }
    let link_pose = |link: &str| -> Result<Isometry3<f64>, ObjectError> {
        let mut pose = Isometry3::identity();
        let mut at = link;
        for _ in 0..=parent_of.len() {
            match parent_of.iter().find(|(c, _, _)| c == at) {
                Some((_, parent, origin)) => {
                    pose = origin * pose;
                    at = parent;
                }
                None => return Ok(pose),
            }
        }
        Err(fail(format!(
            "the fixed joints above link `{link}` form a loop; a URDF's joints form a tree"
        )))
    };

    let mut meshes = Vec::new();
    for link in children(robot, "link") {
        let name = link.attribute("name").unwrap_or("").to_string();
        for c in children(link, "collision") {
            let what = format!("a <collision> of link `{name}`");
            let geometry = children(c, "geometry")
                .next()
                .and_then(|g| g.children().find(|n| n.is_element()));
            let Some(geometry) = geometry else {
                return Err(fail(format!("{what} has no <geometry>; give it <geometry><mesh filename=…/></geometry> or remove it")));
            };
            if geometry.tag_name().name() != "mesh" {
                return Err(fail(format!(
                    "link `{name}` has a collision primitive (<{}>); only mesh pieces are read (export the piece as an OBJ and list it with <mesh filename=…>)",
                    geometry.tag_name().name()
                )));
            }
            let Some(filename) = geometry
                .attribute("filename")
                .filter(|f| !f.trim().is_empty())
            else {
                return Err(fail(format!(
                    "{what} has a <mesh> without a filename; name the piece's file"
                )));
            };
            let scale = match geometry.attribute("scale").map(|s| {
                numbers(Some(s), 3, 1.0)
                    .or_else(|_| numbers(Some(s), 1, 1.0).map(|v| vec![v[0]; 3]))
            }) {
                None => [1.0; 3],
                Some(Ok(v)) if v.iter().all(|&x| x != 0.0) => [v[0], v[1], v[2]],
                Some(_) => {
                    return Err(fail(format!(
                        "{what}: <mesh scale=\"{}\"> is not one or three non-zero numbers",
                        geometry.attribute("scale").unwrap_or("")
                    )))
                }
            };
            let pose = link_pose(&name)? * pose_of(children(c, "origin").next(), &what)?;
            meshes.push(CollisionMesh {
                link: name.clone(),
                filename: filename.trim().to_string(),
                pose,
                scale,
            });
        }
    }
    if meshes.is_empty() {
        return Err(fail("lists no collision mesh; the layout's URDF names its convex pieces in <collision><geometry><mesh filename=…>".into()));
    }
    Ok(meshes)
}

/// The child elements of `n` named `tag`.
fn children<'a, 'input>(
    n: roxmltree::Node<'a, 'input>,
    tag: &'static str,
) -> impl Iterator<Item = roxmltree::Node<'a, 'input>> {
    n.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == tag)
}

/// `n` finite numbers from an attribute's whitespace-separated text (`default` each when the
/// attribute is absent). Err: the text as written.
fn numbers(attr: Option<&str>, n: usize, default: f64) -> Result<Vec<f64>, String> {
    let Some(text) = attr else {
        return Ok(vec![default; n]);
    };
    let v: Vec<f64> = text
        .split_whitespace()
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .map_err(|_| text.to_string())?;
    if v.len() == n && v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(text.to_string())
    }
}

/// A URDF mesh filename relative to the URDF's folder (`package://` and `file://` prefixes
/// dropped: the layout keeps its pieces beside the URDF).
fn resolve(dir: &Path, filename: &str) -> PathBuf {
    let name = filename.strip_prefix("file://").unwrap_or(filename);
    let name = match name.strip_prefix("package://") {
        Some(rest) => rest.split_once('/').map(|(_, r)| r).unwrap_or(rest),
        None => name,
    };
    let p = Path::new(name);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        clean(&dir.join(p))
    }
}

/// Checks that `mesh` is convex: the vertices lie on one side of the plane of each of its
/// faces, up to [`CONVEX_TOLERANCE`] of its diagonal. The side is not assumed, so faces that
/// are not consistently oriented (as some hull writers leave them) do not matter; a concave
/// piece has a face with vertices beyond its plane on both sides. Err: (the smaller of the
/// two overhangs at the worst face, tolerance), file units.
pub fn check_convex(mesh: &Mesh) -> Result<(), (f64, f64)> {
    let diag = mesh.bounds().diagonal();
    let tol = CONVEX_TOLERANCE * diag;
    let mut worst = 0.0f64;
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| mesh.vertices[i as usize]);
        let n = (b - a).cross(&(c - a));
        let len = n.norm();
        // A sliver's plane is not defined by its vertices to within the tolerance: skip faces
        // whose height (twice the area over the longest edge) is below it.
        let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
        if len <= tol * longest {
            continue;
        }
        let n = n / len;
        let (mut above, mut below) = (0.0f64, 0.0f64);
        for v in &mesh.vertices {
            let d = n.dot(&(v - a));
            above = above.max(d);
            below = below.max(-d);
        }
        worst = worst.max(above.min(below));
    }
    if worst > tol {
        Err((worst, tol))
    } else {
        Ok(())
    }
}

/// The collision pieces `urdf` lists, named as in [`UrdfObject::pieces`] (the file as written
/// in it, `file#part` for each part of a multi-part OBJ), for the tables' note of which
/// pieces each object used. Reads the URDF and its pieces.
pub fn piece_files(urdf: &Path) -> Result<Vec<String>, ObjectError> {
    Ok(read(urdf)?.pieces.into_iter().map(|(f, _)| f).collect())
}

/// The convex hull of `points` as a closed mesh that passes [`check_convex`]. parry3d's
/// hull can fold on inputs with many coplanar points (the rings of a decomposed cylinder);
/// then it is retried on the points moved by a deterministic jitter of 1e-10, 1e-9, 1e-8
/// of their extent, which breaks the ties and moves no vertex further than that. `None`
/// when the points span no volume.
pub fn convex_hull_mesh(points: &[Point3<f64>]) -> Option<Mesh> {
    let hull = |p: &[Point3<f64>]| {
        let (v, f) = parry3d_f64::transformation::convex_hull(p);
        (v.len() >= 4 && !f.is_empty()).then(|| Mesh::new(v, f))
    };
    let first = hull(points)?;
    if check_convex(&first).is_ok() {
        return Some(first);
    }
    let diag = first.bounds().diagonal();
    for scale in [1e-10, 1e-9, 1e-8] {
        // A fixed low-discrepancy jitter per point index (no random state).
        let jittered: Vec<Point3<f64>> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let k = i as f64 + 1.0;
                let j = |a: f64| ((k * a).fract() - 0.5) * scale * diag;
                Point3::new(
                    p.x + j(0.618_033_988_749_895),
                    p.y + j(0.754_877_666_246_693),
                    p.z + j(0.569_840_290_998_053),
                )
            })
            .collect();
        if let Some(m) = hull(&jittered).filter(|m| check_convex(m).is_ok()) {
            return Some(m);
        }
    }
    Some(first)
}
