//! `pipeline observe` end to end, and the pieces it adds to the library: the PLY point-cloud
//! writer, the GPIS quality figures, point sets in the 3D viewer.
use std::path::{Path, PathBuf};

use crate::common::{pipeline, temp_dir, text};
use dualgrasp::object::{point_cloud_ply, Mesh, SurfacePoint};
use dualgrasp::partial::observe::{default_views, observe, Sensor};
use dualgrasp::report::{Scene, ViewOptions};
use nalgebra::{Point3, Vector3};

/// The colours `pipeline observe` draws the points of views 1, 2, 3 in.
const VIEW_COLORS: [[u8; 3]; 3] = [[215, 60, 40], [40, 110, 215], [235, 165, 20]];

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&read(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Runs `pipeline observe --quiet --out OUT` with `extra`, expecting success.
fn observe_into(out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["observe", "--quiet", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = pipeline(&args);
    assert!(o.status.success(), "{}", text(&o));
    text(&o)
}

/// An ASCII PLY cloud as the observe command writes it, checked line by line: the header
/// declares `x y z nx ny nz` doubles, and exactly that many points follow, all finite with
/// unit normals.
fn parse_cloud(ply: &str) -> Vec<SurfacePoint> {
    let (header, body) = ply.split_once("end_header\n").expect("an end_header line");
    let mut lines = header.lines();
    assert_eq!(lines.next(), Some("ply"));
    assert_eq!(lines.next(), Some("format ascii 1.0"));
    let mut count = None;
    let mut properties = Vec::new();
    for line in lines {
        let tok: Vec<&str> = line.split_whitespace().collect();
        match tok.as_slice() {
            ["comment", ..] => {}
            ["element", "vertex", n] => count = Some(n.parse::<usize>().unwrap()),
            ["property", "double", name] => properties.push(name.to_string()),
            _ => panic!("unexpected header line {line:?}"),
        }
    }
    assert_eq!(properties, ["x", "y", "z", "nx", "ny", "nz"]);
    let points: Vec<SurfacePoint> = body
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            assert_eq!(v.len(), 6, "{l:?}");
            assert!(v.iter().all(|x| x.is_finite()), "{l:?}");
            SurfacePoint {
                position: Point3::new(v[0], v[1], v[2]),
                normal: Vector3::new(v[3], v[4], v[5]),
            }
        })
        .collect();
    assert_eq!(
        Some(points.len()),
        count,
        "points after the header vs the declared count"
    );
    assert!(points.iter().all(|p| (p.normal.norm() - 1.0).abs() < 1e-5));
    points
}

