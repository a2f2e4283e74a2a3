//! Tests of the report pieces: tessellation of the hands' primitives, decimation, the 3D
//! viewer fragment (and, with Chromium installed, its rendering), SVG plots, the page.
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{can, hands, temp_dir};
use dualgrasp::energy::{Active, Bimanual, EnergyBreakdown, Variant};
use dualgrasp::hand::*;
use dualgrasp::object::{embedded, Mesh};
use dualgrasp::optimize::{optimize_variant, parked_pose, HistoryRow, OptimizeSettings};
use dualgrasp::report::tessellate::{
    capsule, cuboid, decimate, hand_mesh, shape_mesh, sphere, Tessellation,
};
use dualgrasp::report::*;
use dualgrasp::run::record::GraspRecord;
use nalgebra::{Matrix3, Rotation3, Vector3};

fn assert_closed(m: &Mesh, what: &str) {
    let t = m.topology();
    assert!(
        t.is_watertight() && t.misoriented_edges == 0,
        "{what}: {t:?}"
    );
    assert!(m.signed_volume() > 0.0, "{what}: outward orientation");
}

#[test]
fn primitives_are_closed_with_vertices_on_the_surface() {
    for t in [
        Tessellation {
            rings: 2,
            segments: 3,
        },
        Tessellation::default(),
        Tessellation {
            rings: 16,
            segments: 40,
        },
    ] {
        let (r, h) = (0.01, 0.02);
        let s = sphere(r, t);
        assert_eq!(s.vertices.len(), 2 + (t.rings - 1) * t.segments, "{t:?}");
        assert_eq!(s.faces.len(), 2 * t.segments * (t.rings - 1));
        assert_closed(&s, "sphere");
        assert!(s
            .vertices
            .iter()
            .all(|v| (v.coords.norm() - r).abs() < 1e-12));
        assert!(s.signed_volume() <= 4.0 / 3.0 * std::f64::consts::PI * r.powi(3));

        let c = capsule(r, h, t);
        assert_eq!(c.vertices.len(), 2 + t.rings * t.segments, "{t:?}");
        assert_closed(&c, "capsule");
        for v in &c.vertices {
            let axis = Vector3::new(0.0, 0.0, v.z.clamp(-h, h));
            assert!(
                ((v.coords - axis).norm() - r).abs() < 1e-12,
                "capsule vertex {v:?} off the surface"
            );
        }
        let full = std::f64::consts::PI * r * r * (2.0 * h + 4.0 / 3.0 * r);
        assert!(
            c.signed_volume() <= full && (t.rings < 8 || c.signed_volume() > 0.85 * full),
            "{} of {full}",
            c.signed_volume()
        );
    }
    let half = Vector3::new(0.01, 0.02, 0.03);
    let b = cuboid(&half);
    assert_eq!((b.vertices.len(), b.faces.len()), (8, 12));
    assert_closed(&b, "box");
    assert!((b.signed_volume() - 8.0 * half.x * half.y * half.z).abs() < 1e-15);
    // Odd or too small counts are rounded up rather than producing open meshes.
    assert_closed(
        &sphere(
            1.0,
            Tessellation {
                rings: 3,
                segments: 1,
            },
        ),
        "sphere from odd rings",
    );
}

#[test]
fn hand_meshes_lie_on_the_collision_geoms() {
    let t = Tessellation::default();
    for side in Side::BOTH {
        let hand = hands()[side];
        let pose = HandPose::from_rotation(
            Vector3::new(0.1, -0.05, 0.2),
            &Rotation3::from_euler_angles(0.3, -0.4, 1.1).into_inner(),
            flexed_pose(),
        );
        let m = hand_mesh(hand, &pose, t);
        let mut frames = LinkFrames::new(hand);
        hand.forward_with_geoms(&pose, &mut frames);
        let mut start = 0;
        for (g, geom) in hand.geoms().iter().enumerate() {
            let n = shape_mesh(&geom.shape, t).vertices.len();
            assert!((8..=2 + t.rings * t.segments).contains(&n));
            for v in &m.vertices[start..start + n] {
                let (d, _) = hand.geom_signed_distance(&frames, g, &v.coords);
                assert!(
                    d.abs() < 1e-9,
                    "{side} geom {} vertex {d} m off its surface",
                    geom.name
                );
            }
            start += n;
        }
        assert_eq!(start, m.vertices.len());
        // One closed piece per geom; the faces do not depend on the pose.
        assert_eq!(m.topology().boundary_edges, 0);
        let other = hand_mesh(hand, &HandPose::default(), t);
        assert_eq!(other.faces, m.faces);
    }
}

