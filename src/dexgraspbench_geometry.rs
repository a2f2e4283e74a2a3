//! BimanDexGraspBench's hand collision geometry (`dual_dummy_arm_shadow.xml` at 48ef8a6,
//! Menagerie's Shadow hand): boxes for the palm and the little finger's metacarpal, capsules
//! for the proximal and middle phalanges and the thumb, spheres for the thumb's base, hub and
//! middle, no knuckle geoms, and meshes for the five distal links. The validator's
//! `hand_geometry: dexgraspbench` swaps these in for our own primitives
//! (`models/*_hand.xml`), so that a grasp touches, and is pushed, where the benchmark's hand
//! touches it; the optimiser keeps ours. The body frames of both files are the same (the E3M5
//! kinematics), so every geom keeps the benchmark's pose in its body.
//!
//! The distal meshes are not shipped: each is rebuilt here from a table of its convex hull's
//! measurements (MuJoCo collides a mesh as its hull): 18 cross-sections along the link, each
//! by its support value in 16 directions of the cross-section's plane (mm). The rebuilt hull
//! stays within 0.5 mm of the original on the palmar side and within 1.0 mm elsewhere (the
//! nail's rim), and never more than 0.5 mm outside it.
use std::fmt::Write as _;

/// One collision primitive in a body's frame.
struct Prim {
    kind: &'static str,
    size: &'static str,
    pos: &'static str,
    quat: &'static str,
}

const fn prim(
    kind: &'static str,
    size: &'static str,
    pos: &'static str,
    quat: &'static str,
) -> Prim {
    Prim {
        kind,
        size,
        pos,
        quat,
    }
}

const ID: &str = "1 0 0 0";
const O: &str = "0 0 0";

/// The right palm's boxes (half sizes, position, orientation).
const RIGHT_PALM: [Prim; 8] = [
    prim("box", "0.031 0.0035 0.049", "0.011 0.0085 0.038", ID),
    prim("box", "0.018 0.0085 0.049", "-0.002 -0.0035 0.038", ID),
    prim("box", "0.013 0.0085 0.005", "0.029 -0.0035 0.082", ID),
    prim(
        "box",
        "0.013 0.007 0.009",
        "0.0265 -0.001 0.07",
        "0.987241 0.0990545 0.0124467 0.124052",
    ),
    prim("box", "0.0105 0.0135 0.012", "0.0315 -0.0085 0.001", ID),
    prim(
        "box",
        "0.011 0.0025 0.015",
        "0.0125 -0.015 0.004",
        "0.971338 0 0 -0.237703",
    ),
    prim("box", "0.009 0.012 0.002", "0.011 0 0.089", ID),
    prim("box", "0.01 0.012 0.02", "-0.03 0 0.009", ID),
];

/// The left palm's boxes, as the benchmark's file has them (its mirror image but for two).
const LEFT_PALM: [Prim; 8] = [
    prim("box", "0.031 0.0035 0.049", "-0.011 0.0085 0.038", ID),
    prim("box", "0.018 0.0085 0.049", "0.002 -0.0035 0.038", ID),
    prim("box", "0.013 0.0085 0.005", "-0.029 -0.0035 0.082", ID),
    prim(
        "box",
        "0.013 0.007 0.009",
        "-0.0265 -0.001 0.07",
        "0.987241 0.0990545 0.0124467 -0.124052",
    ),
    prim("box", "0.0105 0.0135 0.0112", "-0.0315 -0.0085 0.001", ID),
    prim(
        "box",
        "0.011 0.0025 0.015",
        "-0.0125 -0.015 0.004",
        "-0.971338 0 0 -0.237703",
    ),
    prim("box", "0.009 0.012 0.002", "-0.011 0 0.089", ID),
    prim("box", "0.01 0.012 0.02", "0.03 0 0.009", ID),
];

const PROXIMAL: Prim = prim("capsule", "0.009 0.02", "0 0 0.025", ID);
const MIDDLE: Prim = prim("capsule", "0.009 0.0125", "0 0 0.0125", ID);

