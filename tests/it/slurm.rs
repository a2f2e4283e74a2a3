//! `pipeline run --shard K/N` (several processes sharing one run folder) and
//! `pipeline report` merging them, first as plain processes, then on a real single-node
//! Slurm cluster the test starts on localhost with `scripts/slurm/submit.sh`.
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use dualgrasp::run::{RunObject, RunSpec};
use dualgrasp::shard::{assign, cell_cost, cells, Assignment, Shard};

use crate::common::{pipeline, repo_root, text};

const TABLES: [&str; 3] = ["summary.md", "summary.csv", "summary.json"];

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn objects_dir(dir: &Path, names: &[&str]) -> PathBuf {
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    for n in names {
        crate::common::write_obj(
            &objects.join(format!("{n}.obj")),
            &dualgrasp::object::embedded(n).unwrap(),
        );
    }
    objects
}

/// A validation config without the hand–hand gates (which reject every grasp of so short an
/// optimisation without simulating it): the cells then take long enough to be cancelled
/// midway, and the tables have content to compare.
fn ungated_config(dir: &Path) -> PathBuf {
    let mut validation = dualgrasp::validate::ValidationConfig::default();
    validation.penetration.inter_hand_gate = None;
    validation.penetration.self_gate = None;
    let config = dir.join("config.json");
    std::fs::write(
        &config,
        serde_json::json!({ "validation": validation }).to_string(),
    )
    .unwrap();
    config
}

/// `pipeline run --objects OBJECTS <options> --out OUT <extra>` as a command.
fn run_cmd(objects: &Path, options: &[&str], out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pipeline"));
    c.args(["run", "--objects", objects.to_str().unwrap()])
        .args(options)
        .args(["--out", out.to_str().unwrap(), "--quiet"])
        .args(extra);
    c.current_dir(repo_root());
    c
}

fn tables(dir: &Path) -> Vec<String> {
    TABLES.iter().map(|f| read(&dir.join(f))).collect()
}

#[test]
fn shard_values_that_are_not_k_of_n_are_usage_errors_naming_the_flag() {
    let dir = crate::common::temp_dir("shard_usage");
    for bad in ["0/2", "3/2", "a/b", "2", "1/0", "-1/2"] {
        let out = dir.join("run");
        let o = pipeline(&[
            "run",
            "--objects",
            "ball",
            "--batch",
            "1",
            "--iters",
            "1",
            "--out",
            out.to_str().unwrap(),
            &format!("--shard={bad}"),
        ]);
        assert_eq!(o.status.code(), Some(2), "--shard {bad}: {}", text(&o));
        assert!(
            text(&o).contains("--shard") && text(&o).contains("K/N"),
            "--shard {bad}: {}",
            text(&o)
        );
        assert!(!out.exists(), "--shard {bad}: no work was started");
    }
    assert_eq!("2/8".parse::<Shard>(), Ok(Shard { index: 2, count: 8 }));
    assert_eq!(Shard { index: 2, count: 8 }.to_string(), "2/8");
}

/// A spec for the split alone (nothing is run): `objects` objects, these variants and views.
fn spec(objects: usize, variants: &str, observe: Vec<usize>, validate: bool) -> RunSpec {
    let variants: Vec<dualgrasp::energy::Variant> =
        variants.split(',').map(|v| v.parse().unwrap()).collect();
    RunSpec {
        program: "dualgrasp test".into(),
        objects_arg: "test".into(),
        objects: (0..objects)
            .map(|i| RunObject {
                name: format!("o{i}"),
                input: "embedded:ball".into(),
            })
            .collect(),
        scaling: dualgrasp::object::Scaling::Metric,
        units: dualgrasp::object::Units::default(),
        energy: vec![dualgrasp::energy::EnergyConfig::default(); variants.len()],
        variants,
        optimize: dualgrasp::optimize::OptimizeSettings {
            threads: 0,
            ..Default::default()
        },
        validate,
        densities: vec![5000.0, 2500.0, 500.0],
        validation: dualgrasp::validate::ValidationConfig::default(),
        more_validations: Vec::new(),
        observe,
        partial: Default::default(),
        diffusion: None,
    }
}