#[test]
fn decimation_caps_the_faces_and_keeps_the_shape() {
    let fine = sphere(
        0.05,
        Tessellation {
            rings: 200,
            segments: 200,
        },
    );
    assert!(fine.faces.len() > 39_000);
    let d = decimate(&fine, 5000);
    assert!(
        (1000..=5000).contains(&d.faces.len()),
        "{} faces",
        d.faces.len()
    );
    let (a, b) = (fine.bounds(), d.bounds());
    assert!(
        (a.min - b.min).norm() < 0.005 && (a.max - b.max).norm() < 0.005,
        "{a:?} vs {b:?}"
    );
    assert!(d
        .faces
        .iter()
        .flatten()
        .all(|&i| (i as usize) < d.vertices.len()));
    let can = embedded("can").unwrap();
    assert_eq!(decimate(&can, 20_000), can);
}

/// A grasp record beside the can: open hands, palms facing each other across x = 0.
fn hand_placed_grasp(hands_active: Active) -> GraspRecord {
    let left = HandPose::from_rotation(
        Vector3::new(-0.09, 0.0, 0.0),
        &Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        OPEN_POSE,
    );
    let mut right = HandPose::from_rotation(
        Vector3::new(0.09, 0.0, 0.0),
        &Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        OPEN_POSE,
    );
    if hands_active == Active::Left {
        right = parked_pose(hands().right);
    }
    GraspRecord {
        index: 3,
        left: left.to_vec(),
        right: right.to_vec(),
        contacts: Bimanual::new([0, 1, 2, 3], [0, 1, 2, 3]),
        energy: EnergyBreakdown::default(),
        initial_energy: EnergyBreakdown::default(),
        acceptance: 0.0,
        hands: hands_active,
        log_gains: [0.0; 8],
        closing: None,
    }
}

#[test]
fn viewer_fragment_is_self_contained_and_leaves_a_parked_hand_out() {
    let can = embedded("can").unwrap();
    let opts = ViewOptions::default();
    let mut scene = Scene::new(hands(), &can, &opts);
    scene
        .add_grasp(&hand_placed_grasp(Active::Both))
        .unwrap()
        .add_grasp(&hand_placed_grasp(Active::Left))
        .unwrap();
    let f = scene.frames();
    assert!(f[0].hands.left.is_some() && f[0].hands.right.is_some());
    assert!(
        f[1].hands.left.is_some() && f[1].hands.right.is_none(),
        "the parked right hand is not drawn"
    );
    assert!(f[1].label.contains("grasp 3") && f[1].label.contains("left hand"));

    let one = grasp_view3d(hands(), &can, &hand_placed_grasp(Active::Left), &opts).unwrap();
    assert!(!one.contains("right hand") && one.contains("left hand") && !one.contains("<select"));
    let two = scene.to_html();
    assert!(two.contains("<select") && two.contains("<canvas"));
    for html in [&one, &two] {
        assert!(
            !html.contains("http:") && !html.contains("https:") && !html.contains(" src="),
            "no external resources"
        );
        assert!(html.contains("dgView(document.getElementById("));
        // The embedded JSON cannot end the script early.
        assert_eq!(html.matches("</script>").count(), 1);
    }
    let id = |h: &str| {
        h.split("id=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .to_string()
    };
    assert_ne!(
        id(&one),
        id(&grasp_view3d(hands(), &can, &hand_placed_grasp(Active::Left), &opts).unwrap()),
        "unique ids"
    );
    // Compact: two grasps of both hands and a can well under 100 kB.
    assert!(two.len() < 100_000, "{} bytes", two.len());
}

// --- plots -------------------------------------------------------------------------------

/// Checks XML well-formedness: tags nest and close, attributes are quoted, `&` starts an
/// entity, one root element.
fn assert_well_formed(xml: &str) {
    let mut stack: Vec<&str> = Vec::new();
    let mut roots = 0;
    let mut rest = xml;
    while let Some(lt) = rest.find('<') {
        check_text(&rest[..lt]);
        let end = rest[lt..].find('>').expect("unclosed tag") + lt;
        let tag = &rest[lt + 1..end];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop(), Some(name.trim()), "mismatched </{name}>");
        } else {
            let self_closing = tag.ends_with('/');
            let body = tag.trim_end_matches('/');
            let name = body.split_whitespace().next().expect("empty tag");
            check_attributes(&body[name.len()..]);
            if stack.is_empty() {
                roots += 1;
            }
            if !self_closing {
                stack.push(name);
            }
        }
        rest = &rest[end + 1..];
    }
    check_text(rest);
    assert!(stack.is_empty(), "unclosed {stack:?}");
    assert_eq!(roots, 1);
}

