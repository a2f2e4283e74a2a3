//! Turnable 3D views of grasps for the offline report: the object mesh and the collision
//! geoms of the active hands, drawn with WebGL (a 2D-canvas painter's fallback when WebGL
//! is missing) by a small inline script. No external resources: every fragment carries
//! its data and the script (the script defines itself once per page), so any number of
//! viewers can share one page.
//!
//! A scene may also carry point sets (an observed point cloud over the true mesh): each is
//! drawn in every frame as round dots shaded like small spheres of
//! [`ViewOptions::point_radius`], in one colour per set. Points that sit on a surface, or
//! just under it as noisy depth readings do, would be hidden by it half the time, so they
//! are drawn [`ViewOptions::point_lift`] nearer the camera along their line of sight
//! (which moves them in depth only, not on the screen). Points with normals
//! ([`Scene::add_surface_points`]) are not drawn while their normal faces away from the
//! camera: they lie on a surface turned away, and the lift must not pull them through a
//! wall thinner than it (the mug's far inner side seen through its near wall).
//!
//! Data are embedded compactly: coordinates quantised to [`ViewOptions::quantum`]
//! (0.1 mm), vertex coordinates and triangle indices each as differences to the previous
//! one (zigzag LEB128 varints, base64): neighbouring vertices and indices are close, so
//! most take one byte. The hands' triangles are the same for every grasp, so a
//! multi-grasp viewer stores them once per hand and only the vertex positions per grasp.
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::{Point3, Vector3};
use serde_json::{json, Value};

use super::tessellate::{decimate, hand_mesh, Tessellation};
use crate::hand::{Active, Bimanual, HandError, HandModel, HandPose, Side};
use crate::object::{Mesh, SurfacePoint};
use crate::run::record::GraspRecord;

/// Size, colours and detail of a viewer.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewOptions {
    /// Canvas width, CSS pixels.
    pub width: u32,
    /// Canvas height, CSS pixels.
    pub height: u32,
    /// Object colour (sRGB).
    pub object_color: [u8; 3],
    /// Left and right hand colours.
    pub hand_colors: Bimanual<[u8; 3]>,
    /// Background colour.
    pub background: [u8; 3],
    /// Object meshes with more triangles are decimated to this many ([`decimate`]).
    pub max_object_faces: usize,
    /// Quantisation step of the embedded coordinates, metres.
    pub quantum: f64,
    /// Detail of the hands' spheres and capsules.
    pub tessellation: Tessellation,
    /// Draw on a 2D canvas instead of WebGL: browsers keep only about 16 WebGL contexts per
    /// page, so a report with many viewers draws the later ones in 2D.
    pub force_2d: bool,
    /// Radius of the dots of point sets ([`Scene::add_points`]), metres.
    pub point_radius: f64,
    /// How much nearer the camera point sets are drawn than they are, metres (see the
    /// module notes): a little more than the points' depth below the surface.
    pub point_lift: f64,
}

impl Default for ViewOptions {
    /// 560 × 420, green object, blue left hand, orange right hand, 20 000 object triangles;
    /// points of 1 mm radius lifted by 4 mm (1 mm depth noise stays within 3 σ of it).
    fn default() -> Self {
        ViewOptions {
            width: 560,
            height: 420,
            object_color: [120, 170, 90],
            hand_colors: Bimanual::new([60, 120, 220], [230, 110, 50]),
            background: [246, 246, 244],
            max_object_faces: 20_000,
            quantum: 1e-4,
            tessellation: Tessellation::default(),
            force_2d: false,
            point_radius: 0.001,
            point_lift: 0.004,
        }
    }
}

/// One grasp of a [`Scene`]: a label and the world mesh of each drawn hand (`None`: not
/// drawn, e.g. the parked hand of a single-hand grasp).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Shown under the canvas and in the selector.
    pub label: String,
    /// The hands' meshes.
    pub hands: Bimanual<Option<Mesh>>,
}

/// Points drawn over a [`Scene`] in every frame, in one colour, named in the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct PointSet {
    /// Shown in the legend.
    pub label: String,
    /// Positions, object frame.
    pub points: Vec<Point3<f64>>,
    /// Outward unit normals, one per point (`None`: drawn from every side).
    pub normals: Option<Vec<Vector3<f64>>>,
    /// sRGB colour.
    pub color: [u8; 3],
}