#[test]
fn the_split_covers_every_cell_once_is_deterministic_and_balanced_by_estimated_cost() {
    for (spec, n) in [
        (spec(7, "baseline,left,uni2bim,right", vec![], false), 3),
        (spec(5, "baseline,left", vec![2], true), 4),
        (spec(3, "all,right", vec![], true), 2),
        (spec(2, "baseline", vec![], true), 5),
    ] {
        let all = cells(&spec);
        let costs: Vec<u64> = all.iter().map(|c| cell_cost(&spec, c)).collect();
        let split = assign(&spec, n);
        assert_eq!(split.len(), n);
        assert_eq!(split, assign(&spec, n), "the same split every time");
        let mut seen: Vec<usize> = split.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(
            seen,
            (0..all.len()).collect::<Vec<_>>(),
            "every cell exactly once"
        );
        let loads: Vec<u64> = split
            .iter()
            .map(|s| s.iter().map(|&i| costs[i]).sum())
            .collect();
        let (lo, hi) = (*loads.iter().min().unwrap(), *loads.iter().max().unwrap());
        let biggest = *costs.iter().max().unwrap();
        assert!(
            hi - lo <= biggest,
            "loads {loads:?} differ by more than the costliest cell {biggest}"
        );
        // The assignment files agree with the split and add up.
        let files: Vec<Assignment> = (1..=n)
            .map(|k| Assignment::of(&spec, Shard { index: k, count: n }))
            .collect();
        for (k, a) in files.iter().enumerate() {
            assert_eq!(
                a.cells,
                split[k].iter().map(|&i| all[i].name()).collect::<Vec<_>>()
            );
            assert_eq!(a.cost, loads[k]);
            assert_eq!(a.total_cost, costs.iter().sum::<u64>());
        }
    }
    // The estimate: left and right optimise one hand, uni2bim two halves, the others both
    // hands; partial views add the GPIS; validation counts per density and protocol.
    let s = spec(1, "baseline,left,uni2bim", vec![1], true);
    let c = cells(&s);
    let cost = |name: &str| cell_cost(&s, c.iter().find(|c| c.name() == name).unwrap());
    let (batch, iters) = (s.optimize.batch as u64, s.optimize.iters as u64);
    let validation = batch * 3 * dualgrasp::shard::VALIDATION_COST;
    assert_eq!(cost("baseline/o0"), batch * iters * 2 + validation);
    assert_eq!(cost("left/o0"), batch * iters + validation);
    assert_eq!(cost("uni2bim/o0"), cost("baseline/o0"));
    assert_eq!(
        cost("left-1views/o0"),
        cost("left/o0") + dualgrasp::shard::GPIS_SETUP_COST
    );
    // Not by position: without validation, 4 objects × (a bimanual cell, a one-hand cell)
    // over 2 shards. Dealt out by position (cell i to shard i mod 2), one shard would get
    // every bimanual cell, twice the other's work; by cost each gets two of each.
    let s = spec(4, "baseline,left", vec![], false);
    let all = cells(&s);
    for share in assign(&s, 2) {
        let kinds: Vec<String> = share.iter().map(|&i| all[i].folder()).collect();
        assert_eq!(
            kinds.iter().filter(|k| *k == "baseline").count(),
            2,
            "{kinds:?}"
        );
    }
}