fn check_text(text: &str) {
    for (i, _) in text.match_indices('&') {
        let entity = &text[i..text[i..].find(';').map_or(text.len(), |j| i + j + 1)];
        assert!(
            ["&amp;", "&lt;", "&gt;", "&quot;", "&#39;"].contains(&entity),
            "bad entity {entity}"
        );
    }
}

fn check_attributes(mut s: &str) {
    loop {
        s = s.trim_start();
        if s.is_empty() {
            return;
        }
        let eq = s.find('=').expect("attribute without value");
        assert!(
            s[..eq]
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == ':'),
            "attribute name {:?}",
            &s[..eq]
        );
        let v = &s[eq + 1..];
        assert!(v.starts_with('"'), "unquoted attribute in {s}");
        let close = v[1..].find('"').expect("unterminated attribute") + 1;
        check_text(&v[1..close]);
        assert!(!v[1..close].contains('<'));
        s = &v[close + 1..];
    }
}

fn series(n: usize) -> Vec<Series> {
    (0..n)
        .map(|k| {
            Series::new(
                format!("s{k} <&>"),
                (0..20)
                    .map(|i| (i as f64 * 50.0, (k + 1) as f64 * (-0.1 * i as f64).exp()))
                    .collect(),
            )
        })
        .collect()
}

#[test]
fn plots_are_well_formed_with_one_polyline_per_series() {
    for log_y in [false, true] {
        for n in [1, 3, 12] {
            let svg = line_plot("Energy & co", "iteration", "E <mean>", &series(n), log_y);
            assert_well_formed(&svg);
            assert_eq!(svg.matches("<polyline").count(), n);
            assert!(svg.contains("Energy &amp; co") && svg.contains("s0 &lt;&amp;&gt;"));
            assert!(!svg.contains("NaN") && !svg.contains("inf"));
            assert!(!svg.contains("left out"));
        }
    }
    // Constant and single-point series still get finite axes.
    let flat = [
        Series::new("flat", vec![(0.0, 2.0), (10.0, 2.0)]),
        Series::new("dot", vec![(5.0, 2.0)]),
    ];
    for log_y in [false, true] {
        let svg = line_plot("", "", "", &flat, log_y);
        assert_well_formed(&svg);
        assert!(!svg.contains("NaN") && svg.contains("<circle"));
    }
    let empty = line_plot("none", "x", "y", &[], true);
    assert_well_formed(&empty);
    assert!(empty.contains("no data"));
}

#[test]
fn log_plots_leave_out_non_positive_values() {
    let s = [
        Series::new(
            "mixed",
            vec![
                (0.0, 1.0),
                (1.0, 0.0),
                (2.0, -3.0),
                (3.0, 0.01),
                (4.0, f64::NAN),
            ],
        ),
        Series::new("never positive", vec![(0.0, 0.0), (1.0, -1.0)]),
    ];
    let svg = line_plot("log", "x", "y", &s, true);
    assert_well_formed(&svg);
    assert_eq!(
        svg.matches("<polyline").count(),
        1,
        "only the series with positive values is drawn"
    );
    assert!(svg.contains("never positive (no data)"));
    assert!(svg.contains("5 point(s) left out"), "{svg}");
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    // 0.01 … 1: decades −2 … 0 labelled.
    assert!(svg.contains(">-2</tspan>") && svg.contains(">0</tspan>"));
    // On a linear axis the same points are all drawable but the NaN.
    let lin = line_plot("lin", "x", "y", &s, false);
    assert_eq!(lin.matches("<polyline").count(), 2);
    assert!(lin.contains("1 point(s) left out"));
}