/// The primitives of a link (unprefixed name) of the hand with `prefix`; the distal links
/// carry a mesh instead ([`distal_mesh`]).
fn primitives(prefix: &str, link: &str) -> Vec<&'static Prim> {
    const RIGHT_METACARPAL: Prim = prim("box", "0.011 0.012 0.025", "0.002 0 0.033", ID);
    const LEFT_METACARPAL: Prim = prim("box", "0.011 0.012 0.025", "-0.002 0 0.033", ID);
    const TH_BASE: Prim = prim("sphere", "0.013", O, ID);
    const TH_PROXIMAL: Prim = prim("capsule", "0.0105 0.009", "0 0 0.02", ID);
    const TH_HUB: Prim = prim("sphere", "0.011", O, ID);
    const TH_MIDDLE: [Prim; 2] = [
        prim("capsule", "0.009 0.009", "0 0 0.012", ID),
        prim("sphere", "0.01", "0 0 0.03", ID),
    ];
    let left = prefix == "lh_";
    match link {
        "palm" => (if left { &LEFT_PALM } else { &RIGHT_PALM })
            .iter()
            .collect(),
        "ffproximal" | "mfproximal" | "rfproximal" | "lfproximal" => vec![&PROXIMAL],
        "ffmiddle" | "mfmiddle" | "rfmiddle" | "lfmiddle" => vec![&MIDDLE],
        "lfmetacarpal" => vec![if left {
            &LEFT_METACARPAL
        } else {
            &RIGHT_METACARPAL
        }],
        "thbase" => vec![&TH_BASE],
        "thproximal" => vec![&TH_PROXIMAL],
        "thhub" => vec![&TH_HUB],
        "thmiddle" => TH_MIDDLE.iter().collect(),
        _ => vec![],
    }
}

/// The mesh a distal link carries: the fingers' or the thumb's.
fn distal_mesh(link: &str) -> Option<&'static str> {
    match link {
        "ffdistal" | "mfdistal" | "rfdistal" | "lfdistal" => Some("dgb_finger_distal"),
        "thdistal" => Some("dgb_thumb_distal"),
        _ => None,
    }
}

/// Directions of the support values: 16 at equal angles from +x towards +y.
const DIRECTIONS: usize = 16;