/// Two shards run as plain processes: alone, one leaves the tables unwritten and the report
/// lists the other's cells; both at once give the tables of one process byte for byte.
#[test]
fn shards_share_a_run_folder_and_merge_to_the_tables_of_one_process() {
    let dir = crate::common::temp_dir("shard_processes");
    let objects = objects_dir(&dir, &["ball", "can"]);
    let config = ungated_config(&dir);
    let options = [
        "--validate",
        "--variants",
        "baseline,right",
        "--batch",
        "2",
        "--iters",
        "150",
        "--rho",
        "4000,400",
        "--config",
        config.to_str().unwrap(),
    ];
    let whole = dir.join("whole");
    let o = run_cmd(&objects, &options, &whole, &[]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));

    // Both shards at once in one folder.
    let shared = dir.join("shared");
    let children: Vec<Child> = ["1/2", "2/2"]
        .iter()
        .map(|s| {
            run_cmd(&objects, &options, &shared, &["--shard", s])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let outputs: Vec<Output> = children
        .into_iter()
        .map(|c| c.wait_with_output().unwrap())
        .collect();
    for o in &outputs {
        assert!(o.status.success(), "{}", text(o));
    }
    let said: String = outputs.iter().map(text).collect();
    assert!(
        said.contains("every cell of the run is finished"),
        "the shard that finishes last writes the tables: {said}"
    );
    assert_eq!(
        tables(&shared),
        tables(&whole),
        "two shards at once give the tables of one process"
    );
    let a1: Assignment = serde_json::from_str(&read(&shared.join("shards/1-of-2.json"))).unwrap();
    let a2: Assignment = serde_json::from_str(&read(&shared.join("shards/2-of-2.json"))).unwrap();
    assert_eq!(a1.cells.len() + a2.cells.len(), 4);
    assert!(
        a1.cells.iter().all(|c| !a2.cells.contains(c)),
        "no cell in two shards: {a1:?} {a2:?}"
    );
    for f in TABLES {
        std::fs::remove_file(shared.join(f)).unwrap();
    }
    let o = pipeline(&["report", shared.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        tables(&shared),
        tables(&whole),
        "pipeline report rebuilds the merged tables byte for byte"
    );

    // One shard alone, with a broken mesh among its objects: it writes no tables, says how
    // much is left, and the report lists the missing cells with their owner and the failed
    // ones with theirs.
    let broken_objects = objects_dir(&dir.join("with_broken"), &["ball", "can"]);
    std::fs::write(
        broken_objects.join("broken.obj"),
        "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let alone = dir.join("alone");
    let assigned = |k: usize| -> Assignment {
        serde_json::from_str(&read(&alone.join(format!("shards/{k}-of-2.json")))).unwrap()
    };
    let o = run_cmd(&broken_objects, &options, &alone, &["--shard", "1/2"])
        .output()
        .unwrap();
    let mine = assigned(1);
    let broken_mine = mine.cells.iter().any(|c| c.ends_with("/broken"));
    assert_eq!(
        o.status.code(),
        Some(if broken_mine { 1 } else { 0 }),
        "{}",
        text(&o)
    );
    assert!(
        text(&o).contains("cells of the run are left to other shards"),
        "{}",
        text(&o)
    );
    for f in TABLES {
        assert!(
            !alone.join(f).exists(),
            "a shard writes no tables while cells are missing: {f}"
        );
    }
    let o = pipeline(&["report", alone.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let said = text(&o);
    assert!(
        said.contains("3 of 6 cells")
            && said.contains("not finished")
            && said.contains("no tables were written"),
        "{said}"
    );
    let others: Vec<String> =
        dualgrasp::shard::cells(&serde_json::from_str(&read(&alone.join("run.json"))).unwrap())
            .iter()
            .map(|c| c.name())
            .filter(|c| !mine.cells.contains(c))
            .collect();
    assert_eq!(others.len(), 3);
    assert!(
        said.contains(&format!(
            "shard 2/2 (not started): 3 cells: {}",
            others.join(", ")
        )),
        "{said}"
    );
    for c in mine.cells.iter().filter(|c| c.ends_with("/broken")) {
        assert!(
            said.contains(&format!("{c} (shard 1/2): ")),
            "the failed cell {c} and its shard: {said}"
        );
    }
    for f in TABLES {
        assert!(
            !alone.join(f).exists(),
            "the report writes no tables while cells are missing: {f}"
        );
    }

    // Other settings, another shard count, a started shard without --resume, a shard that
    // another process holds: all refused, naming what is wrong.
    let o = run_cmd(
        &broken_objects,
        &options,
        &alone,
        &["--shard", "2/2", "--seed", "5"],
    )
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("optimize.seed"), "{}", text(&o));
    let o = run_cmd(&broken_objects, &options, &alone, &["--shard", "1/3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("split into 2 shards") && text(&o).contains("K/2"),
        "{}",
        text(&o)
    );
    let o = run_cmd(&broken_objects, &options, &alone, &["--shard", "1/2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("already started") && text(&o).contains("--resume"),
        "{}",
        text(&o)
    );
    let lock = std::fs::OpenOptions::new()
        .write(true)
        .open(alone.join("shards/1-of-2.lock"))
        .unwrap();
    lock.try_lock().unwrap();
    let o = run_cmd(
        &broken_objects,
        &options,
        &alone,
        &["--shard", "1/2", "--resume"],
    )
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("being run by another process"),
        "{}",
        text(&o)
    );
    drop(lock);

    // The other shard finishes the run and writes the tables; the report now builds them
    // and still names the failed cells' shard.
    let o = run_cmd(&broken_objects, &options, &alone, &["--shard", "2/2"])
        .output()
        .unwrap();
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "{}",
        text(&o)
    );
    assert!(
        text(&o).contains("every cell of the run is finished"),
        "{}",
        text(&o)
    );
    assert!(alone.join("summary.json").is_file());
    assert_eq!(assigned(2).cells, others);
    let o = pipeline(&["report", alone.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("2 failed cells") && text(&o).contains("/broken (shard"),
        "{}",
        text(&o)
    );
    assert!(read(&alone.join("summary.md")).contains("baseline/broken"));
}

// ---------------------------------------------------------------------------------------
// On a real Slurm.

/// A single-node Slurm cluster on localhost (munged, slurmctld, slurmd as children of the
/// test, state and logs in a temporary folder). Dropping it cancels the jobs it ran and
/// stops the daemons by their process ids.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
    jobs: std::cell::RefCell<Vec<String>>,
}

const SLURM_PROGRAMS: [&str; 9] = [
    "sbatch",
    "squeue",
    "scancel",
    "scontrol",
    "sinfo",
    "slurmctld",
    "slurmd",
    "munged",
    "hostname",
];

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
        || ["/usr/sbin", "/usr/bin", "/sbin"]
            .iter()
            .any(|d| Path::new(d).join(program).is_file())
}

fn program(name: &str) -> PathBuf {
    for d in std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .chain(["/usr/sbin".into(), "/usr/bin".into()])
    {
        if d.join(name).is_file() {
            return d.join(name);
        }
    }
    PathBuf::from(name)
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Cluster {
    /// `None` (having printed why) when Slurm is not installed or this is not root.
    fn start() -> Option<Cluster> {
        let missing: Vec<&str> = SLURM_PROGRAMS
            .iter()
            .copied()
            .filter(|p| !on_path(p))
            .collect();
        if !missing.is_empty() {
            eprintln!("skipped: Slurm is not installed (no {}; `scripts/setup.sh --with-slurm` installs Debian's slurm-wlm and munge)", missing.join(", "));
            return None;
        }
        let uid = Command::new("id")
            .arg("-u")
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default();
        if uid != "0" {
            eprintln!("skipped: the test's single-node Slurm cluster runs its daemons as root (uid here: {uid})");
            return None;
        }
        // Under /tmp: munge's socket path must stay short.
        let dir = std::env::temp_dir().join(format!("dualgrasp-slurm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for d in ["state", "spool", "log", "munge"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(dir.join("munge"), std::fs::Permissions::from_mode(0o700))
            .unwrap();
        let key = dir.join("munge/munge.key");
        let mut bytes = vec![0u8; 1024];
        std::io::Read::read_exact(
            &mut std::fs::File::open("/dev/urandom").unwrap(),
            &mut bytes,
        )
        .unwrap();
        std::fs::write(&key, &bytes).unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o400)).unwrap();
        let host =
            String::from_utf8_lossy(&Command::new("hostname").arg("-s").output().unwrap().stdout)
                .trim()
                .to_string();
        let cpus = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(2);
        let socket = dir.join("munge/munge.socket");
        let d = dir.display();
        let conf = dir.join("slurm.conf");
        let text = format!(
            "ClusterName=dualgrasptest\n\
             SlurmctldHost={host}(127.0.0.1)\n\
             SlurmctldPort={ctld}\n\
             SlurmdPort={slurmd}\n\
             AuthType=auth/munge\n\
             AuthInfo=socket={socket}\n\
             CredType=cred/munge\n\
             SlurmUser=root\n\
             SlurmdUser=root\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             SwitchType=switch/none\n\
             MpiDefault=none\n\
             SchedulerType=sched/backfill\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_CPU\n\
             StateSaveLocation={d}/state\n\
             SlurmdSpoolDir={d}/spool\n\
             SlurmctldPidFile={d}/slurmctld.pid\n\
             SlurmdPidFile={d}/slurmd.pid\n\
             SlurmctldLogFile={d}/log/slurmctld.log\n\
             SlurmdLogFile={d}/log/slurmd.log\n\
             ReturnToService=2\n\
             JobCompType=jobcomp/none\n\
             AccountingStorageType=accounting_storage/none\n\
             JobAcctGatherType=jobacct_gather/none\n\
             SlurmdParameters=config_overrides\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN\n\
             PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
            socket = socket.display(),
            ctld = free_port(),
            slurmd = free_port(),
        );
        std::fs::write(&conf, text).unwrap();
        let mut cluster = Cluster {
            dir: dir.clone(),
            conf: conf.clone(),
            daemons: Vec::new(),
            jobs: Default::default(),
        };
        let log = |name: &str| {
            Stdio::from(std::fs::File::create(dir.join("log").join(format!("{name}.out"))).unwrap())
        };
        let munge = dir.join("munge");
        let munged = Command::new(program("munged"))
            .args(["--foreground", "--force", "--key-file"])
            .arg(&key)
            .arg("--socket")
            .arg(&socket)
            .arg("--pid-file")
            .arg(munge.join("munged.pid"))
            .arg("--seed-file")
            .arg(munge.join("munged.seed"))
            .arg("--log-file")
            .arg(dir.join("log/munged.log"))
            .stdout(log("munged"))
            .stderr(log("munged.err"))
            .spawn()
            .expect("munged starts");
        cluster.daemons.push(("munged", munged));
        let t0 = Instant::now();
        while !socket.exists() {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "munged did not start:\n{}",
                cluster.logs()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let ctld = Command::new(program("slurmctld"))
            .arg("-D")
            .arg("-f")
            .arg(&conf)
            .stdout(log("slurmctld"))
            .stderr(log("slurmctld.err"))
            .spawn()
            .expect("slurmctld starts");
        cluster.daemons.push(("slurmctld", ctld));
        let slurmd = Command::new(program("slurmd"))
            .args(["-D", "-N", &host, "-f"])
            .arg(&conf)
            .stdout(log("slurmd"))
            .stderr(log("slurmd.err"))
            .spawn()
            .expect("slurmd starts");
        cluster.daemons.push(("slurmd", slurmd));
        let t0 = Instant::now();
        loop {
            let o = cluster
                .cmd("sinfo")
                .args(["-h", "-o", "%T"])
                .output()
                .unwrap();
            let state = String::from_utf8_lossy(&o.stdout).trim().to_string();
            if state == "idle" {
                break;
            }
            let exited = cluster.daemons.iter_mut().find_map(|(name, child)| {
                child
                    .try_wait()
                    .ok()
                    .flatten()
                    .map(|status| format!("{name} exited ({status})"))
            });
            if let Some(exited) = exited {
                panic!("{exited} while the cluster started:\n{}", cluster.logs());
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "the node did not become idle (state `{state}`):\n{}",
                cluster.logs()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
        eprintln!(
            "slurm: single-node cluster on {host} ({cpus} CPUs) up in {:.1} s, files in {}",
            t0.elapsed().as_secs_f64(),
            dir.display()
        );
        Some(cluster)
    }

    /// A Slurm command talking to this cluster.
    fn cmd(&self, name: &str) -> Command {
        let mut c = Command::new(program(name));
        c.env("SLURM_CONF", &self.conf).current_dir(repo_root());
        c
    }

    /// `scripts/slurm/submit.sh ARGS…` against this cluster: the array's and the report's
    /// job ids.
    fn submit(&self, args: &[&str]) -> (String, String) {
        let o = self
            .cmd("bash")
            .arg(repo_root().join("scripts/slurm/submit.sh"))
            .args(args)
            .env("DUALGRASP_PIPELINE", env!("CARGO_BIN_EXE_pipeline"))
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "submit.sh {args:?}: {}\n{}",
            text(&o),
            self.logs()
        );
        let said = String::from_utf8_lossy(&o.stdout).to_string();
        let id = |label: &str| -> String {
            let line = said
                .lines()
                .find_map(|l| l.strip_prefix(label))
                .unwrap_or_else(|| panic!("no `{label}` in {said}"));
            line.split_whitespace().next().unwrap().to_string()
        };
        let (array, report) = (id("array job: "), id("report job: "));
        self.jobs
            .borrow_mut()
            .extend([array.clone(), report.clone()]);
        (array, report)
    }

    /// The jobs among `ids` (jobs or array tasks) still queued or running.
    fn active(&self, ids: &[&str]) -> Vec<String> {
        let o = self
            .cmd("squeue")
            .args(["-h", "-o", "%i %T %r", "-j", &ids.join(",")])
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| l.trim().to_string())
            .filter(|l| !l.is_empty())
            .collect()
    }

    fn wait_for(&self, ids: &[&str], timeout: Duration) {
        let t0 = Instant::now();
        loop {
            let active = self.active(ids);
            if active.is_empty() {
                return;
            }
            assert!(
                t0.elapsed() < timeout,
                "jobs {ids:?} still queued after {timeout:?}: {active:?}\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// `JobState` of each job or array task of `id` (`scontrol show job`), as `id=STATE`.
    fn states(&self, id: &str) -> Vec<String> {
        let o = self
            .cmd("scontrol")
            .args(["show", "job", "-o", id])
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| {
                let field = |k: &str| {
                    l.split_whitespace()
                        .find_map(|f| f.strip_prefix(k))
                        .unwrap_or("?")
                        .to_string()
                };
                let task = field("ArrayTaskId=");
                let job = if task == "?" {
                    field("JobId=")
                } else {
                    format!("{}_{task}", field("ArrayJobId="))
                };
                format!("{job}={}", field("JobState="))
            })
            .collect()
    }

    /// The daemons' logs and the jobs' outputs, for failure messages.
    fn logs(&self) -> String {
        let mut s = String::new();
        let mut files: Vec<PathBuf> = std::fs::read_dir(self.dir.join("log"))
            .map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        files.sort();
        for f in files {
            let t = std::fs::read_to_string(&f).unwrap_or_default();
            let tail: Vec<&str> = t.lines().rev().take(15).collect();
            s.push_str(&format!(
                "--- {}\n{}\n",
                f.display(),
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            ));
        }
        s
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let jobs = self.jobs.borrow().clone();
        if !jobs.is_empty() {
            let _ = self.cmd("scancel").args(&jobs).status();
            let ids: Vec<&str> = jobs.iter().map(String::as_str).collect();
            let t0 = Instant::now();
            while !self.active(&ids).is_empty() && t0.elapsed() < Duration::from_secs(20) {
                std::thread::sleep(Duration::from_millis(200));
            }
        }
        // The daemons, by the process ids this test started: SIGTERM, then SIGKILL.
        for (_, child) in self.daemons.iter_mut().rev() {
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(child.id().to_string())
                .status();
            let t0 = Instant::now();
            while matches!(child.try_wait(), Ok(None)) && t0.elapsed() < Duration::from_secs(5) {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
        if std::thread::panicking() {
            eprintln!("slurm: cluster files kept in {}", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// The job array of `scripts/slurm/submit.sh` on a real Slurm (a
/// single-node cluster started here), its merged tables against one process's; then again
/// with one array task cancelled midway and resubmitted.
#[test]
fn a_sharded_run_on_a_real_slurm_gives_the_tables_of_one_process_even_with_a_task_cancelled_and_resubmitted(
) {
    let t_start = Instant::now();
    let Some(cluster) = Cluster::start() else {
        return;
    };
    let dir = crate::common::temp_dir("slurm_run");
    let objects = objects_dir(&dir, &["ball", "can"]);
    let config = ungated_config(&dir);
    let options = [
        "--objects",
        objects.to_str().unwrap(),
        "--variants",
        "baseline,right",
        "--batch",
        "4",
        "--iters",
        "200",
        "--validate",
        "--config",
        config.to_str().unwrap(),
    ];
    let whole = dir.join("whole");
    let o = run_cmd(&objects, &options[2..], &whole, &[])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let reference = tables(&whole);
    let timeout = Duration::from_secs(900);

    // The array of two shards and the report after it.
    let out = dir.join("slurm");
    let mut args = vec!["--shards", "2", "--"];
    args.extend_from_slice(&options);
    let out_s = out.to_str().unwrap().to_string();
    args.extend_from_slice(&["--out", out_s.as_str()]);
    let (array, report) = cluster.submit(&args);
    cluster.wait_for(&[&array, &report], timeout);
    let states = [cluster.states(&array), cluster.states(&report)].concat();
    assert!(
        states.iter().all(|s| s.ends_with("=COMPLETED")),
        "{states:?}\n{}",
        cluster.logs()
    );
    assert_eq!(
        states.len(),
        3,
        "two array tasks and the report: {states:?}"
    );
    assert_eq!(
        tables(&out),
        reference,
        "the Slurm array's merged tables are those of one process"
    );
    for k in 1..=2 {
        let log = read(&out.join(format!("logs/shard_{array}_{k}.out")));
        assert!(
            log.contains(&format!("shard {k}/2 ended with exit code 0")),
            "{log}"
        );
    }
    let report_log = read(&out.join(format!("logs/report_{report}.out")));
    assert!(report_log.contains("tables: "), "{report_log}");
    eprintln!(
        "slurm: first array done at {:.1} s",
        t_start.elapsed().as_secs_f64()
    );

    // Again, with task 2 cancelled once it has finished its first cell and before its last.
    let out = dir.join("slurm_cancelled");
    let out_s = out.to_str().unwrap().to_string();
    let mut args = vec!["--shards", "2", "--"];
    args.extend_from_slice(&options);
    args.extend_from_slice(&["--out", out_s.as_str()]);
    let (array, report) = cluster.submit(&args);
    let assignment = out.join("shards/2-of-2.json");
    let t0 = Instant::now();
    let cells: Vec<String> = loop {
        if let Ok(t) = std::fs::read_to_string(&assignment) {
            break serde_json::from_str::<Assignment>(&t).unwrap().cells;
        }
        assert!(
            t0.elapsed() < timeout,
            "task 2 never started: {:?}\n{}",
            cluster.active(&[&array]),
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        cells.len() >= 2,
        "task 2 has at least two cells to be cut between: {cells:?}"
    );
    let done = |c: &str| out.join(c).join("validation.json").is_file();
    while !done(&cells[0]) {
        assert!(
            t0.elapsed() < timeout,
            "task 2 never finished its first cell\n{}",
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let task = format!("{array}_2");
    let o = cluster.cmd("scancel").arg(&task).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    cluster.wait_for(&[&task], Duration::from_secs(120));
    assert_eq!(cluster.states(&task), [format!("{task}=CANCELLED")]);
    assert!(
        !done(cells.last().unwrap()),
        "task 2 was cancelled before its last cell ({cells:?})"
    );
    // The report can never run (its dependency failed): cancel it. Once task 1 is done,
    // `pipeline report` names what is missing and whose it is.
    let first = format!("{array}_1");
    cluster.wait_for(&[&first], timeout);
    assert_eq!(cluster.states(&first), [format!("{first}=COMPLETED")]);
    let _ = cluster.cmd("scancel").arg(&report).output();
    let o = pipeline(&["report", &out_s]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("shard 2/2: ") && text(&o).contains(cells.last().unwrap().as_str()),
        "{}",
        text(&o)
    );
    assert!(
        !out.join("summary.json").exists(),
        "no tables while a cell is missing"
    );

    // Resubmitted: task 2 resumes its cells, the report runs after it.
    let mut args = vec![
        "--shards",
        "2",
        "--tasks",
        "2",
        "--after",
        first.as_str(),
        "--",
    ];
    args.extend_from_slice(&options);
    args.extend_from_slice(&["--out", out_s.as_str()]);
    let (again, report) = cluster.submit(&args);
    cluster.wait_for(&[&again, &report], timeout);
    let states = [cluster.states(&again), cluster.states(&report)].concat();
    assert_eq!(
        states,
        [
            format!("{again}_2=COMPLETED"),
            format!("{report}=COMPLETED")
        ],
        "{}",
        cluster.logs()
    );
    assert_eq!(
        tables(&out),
        reference,
        "cancelled and resubmitted: the same tables"
    );
    let log = read(&out.join(format!("logs/shard_{again}_2.out")));
    assert!(log.contains("shard 2/2 ended with exit code 0"), "{log}");
    eprintln!(
        "slurm: the test took {:.1} s",
        t_start.elapsed().as_secs_f64()
    );
}