#[test]
fn energy_history_plot_skips_terms_that_stay_zero() {
    let history: Vec<HistoryRow> = (0..5)
        .map(|i| {
            let mean = EnergyBreakdown {
                dis: 0.5 / (i + 1) as f64,
                fc: 1.0,
                pen: if i == 2 { 0.01 } else { 0.0 },
                total: 2.0,
                ..Default::default()
            };
            HistoryRow {
                iteration: 25 * i,
                temperature: 18.0,
                step: 0.005,
                acceptance: 0.5,
                best_total: 1.0,
                mean,
            }
        })
        .collect();
    let names: Vec<String> = energy_history_series(&history)
        .into_iter()
        .map(|s| s.name)
        .collect();
    assert_eq!(names, ["E_dis", "E_fc", "E_pen", "total (weighted)"]);
    let svg = energy_history_plot("can", &history);
    assert_well_formed(&svg);
    assert_eq!(svg.matches("<polyline").count(), 4);
    assert!(
        svg.contains("4 point(s) left out"),
        "E_pen's zeros are left out on the log axis"
    );
}

// --- page --------------------------------------------------------------------------------

#[test]
fn page_is_one_document_with_sections_and_tables() {
    let mut page = Page::new("Report <can>");
    page.section("Summary")
        .paragraph("a & b")
        .table(
            &["variant", "success %"],
            &[vec!["baseline", "42.5"], vec!["sep <x>", "7"]],
        )
        .section("From markdown")
        .markdown_table("Intro line.\n\n| a | b |\n|---|--:|\n| 1 | x |\n| 2 |\n\nAfter.")
        .raw("<svg class=\"plot\"></svg>");
    let html = page.finish();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert_eq!(html.matches("<html").count(), 1);
    assert_eq!(html.matches("<section").count(), 2);
    assert_eq!(html.matches("</section>").count(), 2);
    assert_eq!(html.matches("<table>").count(), 2);
    assert!(
        html.contains("<title>Report &lt;can&gt;</title>")
            && html.contains("<td>sep &lt;x&gt;</td>")
    );
    assert!(html.contains("<td class=\"num\">42.5</td>") && html.contains("<p>a &amp; b</p>"));
    assert!(
        html.contains("<p>Intro line.</p>")
            && html.contains("<p>After.</p>")
            && html.contains("<th>b</th>")
    );
    assert!(html.contains("<nav><a href=\"#s1-summary\">"));
    assert!(!html.contains("http"), "no external resources");
}

// --- rendering in Chromium ----------------------------------------------------------------

/// The Chromium (or Chrome) binary: `$CHROMIUM`, or the first of the usual names on PATH;
/// `None` (tests skip, saying why) when there is none.
pub(crate) fn chromium() -> Option<PathBuf> {
    let found = match std::env::var_os("CHROMIUM") {
        Some(p) => Some(PathBuf::from(p)).filter(|p| p.is_file()),
        None => std::env::var_os("PATH").and_then(|path| {
            [
                "chromium",
                "chromium-browser",
                "google-chrome",
                "google-chrome-stable",
            ]
            .iter()
            .flat_map(|name| std::env::split_paths(&path).map(move |dir| dir.join(name)))
            .find(|p| p.is_file())
        }),
    };
    if found.is_none() {
        eprintln!("skipped: chromium not found ($CHROMIUM or PATH); install it, e.g. `apt-get install -y chromium`");
    }
    found
}