// Per cross-section: z, then the support value in each direction (mm), link frame.
const FINGER_DISTAL: [[f64; 17]; 18] = [
    [
        6.18, 6.14, 5.59, 4.27, 2.42, 0.35, 2.20, 4.14, 5.53, 6.12, 5.78, 4.67, 3.22, 1.96, 3.32,
        4.64, 5.79,
    ],
    [
        7.69, 8.54, 8.81, 8.02, 6.61, 4.60, 6.65, 8.24, 8.95, 8.60, 9.05, 8.96, 8.36, 7.34, 8.34,
        8.93, 9.00,
    ],
    [
        9.20, 8.54, 8.92, 8.74, 8.04, 6.93, 8.04, 8.73, 8.99, 8.60, 9.04, 8.95, 8.40, 7.34, 8.34,
        8.93, 8.97,
    ],
    [
        10.70, 8.47, 8.83, 8.66, 8.01, 7.01, 8.00, 8.65, 8.91, 8.52, 9.00, 8.92, 8.34, 7.33, 8.31,
        8.88, 8.93,
    ],
    [
        12.21, 8.36, 8.74, 8.58, 7.98, 7.01, 7.96, 8.57, 8.81, 8.41, 8.85, 8.83, 8.28, 7.29, 8.21,
        8.76, 8.81,
    ],
    [
        13.72, 8.24, 8.65, 8.49, 7.93, 7.01, 7.92, 8.49, 8.71, 8.30, 8.71, 8.67, 8.14, 7.20, 8.10,
        8.64, 8.68,
    ],
    [
        15.23, 8.13, 8.54, 8.41, 7.88, 7.01, 7.88, 8.42, 8.59, 8.19, 8.56, 8.50, 7.98, 7.09, 7.98,
        8.47, 8.53,
    ],
    [
        16.74, 7.99, 8.41, 8.33, 7.83, 7.00, 7.83, 8.34, 8.45, 8.06, 8.41, 8.31, 7.80, 6.93, 7.78,
        8.29, 8.32,
    ],
    [
        18.25, 7.85, 8.28, 8.23, 7.77, 7.00, 7.77, 8.22, 8.32, 7.91, 8.20, 8.09, 7.57, 6.73, 7.55,
        8.05, 8.12,
    ],
    [
        19.75, 7.71, 8.15, 8.11, 7.72, 6.99, 7.72, 8.11, 8.18, 7.76, 7.96, 7.84, 7.34, 6.51, 7.27,
        7.80, 7.89,
    ],
    [
        21.26, 7.56, 8.01, 7.99, 7.67, 6.86, 7.66, 7.99, 8.05, 7.60, 7.71, 7.51, 6.99, 6.23, 6.99,
        7.47, 7.66,
    ],
    [
        22.77, 7.38, 7.84, 7.87, 7.55, 6.73, 7.57, 7.87, 7.89, 7.44, 7.44, 7.17, 6.65, 5.93, 6.61,
        7.12, 7.39,
    ],
    [
        24.28, 7.19, 7.68, 7.75, 7.37, 6.61, 7.38, 7.76, 7.73, 7.26, 7.15, 6.81, 6.25, 5.56, 6.23,
        6.78, 7.09,
    ],
    [
        25.79, 7.01, 7.51, 7.63, 7.18, 6.48, 7.19, 7.64, 7.56, 7.07, 6.82, 6.40, 5.81, 5.17, 5.79,
        6.35, 6.78,
    ],
    [
        27.29, 6.83, 7.28, 7.42, 6.97, 6.35, 6.95, 7.42, 7.31, 6.87, 6.48, 5.97, 5.37, 4.72, 5.31,
        5.92, 6.44,
    ],
    [
        28.80, 6.34, 6.76, 7.00, 6.67, 6.23, 6.66, 7.05, 6.77, 6.40, 5.92, 5.38, 4.75, 4.18, 4.74,
        5.29, 5.91,
    ],
    [
        30.31, 5.24, 5.70, 6.46, 6.37, 6.10, 6.37, 6.45, 5.72, 5.36, 4.89, 4.29, 3.61, 3.02, 3.63,
        4.22, 4.94,
    ],
    [
        31.82, 2.64, 3.09, 3.60, 3.93, 4.25, 4.22, 3.59, 3.21, 2.78, 2.44, 1.90, 1.14, 0.52, 0.98,
        1.76, 2.33,
    ],
];
const THUMB_DISTAL: [[f64; 17]; 18] = [
    [
        9.68, 10.18, 10.64, 10.75, 9.74, 7.25, 7.84, 10.00, 10.67, 10.18, 10.31, 10.20, 9.44, 7.25,
        9.32, 10.08, 10.23,
    ],
    [
        11.16, 10.55, 11.08, 10.70, 10.06, 9.00, 10.05, 10.79, 11.09, 10.54, 10.86, 10.57, 9.91,
        8.71, 9.90, 10.63, 10.81,
    ],
    [
        12.64, 10.47, 11.00, 10.64, 10.02, 9.00, 10.01, 10.71, 11.01, 10.46, 10.73, 10.46, 9.83,
        8.77, 9.80, 10.51, 10.70,
    ],
    [
        14.11, 10.39, 10.92, 10.58, 9.99, 9.00, 9.98, 10.63, 10.93, 10.38, 10.61, 10.35, 9.67,
        8.65, 9.68, 10.38, 10.60,
    ],
    [
        15.59, 10.30, 10.84, 10.52, 9.95, 9.00, 9.94, 10.55, 10.85, 10.31, 10.48, 10.19, 9.49,
        8.50, 9.50, 10.17, 10.49,
    ],
    [
        17.07, 10.20, 10.76, 10.45, 9.92, 9.00, 9.91, 10.47, 10.76, 10.22, 10.31, 10.01, 9.30,
        8.32, 9.31, 9.96, 10.32,
    ],
    [
        18.55, 10.11, 10.68, 10.39, 9.88, 9.00, 9.87, 10.39, 10.65, 10.11, 10.12, 9.78, 9.05, 8.12,
        9.03, 9.73, 10.13,
    ],
    [
        20.02, 10.00, 10.57, 10.32, 9.85, 8.98, 9.83, 10.31, 10.55, 10.00, 9.93, 9.50, 8.76, 7.84,
        8.74, 9.51, 9.95,
    ],
    [
        21.50, 9.90, 10.46, 10.25, 9.76, 8.83, 9.76, 10.23, 10.44, 9.89, 9.73, 9.23, 8.48, 7.53,
        8.44, 9.25, 9.74,
    ],
    [
        22.98, 9.78, 10.35, 10.16, 9.57, 8.69, 9.58, 10.14, 10.34, 9.78, 9.47, 8.91, 8.10, 7.20,
        8.12, 8.91, 9.48,
    ],
    [
        24.46, 9.65, 10.23, 10.07, 9.38, 8.54, 9.39, 10.06, 10.23, 9.66, 9.19, 8.55, 7.71, 6.82,
        7.72, 8.56, 9.21,
    ],
    [
        25.93, 9.52, 10.12, 9.98, 9.19, 8.39, 9.19, 9.98, 10.12, 9.53, 8.91, 8.17, 7.29, 6.39,
        7.29, 8.17, 8.95,
    ],
    [
        27.41, 9.39, 9.96, 9.88, 9.00, 8.24, 9.00, 9.88, 9.98, 9.38, 8.63, 7.73, 6.80, 5.94, 6.79,
        7.74, 8.61,
    ],
    [
        28.89, 8.97, 9.66, 9.64, 8.81, 8.09, 8.81, 9.65, 9.71, 9.07, 8.21, 7.29, 6.32, 5.44, 6.29,
        7.31, 8.22,
    ],
    [
        30.37, 8.35, 9.17, 9.40, 8.62, 7.94, 8.62, 9.41, 9.19, 8.38, 7.55, 6.60, 5.58, 4.89, 5.60,
        6.55, 7.53,
    ],
    [
        31.84, 7.21, 8.68, 9.16, 8.43, 7.79, 8.43, 9.16, 8.66, 7.19, 6.35, 5.41, 4.48, 3.97, 4.50,
        5.41, 6.32,
    ],
    [
        33.32, 5.79, 7.75, 8.65, 8.24, 7.64, 8.24, 8.60, 7.72, 5.68, 4.50, 3.64, 2.90, 2.62, 2.99,
        3.69, 4.49,
    ],
    [
        34.80, 2.44, 5.05, 6.88, 7.67, 7.42, 7.52, 6.74, 4.94, 2.38, 0.68, -0.16, -0.74, -0.81,
        -0.75, -0.23, 0.67,
    ],
];

