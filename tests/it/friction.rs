//! `pipeline friction`: a run's grasps validated again at several friction coefficients.
use crate::common::{pipeline, text};

#[test]
fn a_friction_sweep_validates_the_runs_grasps_at_each_mu_resumes_and_refuses_what_it_cannot_sweep()
{
    let dir = crate::common::temp_dir("friction_sweep");
    let run = dir.join("run");
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--validate",
        "--variants",
        "baseline",
        "--batch",
        "2",
        "--iters",
        "40",
        "--rho",
        "500",
        "--protocol",
        "bimangrasp",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));
    let sweep = |extra: &[&str]| {
        let mut args = vec!["friction", run.to_str().unwrap(), "--rho", "500", "--quiet"];
        args.extend_from_slice(extra);
        pipeline(&args)
    };
    let o = sweep(&["--mu", "0.5,3"]);
    assert!(o.status.success(), "{}", text(&o));
    let root = run.join("friction");
    let md = std::fs::read_to_string(root.join("friction.md")).unwrap();
    assert!(
        md.contains("| μ | paper, Both Hands |")
            && md.contains("| 0.5 | 45.40 |")
            && md.contains("| 3 | 54.03 |"),
        "{md}"
    );
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("friction.json")).unwrap())
            .unwrap();
    assert_eq!(table["protocol"], "bimangrasp");
    assert_eq!(
        table["rows"][0]["success"][0]["total"], 2,
        "two grasps at each μ"
    );
    let file = root.join("baseline/ball/validation.mu0.5.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(v["densities"], serde_json::json!([500.0]));
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("validation.mu0.5.json")).unwrap())
            .unwrap();
    assert_eq!(config["physics"]["friction"][0], 0.5, "validated at μ 0.5");
    assert_eq!(
        config["physics"]["hand_friction"], 3.0,
        "the hands keep bimangrasp's friction"
    );
    assert_eq!(
        config["physics"]["friction_combine"], "average",
        "PhysX's rule"
    );
    assert!(md.contains("the hands' kept at 3"), "{md}");
    assert_eq!(table["vary"], "object");
    // Again: the validations on disk are read back, not redone, and give the same table.
    let before = std::fs::metadata(&file).unwrap().modified().unwrap();
    let o = sweep(&["--mu", "0.5,3"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        std::fs::metadata(&file).unwrap().modified().unwrap(),
        before
    );
    assert_eq!(
        std::fs::read_to_string(root.join("friction.md")).unwrap(),
        md
    );
    // Every contact at μ: its own folder, the hands at μ too.
    let o = sweep(&["--mu", "0.5", "--vary", "contacts"]);
    assert!(o.status.success(), "{}", text(&o));
    let contacts = run.join("friction_contacts");
    let config: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(contacts.join("validation.mu0.5.json")).unwrap(),
    )
    .unwrap();
    assert!(
        config["physics"].get("hand_friction").is_none()
            && config["physics"].get("friction_combine").is_none(),
        "{config}"
    );
    assert!(std::fs::read_to_string(contacts.join("friction.md"))
        .unwrap()
        .contains("every contact's sliding friction set to μ"));
    // A protocol the run was not validated under, a variant it does not have, a bad μ.
    for (args, says) in [
        (vec!["--protocol", "force6"], "not validated under force6"),
        (vec!["--variants", "sep"], "has no variant sep"),
        (vec!["--mu=-1"], "friction coefficients of zero or more"),
    ] {
        let o = sweep(&args);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains(says), "{}", text(&o));
    }
}