/// Runs headless Chromium (software WebGL, 1200 × 900, its own profile in `profile`) on
/// `url` with the extra arguments `args`, returning its stdout; at most 60 s.
fn run_chromium(chromium: &Path, args: &[String], url: &str, profile: &Path) -> String {
    let mut child = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
        ])
        .args([
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
            "--window-size=1200,900",
            "--no-first-run",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(url)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start chromium");
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut s).map(|_| s)
    });
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "chromium failed: {status}");
            break;
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium took more than 60 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    reader.join().unwrap().unwrap_or_default()
}

/// Screenshots `url` to `png`.
pub(crate) fn screenshot(chromium: &Path, url: &str, png: &Path, profile: &Path) {
    run_chromium(
        chromium,
        &[format!("--screenshot={}", png.display())],
        url,
        profile,
    );
    assert!(png.is_file(), "chromium wrote no screenshot");
}

/// Counts of pixels near the hue of each of `colors` (saturated pixels only; shading
/// scales the colour, which keeps its hue and saturation).
pub(crate) fn hue_counts(png: &Path, colors: &[[u8; 3]]) -> (Vec<usize>, usize) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{:?}", info.color_type);
    let hue_sat = |c: [f64; 3]| {
        let (max, min) = (c[0].max(c[1]).max(c[2]), c[0].min(c[1]).min(c[2]));
        let d = max - min;
        if max <= 0.0 || d <= 0.0 {
            return (0.0, 0.0);
        }
        let h = if max == c[0] {
            ((c[1] - c[2]) / d).rem_euclid(6.0)
        } else if max == c[1] {
            (c[2] - c[0]) / d + 2.0
        } else {
            (c[0] - c[1]) / d + 4.0
        };
        (60.0 * h, d / max)
    };
    let targets: Vec<f64> = colors.iter().map(|c| hue_sat(c.map(f64::from)).0).collect();
    let mut counts = vec![0; colors.len()];
    let mut distinct = std::collections::HashSet::new();
    for px in buf[..info.buffer_size()].chunks(channels) {
        distinct.insert([px[0], px[1], px[2]]);
        let (h, s) = hue_sat([px[0], px[1], px[2]].map(f64::from));
        if s < 0.25 {
            continue;
        }
        for (k, t) in targets.iter().enumerate() {
            let dh = (h - t).abs();
            if dh.min(360.0 - dh) < 12.0 {
                counts[k] += 1;
            }
        }
    }
    (counts, distinct.len())
}

/// A real grasp of the embedded can (baseline energy, a short anneal) in a viewer on a
/// page, screenshot by headless Chromium with WebGL and with the 2D-canvas fallback: the
/// object and both hands show in their colours. Skips when Chromium is not installed.
#[test]
fn chromium_renders_the_grasp_viewer() {
    let Some(chromium) = chromium() else { return };
    let settings = OptimizeSettings {
        iters: 1500,
        batch: 3,
        seed: 1,
        threads: 2,
        record_every: 50,
        ..Default::default()
    };
    let r = optimize_variant(
        can(),
        hands(),
        Variant::Baseline,
        &Variant::Baseline.config(),
        &settings,
        &mut (),
    )
    .unwrap();
    let mut grasps = r.grasps.clone();
    grasps.sort_by(|a, b| a.energy.total.total_cmp(&b.energy.total));
    eprintln!(
        "report: best of 3 grasps E = {:.4}, E_dis = {:.4} m",
        grasps[0].energy.total, grasps[0].energy.dis
    );

    let opts = ViewOptions {
        width: 640,
        height: 480,
        ..Default::default()
    };
    let mut page = Page::new("Viewer test: can");
    page.section("Grasps")
        .raw(&grasps_view3d(hands(), &can().mesh, &grasps, &opts).unwrap());
    page.raw(&energy_history_plot("Energy", &r.history));
    let dir = temp_dir("report-chromium");
    let html = dir.join("report.html");
    std::fs::write(&html, page.finish()).unwrap();

    let colors = [
        opts.object_color,
        opts.hand_colors.left,
        opts.hand_colors.right,
    ];
    for (mode, hash) in [("webgl", ""), ("2d", "#dg2d")] {
        let png = dir.join(format!("{mode}.png"));
        let t0 = Instant::now();
        screenshot(
            &chromium,
            &format!("file://{}{hash}", html.display()),
            &png,
            &dir.join(format!("profile-{mode}")),
        );
        let (counts, distinct) = hue_counts(&png, &colors);
        eprintln!(
            "report: {mode} screenshot {} in {:.1} s: object/left/right pixels {counts:?}, {distinct} colours",
            png.display(),
            t0.elapsed().as_secs_f64()
        );
        assert!(
            distinct > 50,
            "{mode}: the page looks blank ({distinct} colours)"
        );
        for (name, n) in ["object", "left hand", "right hand"].iter().zip(&counts) {
            assert!(*n > 800, "{mode}: only {n} pixels of the {name} colour");
        }
    }
}