/// The hull's vertices (m): in each cross-section, where the support lines of neighbouring
/// directions meet.
fn hull_vertices(table: &[[f64; 17]]) -> Vec<[f64; 3]> {
    let angle = |j: usize| 2.0 * std::f64::consts::PI * j as f64 / DIRECTIONS as f64;
    let mut out = Vec::with_capacity(table.len() * DIRECTIONS);
    for row in table {
        let z = row[0] * 1e-3;
        for j in 0..DIRECTIONS {
            let k = (j + 1) % DIRECTIONS;
            let (a, b) = (angle(j), angle(k));
            let (h1, h2) = (row[1 + j] * 1e-3, row[1 + k] * 1e-3);
            // Solve [cos a, sin a; cos b, sin b] · (x, y) = (h1, h2).
            let det = a.cos() * b.sin() - a.sin() * b.cos();
            let x = (h1 * b.sin() - h2 * a.sin()) / det;
            let y = (a.cos() * h2 - b.cos() * h1) / det;
            out.push([x, y, z]);
        }
    }
    out
}

/// Our hand file `mjcf` (prefix `rh_` or `lh_`) with its collision geoms replaced by the
/// benchmark's.
pub fn apply(mjcf: &str, prefix: &str) -> String {
    let mut out = String::with_capacity(mjcf.len() + 40_000);
    let own_geom = format!("<geom name=\"{prefix}");
    let body_open = format!("<body name=\"{prefix}");
    for line in mjcf.lines() {
        if line.trim_start().starts_with(&own_geom) {
            continue;
        }
        if line.trim_start().starts_with("<worldbody") {
            out.push_str("  <asset>\n");
            for (name, table) in [
                ("dgb_finger_distal", &FINGER_DISTAL[..]),
                ("dgb_thumb_distal", &THUMB_DISTAL[..]),
            ] {
                let _ = write!(out, "    <mesh name=\"{prefix}{name}\" vertex=\"");
                for (i, v) in hull_vertices(table).iter().enumerate() {
                    let sep = if i == 0 { "" } else { " " };
                    let _ = write!(out, "{sep}{} {} {}", v[0], v[1], v[2]);
                }
                out.push_str("\"/>\n");
            }
            out.push_str("  </asset>\n");
        }
        out.push_str(line);
        out.push('\n');
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed.strip_prefix(&body_open) {
            let link = rest.split('"').next().unwrap_or("");
            let indent = " ".repeat(line.len() - trimmed.len() + 2);
            for (k, p) in primitives(prefix, link).iter().enumerate() {
                let _ = writeln!(
                    out,
                    "{indent}<geom name=\"{prefix}{link}_dgb{k}\" type=\"{}\" size=\"{}\" pos=\"{}\" quat=\"{}\"/>",
                    p.kind, p.size, p.pos, p.quat
                );
            }
            if let Some(mesh) = distal_mesh(link) {
                let _ = writeln!(
                    out,
                    "{indent}<geom name=\"{prefix}{link}_dgb0\" type=\"mesh\" mesh=\"{prefix}{mesh}\"/>"
                );
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_link_but_the_knuckles_gets_the_benchmarks_geoms() {
        for (side, prefix) in [
            (crate::hand::Side::Right, "rh_"),
            (crate::hand::Side::Left, "lh_"),
        ] {
            let ours = crate::hand::mjcf(side);
            let theirs = apply(ours, prefix);
            assert_eq!(
                theirs.matches("<geom name=").count(),
                8 + 4 * 2 + 1 + 5 + 1 + 1 + 1 + 2
            );
            assert!(!theirs.contains(&format!("name=\"{prefix}ffknuckle\" type")));
            assert_eq!(theirs.matches("type=\"mesh\"").count(), 5);
            mujoco_rs::prelude::MjSpec::from_xml_string(&theirs)
                .expect("the swapped hand compiles");
        }
    }

    #[test]
    fn the_rebuilt_distal_hull_keeps_its_measured_extents() {
        let v = hull_vertices(&FINGER_DISTAL);
        let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
        for p in &v {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        // The measured link: x ±8.6 mm, palmar side 7.3 mm below the axis, z 6–32 mm.
        assert!(
            (lo[0] + 0.0086).abs() < 6e-4 && (hi[0] - 0.0086).abs() < 6e-4,
            "{lo:?} {hi:?}"
        );
        assert!((lo[1] + 0.0073).abs() < 6e-4, "{lo:?}");
        assert!(
            (lo[2] - 0.0062).abs() < 1e-4 && (hi[2] - 0.0318).abs() < 1e-4,
            "{lo:?} {hi:?}"
        );
    }
}