/// The object and any number of grasps of it, rendered as one viewer with a grasp
/// selector (no selector for a single grasp), and any number of point sets.
#[derive(Clone, Debug)]
pub struct Scene<'a> {
    /// `None` for a scene of the object alone ([`Scene::object_only`]).
    hands: Option<Bimanual<&'a HandModel>>,
    object: Mesh,
    frames: Vec<Frame>,
    points: Vec<PointSet>,
    options: ViewOptions,
}

impl<'a> Scene<'a> {
    /// A scene of `object` (object frame = world frame), decimated to
    /// `options.max_object_faces` triangles, with no grasp yet.
    pub fn new(hands: Bimanual<&'a HandModel>, object: &Mesh, options: &ViewOptions) -> Self {
        assert_eq!(
            hands.left.side(),
            Side::Left,
            "hands.left must be the left hand"
        );
        assert_eq!(
            hands.right.side(),
            Side::Right,
            "hands.right must be the right hand"
        );
        Scene {
            hands: Some(hands),
            ..Scene::object_only(object, options)
        }
    }

    /// A scene of `object` alone (no hand models, so no grasps: [`Scene::add_poses`] and
    /// [`Scene::add_grasp`] panic on it), e.g. to show point sets over the object.
    pub fn object_only(object: &Mesh, options: &ViewOptions) -> Scene<'static> {
        Scene {
            hands: None,
            object: decimate(object, options.max_object_faces),
            frames: Vec::new(),
            points: Vec::new(),
            options: options.clone(),
        }
    }

    /// Adds a grasp: the hands in `active` at `poses` (the others are not drawn).
    ///
    /// Panics on a scene made by [`Scene::object_only`].
    pub fn add_poses(
        &mut self,
        label: impl Into<String>,
        poses: &Bimanual<HandPose>,
        active: Active,
    ) -> &mut Self {
        let t = self.options.tessellation;
        let models = self.hands.expect(
            "grasps need a scene made with hand models (Scene::new, not Scene::object_only)",
        );
        let hands = Bimanual::from_fn(|side| {
            active
                .includes(side)
                .then(|| hand_mesh(models[side], &poses[side], t))
        });
        self.frames.push(Frame {
            label: label.into(),
            hands,
        });
        self
    }

    /// Adds a set of points (object frame) drawn in `color` over every frame, named
    /// `label` in the legend.
    pub fn add_points(
        &mut self,
        label: impl Into<String>,
        points: &[Point3<f64>],
        color: [u8; 3],
    ) -> &mut Self {
        self.points.push(PointSet {
            label: label.into(),
            points: points.to_vec(),
            normals: None,
            color,
        });
        self
    }

    /// Adds surface points with their outward normals (an observed cloud), drawn in `color`
    /// over every frame while they face the camera, named `label` in the legend.
    pub fn add_surface_points(
        &mut self,
        label: impl Into<String>,
        points: &[SurfacePoint],
        color: [u8; 3],
    ) -> &mut Self {
        self.points.push(PointSet {
            label: label.into(),
            points: points.iter().map(|p| p.position).collect(),
            normals: Some(points.iter().map(|p| p.normal).collect()),
            color,
        });
        self
    }

    /// Adds an optimised grasp, labelled with its index, hands and total energy; an error
    /// when its poses are not 31 numbers each.
    pub fn add_grasp(&mut self, grasp: &GraspRecord) -> Result<&mut Self, HandError> {
        let hands = match grasp.hands {
            Active::Both => "both hands",
            Active::Left => "left hand",
            Active::Right => "right hand",
        };
        let label = format!(
            "grasp {} · {hands} · E = {:.4}",
            grasp.index, grasp.energy.total
        );
        let poses = grasp.poses()?;
        Ok(self.add_poses(label, &poses, grasp.hands))
    }

    /// The object mesh as drawn (after decimation).
    pub fn object(&self) -> &Mesh {
        &self.object
    }

    /// The grasps, in the order added.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The point sets, in the order added.
    pub fn point_sets(&self) -> &[PointSet] {
        &self.points
    }

    /// The viewer as a self-contained HTML fragment (a `<div>` with a `<canvas>`, a
    /// legend, a selector for several grasps and the inline script), with an id unique
    /// in this process (`dgv-…`).
    pub fn to_html(&self) -> String {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let data = self.data().to_string().replace("</", "<\\/");
        let id = format!(
            "dgv-{}-{:08x}",
            NEXT.fetch_add(1, Ordering::Relaxed),
            fnv1a(data.as_bytes()) as u32
        );
        let o = &self.options;
        let mut legend = format!(
            "<span><i style=\"background:{}\"></i>object</span>",
            css(o.object_color)
        );
        for side in Side::BOTH {
            if self.frames.iter().any(|f| f.hands[side].is_some()) {
                legend.push_str(&format!(
                    "<span><i style=\"background:{}\"></i>{side} hand</span>",
                    css(o.hand_colors[side])
                ));
            }
        }
        for set in &self.points {
            legend.push_str(&format!(
                "<span><i style=\"background:{};border-radius:50%\"></i>{}</span>",
                css(set.color),
                super::escape(&set.label)
            ));
        }
        let selector = if self.frames.len() > 1 {
            let options: String = self
                .frames
                .iter()
                .enumerate()
                .map(|(i, f)| format!("<option value=\"{i}\">{}</option>", super::escape(&f.label)))
                .collect();
            format!("<div class=\"dgv-pick\"><button type=\"button\">&#8249;</button><select>{options}</select><button type=\"button\">&#8250;</button></div>")
        } else {
            String::new()
        };
        format!(
            "<div class=\"dgv\" id=\"{id}\" style=\"display:inline-block;margin:4px;font:13px sans-serif;vertical-align:top\">\
             <style>#{id} canvas{{display:block;border:1px solid #ccc;cursor:grab;touch-action:none}}\
             #{id} .dgv-legend span{{margin-right:12px;white-space:nowrap}}\
             #{id} .dgv-legend i{{display:inline-block;width:10px;height:10px;margin-right:4px;border:1px solid #666}}\
             #{id} .dgv-note{{color:#666;font-size:11px}}</style>\
             {selector}<canvas width=\"{w}\" height=\"{h}\" style=\"width:{w}px;height:{h}px\"></canvas>\
             <div class=\"dgv-legend\">{legend}</div><div class=\"dgv-label\"></div>\
             <div class=\"dgv-note\">drag: turn · wheel: zoom · double-click: reset</div>\
             <script>{js}\ndgView(document.getElementById(\"{id}\"),{data});</script></div>",
            w = o.width,
            h = o.height,
            js = VIEWER_JS,
        )
    }

    fn data(&self) -> Value {
        let o = &self.options;
        let quantum = o.quantum;
        // The camera aims at what a frame draws: the object, the point sets and that grasp's
        // hands.
        let sphere = |hands: &[&Option<Mesh>]| {
            let mut points: Vec<&Point3<f64>> = self.object.vertices.iter().collect();
            for set in &self.points {
                points.extend(&set.points);
            }
            for m in hands.iter().copied().flatten() {
                points.extend(&m.vertices);
            }
            let (c, r) = bounding_sphere(&points);
            json!({ "centre": [c.x, c.y, c.z], "radius": r })
        };
        let coords = |points: &[Point3<f64>]| {
            let q: Vec<i64> = points
                .iter()
                .flat_map(|v| v.iter().map(|x| (x / quantum).round() as i64))
                .collect();
            pack(&q, 3)
        };
        let vertices = |m: &Mesh| coords(&m.vertices);
        let indices = |m: &Mesh| {
            pack(
                &m.faces
                    .iter()
                    .flatten()
                    .map(|&i| i as i64)
                    .collect::<Vec<_>>(),
                1,
            )
        };
        let part =
            |m: &Mesh, color: [u8; 3]| json!({ "v": vertices(m), "i": indices(m), "color": color });
        // A hand's faces are the same in every frame (same model, same tessellation).
        let hands: Vec<Value> = Side::BOTH
            .iter()
            .map(|&side| match self.frames.iter().find_map(|f| f.hands[side].as_ref()) {
                Some(m) => json!({ "name": side.name(), "i": indices(m), "color": o.hand_colors[side] }),
                None => Value::Null,
            })
            .collect();
        let frames: Vec<Value> = self
            .frames
            .iter()
            .map(|f| {
                let v: Vec<Value> = Side::BOTH
                    .iter()
                    .map(|&s| f.hands[s].as_ref().map_or(Value::Null, |m| vertices(m).into()))
                    .collect();
                json!({ "label": f.label, "v": v, "view": sphere(&[&f.hands.left, &f.hands.right]) })
            })
            .collect();
        let mut data = json!({
            "q": quantum,
            "view": sphere(&[]),
            "background": o.background,
            "object": part(&self.object, o.object_color),
            "hands": hands,
            "frames": frames,
            "force2d": o.force_2d,
        });
        // Only when there are points, so that viewers without any keep their exact data.
        if !self.points.is_empty() {
            let sets: Vec<Value> = self
                .points
                .iter()
                .map(|set| {
                    let mut v = json!({ "v": coords(&set.points), "color": set.color });
                    if let Some(normals) = &set.normals {
                        // Unit vectors to 1e-3 (about 0.06°), as differences like the positions.
                        let q: Vec<i64> = normals
                            .iter()
                            .flat_map(|n| n.iter().map(|x| (x * 1000.0).round() as i64))
                            .collect();
                        v["n"] = pack(&q, 3).into();
                    }
                    v
                })
                .collect();
            data["points"] =
                json!({ "sets": sets, "radius": o.point_radius, "lift": o.point_lift });
        }
        data
    }
}