/// Synthetic drag, wheel and grasp selection in headless Chromium: after each the canvas
/// draws differently, the label follows the selection, and no script error occurs.
#[test]
fn chromium_viewer_turns_zooms_and_switches_grasps() {
    let Some(chromium) = chromium() else { return };
    let can = embedded("can").unwrap();
    let mut second = hand_placed_grasp(Active::Left);
    second.index = 4;
    let viewer = grasps_view3d(
        hands(),
        &can,
        &[hand_placed_grasp(Active::Both), second],
        &ViewOptions::default(),
    )
    .unwrap();
    // Synchronous (the viewer redraws on the next animation frame; `root.dgv.draw()` now),
    // so the DOM is final when Chromium dumps it.
    let probe = r#"<pre id="log"></pre><script>
const log = [], root = document.querySelector(".dgv"), cv = root.querySelector("canvas");
const shot = () => { root.dgv.draw(); return cv.toDataURL(); };
const at = (x, y) => ({ clientX: x, clientY: y, pointerId: 1, bubbles: true });
try {
  const a = shot();
  cv.dispatchEvent(new PointerEvent("pointerdown", at(100, 100)));
  cv.dispatchEvent(new PointerEvent("pointermove", at(160, 130)));
  cv.dispatchEvent(new PointerEvent("pointerup", at(160, 130)));
  const b = shot();
  log.push(b !== a ? "turned" : "same after drag");
  cv.dispatchEvent(new WheelEvent("wheel", { deltaY: -400, bubbles: true, cancelable: true }));
  const c = shot();
  log.push(c !== b ? "zoomed" : "same after wheel");
  const pick = root.querySelector("select");
  pick.value = "1";
  pick.dispatchEvent(new Event("change"));
  log.push(shot() !== c ? "switched" : "same after switch");
  log.push("label: " + root.querySelector(".dgv-label").textContent);
  root.querySelector(".dgv-pick button").click();
  shot();
  log.push("back: " + root.querySelector(".dgv-label").textContent);
  document.getElementById("log").textContent = log.join(" | ") + " | done";
} catch (e) {
  document.getElementById("log").textContent = "error: " + e;
}
</script>"#;
    // Errors are caught from before the viewer's script runs.
    let catcher =
        "<script>window.addEventListener('error', e => document.title = 'script error: ' + e.message);</script>";
    let mut page = Page::new("interaction");
    page.raw(catcher).raw(&viewer).raw(probe);
    let dir = temp_dir("report-chromium-interaction");
    let html = dir.join("page.html");
    std::fs::write(&html, page.finish()).unwrap();
    let args = ["--dump-dom".to_string()];
    let dom = run_chromium(
        &chromium,
        &args,
        &format!("file://{}", html.display()),
        &dir.join("profile"),
    );
    let log = dom
        .split("<pre id=\"log\">")
        .nth(1)
        .and_then(|s| s.split("</pre>").next())
        .unwrap_or("");
    eprintln!("report: interaction log {log:?}");
    let title = dom
        .split("<title>")
        .nth(1)
        .and_then(|s| s.split("</title>").next())
        .unwrap_or("");
    assert_eq!(
        title, "interaction",
        "the page's title is replaced by the first script error"
    );
    assert!(log.ends_with("done"), "probe did not finish: {log:?}");
    for want in [
        "turned",
        "zoomed",
        "switched",
        "label: grasp 4 · left hand",
        "back: grasp 3 · both hands",
    ] {
        assert!(log.contains(want), "{want:?} missing from {log:?}");
    }
}