#[test]
fn observe_writes_clouds_figures_and_an_offline_page_for_one_and_three_views() {
    let dir = temp_dir("observe_cli");
    let out = dir.join("out");
    let stdout = observe_into(&out, &["--objects", "can", "--views", "1,3"]);
    eprintln!("{stdout}");
    let can = out.join("can");
    let summary = json(&can.join("observe.json"));
    assert_eq!(summary["object"], "can");
    assert_eq!(summary["settings"]["sensor"]["noise"], 0.001);
    let obs = summary["observations"].as_array().unwrap();
    assert_eq!(
        obs.iter()
            .map(|o| o["views"].as_u64().unwrap())
            .collect::<Vec<_>>(),
        [1, 3]
    );
    let mut points = Vec::new();
    for o in obs {
        let k = o["views"].as_u64().unwrap();
        assert_eq!(o["cloud"], format!("cloud_{k}views.ply"));
        assert_eq!(o["directions"].as_array().unwrap().len() as u64, k);
        let cloud = parse_cloud(&read(&can.join(format!("cloud_{k}views.ply"))));
        let n = o["points"].as_u64().unwrap() as usize;
        assert_eq!(
            cloud.len(),
            n,
            "{k} views: the PLY holds the points observe.json counts"
        );
        let per_view: u64 = o["points_per_view"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(per_view as usize, n);
        // The can is centred: every point within its bounding box, give or take the noise.
        assert!(cloud.iter().all(|p| p.position.x.abs() < 0.04
            && p.position.y.abs() < 0.04
            && p.position.z.abs() < 0.056));
        points.push(n);
    }
    assert!(
        points[1] > 2 * points[0],
        "3 views see more than 1: {points:?}"
    );

    let quality = |k: usize| &obs[k]["quality"];
    let f = |k: usize, key: &str| {
        quality(k)[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing"))
    };
    for k in 0..2 {
        assert_eq!(quality(k)["surface_points"], 500);
        let (seen, unseen) = (f(k, "variance_seen"), f(k, "variance_unseen"));
        // Measured (seeds 0–9): unseen / seen 34–37 with 1 view, 5.9–6.4 with 3.
        assert!(
            unseen > 3.0 * seen,
            "views #{k}: variance unseen {unseen:.3e} vs seen {seen:.3e}"
        );
    }
    // Sign accuracy measured over seeds 0–9: 77.1–77.5 % with 1 view (the unseen back of the
    // can bulges out in the GPIS, so outward probes there read "inside"), 93.0–93.3 % with
    // 3 views (the never-seen bottom). The bars sit a few points below, so noise draws pass
    // and a broken fit (about 50 %) or a lost view does not.
    let (one, three) = (f(0, "sign_accuracy"), f(1, "sign_accuracy"));
    assert!(one > 0.72, "1 view: sign accuracy {one:.3}");
    assert!(three > 0.90, "3 views: sign accuracy {three:.3}");
    assert!(three > one + 0.1, "3 views beat 1: {three:.3} vs {one:.3}");
    // Mean |d| on the true surface: 0.55–0.60 mm with 3 views, 2.7–3.0 mm with 1.
    assert!(
        f(1, "mean_abs_distance") < 0.0015 && f(1, "mean_abs_distance") < f(0, "mean_abs_distance")
    );
    assert!(f(1, "seen_points") > f(0, "seen_points"));

    let html = read(&can.join("observe.html"));
    for fetch in ["http://", "https://", " src=", "url(", "import "] {
        assert!(
            !html.contains(fetch),
            "observe.html must work offline, found `{fetch}`"
        );
    }
    assert_eq!(
        html.matches("<canvas").count(),
        2,
        "one viewer per view count"
    );
    assert!(
        html.contains("<table")
            && html.contains("sign right %")
            && html.contains("view 3 (240°, 30°)")
    );
    assert!(
        stdout.contains("can") && stdout.contains("sign %"),
        "{stdout}"
    );
}

#[test]
fn observe_gives_the_same_bytes_for_a_seed_and_new_noise_for_another() {
    let dir = temp_dir("observe_determinism");
    let files = [
        "cloud_1views.ply",
        "cloud_2views.ply",
        "observe.json",
        "observe.html",
    ];
    let run = |name: &str, extra: &[&str]| -> Vec<Vec<u8>> {
        let out = dir.join(name);
        let mut args = vec!["--objects", "ball", "--views", "1,2"];
        args.extend_from_slice(extra);
        observe_into(&out, &args);
        files
            .iter()
            .map(|f| std::fs::read(out.join("ball").join(f)).unwrap())
            .collect()
    };
    let a = run("a", &["--seed", "3"]);
    let b = run("b", &["--seed", "3"]);
    for (k, f) in files.iter().enumerate() {
        assert!(
            a[k] == b[k],
            "{f} differs between two runs with the same seed"
        );
    }
    // The points, without the header (which names the seed).
    let body = |ply: &[u8]| {
        String::from_utf8(ply.to_vec())
            .unwrap()
            .split_once("end_header\n")
            .unwrap()
            .1
            .to_string()
    };
    let c = run("c", &["--seed", "4"]);
    assert!(
        body(&a[0]) != body(&c[0]),
        "another seed draws other depth noise"
    );
    // Without noise the seed has nothing to draw.
    let d = run("d", &["--seed", "3", "--noise", "0"]);
    let e = run("e", &["--seed", "4", "--noise", "0"]);
    assert!(
        body(&d[0]) == body(&e[0]),
        "noise 0: the same cloud for any seed"
    );
    assert!(body(&d[0]) != body(&a[0]));
}

#[test]
fn observe_refuses_bad_settings_naming_the_problem_and_the_way_out() {
    let dir = temp_dir("observe_errors");
    let out = dir.join("out");
    let o = |args: &[&str]| {
        let mut all = vec!["observe", "--quiet", "--out", out.to_str().unwrap()];
        all.extend_from_slice(args);
        pipeline(&all)
    };
    let r = o(&["--views", "1,4"]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("--views") && text(&r).contains("1 to 3") && text(&r).contains("got 4"),
        "{}",
        text(&r)
    );
    let r = o(&["--noise", "-1"]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("--noise") && text(&r).contains("negative") && text(&r).contains("use 0"),
        "{}",
        text(&r)
    );
    let r = o(&["--objects", "no/such/objects"]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("no/such/objects")
            && text(&r).contains("check the path")
            && text(&r).contains("embedded"),
        "{}",
        text(&r)
    );
    let config = dir.join("partial.json");
    std::fs::write(&config, r#"{"sensor": {"noize": 0.002}}"#).unwrap();
    let r = o(&["--config", config.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("noize") && text(&r).contains("partial.json"),
        "{}",
        text(&r)
    );
    assert!(
        !out.join("can").exists(),
        "nothing is observed with bad settings"
    );
}

#[test]
fn observe_takes_a_config_and_options_override_it() {
    let dir = temp_dir("observe_config");
    let config = dir.join("partial.json");
    std::fs::write(
        &config,
        r#"{"sensor": {"noise": 0.002, "resolution": 40}, "gpis": {"max_surface_points": 200}}"#,
    )
    .unwrap();
    let out = dir.join("out");
    observe_into(
        &out,
        &[
            "--objects",
            "ball",
            "--views",
            "1",
            "--config",
            config.to_str().unwrap(),
            "--resolution",
            "32",
        ],
    );
    let s = json(&out.join("ball/observe.json"));
    assert_eq!(s["settings"]["sensor"]["noise"], 0.002, "from the file");
    assert_eq!(s["settings"]["sensor"]["resolution"], 32, "the option wins");
    assert_eq!(s["settings"]["gpis"]["max_surface_points"], 200);
    assert_eq!(s["observations"][0]["gpis_surface_points"], 200);
}

#[test]
fn observe_reports_a_bad_object_and_writes_the_others() {
    let dir = temp_dir("observe_broken");
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    crate::common::write_obj(
        &objects.join("ball.obj"),
        &dualgrasp::object::embedded("ball").unwrap(),
    );
    std::fs::write(
        objects.join("broken.obj"),
        "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = pipeline(&[
        "observe",
        "--quiet",
        "--objects",
        objects.to_str().unwrap(),
        "--views",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("broken") && text(&o).contains("non-finite"),
        "{}",
        text(&o)
    );
    assert!(out.join("ball/observe.json").is_file() && out.join("ball/cloud_1views.ply").is_file());
    assert!(read(&out.join("broken/error.txt")).contains("non-finite"));
    assert!(!out.join("broken/observe.json").exists());
}

/// The writer's positions read back as the very same numbers (the file refits to the same
/// GPIS); normals to 1e-6.
#[test]
fn point_cloud_ply_round_trips_positions_exactly() {
    let mesh = centred("bottle");
    let cloud: Vec<SurfacePoint> =
        observe(&mesh, &default_views(2).unwrap(), &Sensor::default(), 9)
            .unwrap()
            .iter()
            .map(|o| o.point)
            .collect();
    let ply = point_cloud_ply(&cloud, &["two\nlines", "and one"]);
    assert_eq!(
        ply.matches("\ncomment ").count(),
        3,
        "a comment with a newline becomes two comment lines"
    );
    let back = parse_cloud(&ply);
    assert_eq!(back.len(), cloud.len());
    for (a, b) in cloud.iter().zip(&back) {
        assert_eq!(a.position, b.position);
        assert!((a.normal - b.normal).amax() <= 5e-7);
    }
    assert_eq!(parse_cloud(&point_cloud_ply(&[], &[])).len(), 0);
}

fn centred(name: &str) -> Mesh {
    let mut m = dualgrasp::object::embedded(name).unwrap();
    dualgrasp::object::place(
        "test",
        &mut m,
        dualgrasp::object::Units::Metres,
        dualgrasp::object::Scaling::Metric,
    )
    .unwrap();
    m
}

#[test]
fn viewer_draws_point_sets_over_an_object_without_hands() {
    let mesh = centred("can");
    let cloud: Vec<SurfacePoint> =
        observe(&mesh, &default_views(1).unwrap(), &Sensor::default(), 0)
            .unwrap()
            .iter()
            .map(|o| o.point)
            .collect();
    let mut scene = Scene::object_only(&mesh, &ViewOptions::default());
    scene.add_surface_points("seen <1>", &cloud, [200, 40, 40]);
    scene.add_points(
        "marks",
        &[Point3::origin(), Point3::new(0.0, 0.0, 0.05)],
        [40, 40, 200],
    );
    assert_eq!(scene.point_sets().len(), 2);
    assert!(scene.point_sets()[0].normals.is_some() && scene.point_sets()[1].normals.is_none());
    let html = scene.to_html();
    assert!(
        html.contains("seen &lt;1&gt;") && html.contains("marks"),
        "legend names the sets"
    );
    assert!(!html.contains("left hand") && !html.contains("<select"));
    assert!(html.contains("\"points\":{") && html.contains("\"lift\":"));
    assert!(!html.contains("http:") && !html.contains("https:"));
    assert_eq!(html.matches("</script>").count(), 1);
    // A viewer without points carries no point data (its data are what they were).
    let plain = Scene::object_only(&mesh, &ViewOptions::default()).to_html();
    assert!(!plain.contains("\"points\":"));
}

#[test]
#[should_panic(expected = "hand models")]
fn a_scene_without_hands_refuses_grasps() {
    let mut scene = Scene::object_only(&centred("ball"), &ViewOptions::default());
    let poses = dualgrasp::energy::Bimanual::new(
        dualgrasp::hand::HandPose::default(),
        dualgrasp::hand::HandPose::default(),
    );
    scene.add_poses("x", &poses, dualgrasp::energy::Active::Both);
}

/// observe.html in headless Chromium, with WebGL and with the 2D fallback: the points of
/// every view show in their colours over the mesh. Skips when Chromium is not installed.
#[test]
fn chromium_shows_the_observed_points_over_the_mesh() {
    let Some(chromium) = crate::report::chromium() else {
        return;
    };
    let dir = temp_dir("observe_chromium");
    let out = dir.join("out");
    observe_into(&out, &["--objects", "can", "--views", "1,3"]);
    let html: PathBuf = out.join("can/observe.html");
    for (mode, hash) in [("webgl", ""), ("2d", "#dg2d")] {
        let png = dir.join(format!("{mode}.png"));
        crate::report::screenshot(
            &chromium,
            &format!("file://{}{hash}", html.display()),
            &png,
            &dir.join(format!("profile-{mode}")),
        );
        let (counts, distinct) = crate::report::hue_counts(&png, &VIEW_COLORS);
        eprintln!(
            "observe: {mode} screenshot {}: view 1/2/3 pixels {counts:?}, {distinct} colours",
            png.display()
        );
        assert!(
            distinct > 50,
            "{mode}: the page looks blank ({distinct} colours)"
        );
        // View 1 shows in both viewers, views 2 and 3 in the 3-view one (half of view 2's
        // points face away from the viewer's camera).
        for (k, n) in counts.iter().enumerate() {
            assert!(
                *n > 400,
                "{mode}: only {n} pixels of view {}'s colour",
                k + 1
            );
        }
    }
}