/// One grasp as a viewer: the hands in `active` at `poses` around `object`.
pub fn view3d(
    hands: Bimanual<&HandModel>,
    object: &Mesh,
    poses: &Bimanual<HandPose>,
    active: Active,
    options: &ViewOptions,
) -> String {
    let mut scene = Scene::new(hands, object, options);
    scene.add_poses("", poses, active);
    scene.to_html()
}

/// One optimised grasp as a viewer (its parked hand, if any, not drawn); an error when its
/// poses are not poses.
pub fn grasp_view3d(
    hands: Bimanual<&HandModel>,
    object: &Mesh,
    grasp: &GraspRecord,
    options: &ViewOptions,
) -> Result<String, HandError> {
    let mut scene = Scene::new(hands, object, options);
    scene.add_grasp(grasp)?;
    Ok(scene.to_html())
}

/// Several grasps of one object in one viewer with a selector (the object stored once); an
/// error when a grasp's poses are not poses.
pub fn grasps_view3d(
    hands: Bimanual<&HandModel>,
    object: &Mesh,
    grasps: &[GraspRecord],
    options: &ViewOptions,
) -> Result<String, HandError> {
    let mut scene = Scene::new(hands, object, options);
    for g in grasps {
        scene.add_grasp(g)?;
    }
    Ok(scene.to_html())
}

/// Centre and radius of a sphere around `points` (box centre, farthest point); a unit
/// sphere for no points.
fn bounding_sphere(points: &[&Point3<f64>]) -> (Point3<f64>, f64) {
    if points.is_empty() {
        return (Point3::origin(), 1.0);
    }
    let mut min = *points[0];
    let mut max = min;
    for p in points {
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    let c = nalgebra::center(&min, &max);
    let r = points.iter().map(|p| (*p - c).norm()).fold(0.0, f64::max);
    (c, r.max(1e-3))
}

/// `values` as base64 of zigzag LEB128 varints of `values[k] − values[k − stride]`
/// (the first `stride` against 0): what the viewer's `unpack` reads.
pub(crate) fn pack(values: &[i64], stride: usize) -> String {
    let mut bytes = Vec::with_capacity(values.len() * 2);
    for (k, &v) in values.iter().enumerate() {
        let d = v - if k >= stride { values[k - stride] } else { 0 };
        let mut z = ((d << 1) ^ (d >> 63)) as u64;
        loop {
            let b = (z & 0x7f) as u8;
            z >>= 7;
            if z == 0 {
                bytes.push(b);
                break;
            }
            bytes.push(b | 0x80);
        }
    }
    base64(&bytes)
}

fn css(c: [u8; 3]) -> String {
    format!("rgb({},{},{})", c[0], c[1], c[2])
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

/// Standard base64 with padding (what `atob` reads).
pub(crate) fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// The viewer runtime: defines `dgView(root, data)` once per page.
const VIEWER_JS: &str = include_str!("viewer.js");
