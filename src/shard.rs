//! Sharding a run over several processes (`pipeline run --shard K/N`), e.g. the tasks of a
//! Slurm job array sharing one run folder on a shared file system.
//!
//! The run's cells (object × variant × what the planner saw) are split into N shares by an
//! estimate of each cell's cost ([`cell_cost`]), longest first, each to the share with the
//! least estimated work so far (longest-processing-time greedy; ties to the lower shard and
//! the earlier cell, so the split is a function of the run spec and N alone). Every
//! process of a run computes the same split, so no two shards ever write the same cell.
//!
//! In the run folder, each shard records its share when it starts,
//! `shards/K-of-N.json` ([`Assignment`]), and holds a lock on `shards/K-of-N.lock` while it
//! runs (so the same shard is never run twice at once); `pipeline report` reads them to say
//! which shard owns a missing cell.
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::energy::Variant;
pub use crate::run::{cells, Cell};
use crate::run::{CellState, PlannedOn, RunDir, RunSpec};

/// One share of a run: the `index`-th (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let usage = || {
            format!("expected K/N with whole numbers 1 ≤ K ≤ N (shard K of N, e.g. 2/8), got `{s}`")
        };
        let (k, n) = s.split_once('/').ok_or_else(usage)?;
        let (index, count): (usize, usize) = (
            k.trim().parse().map_err(|_| usage())?,
            n.trim().parse().map_err(|_| usage())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(usage());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// `K-of-N`, the stem of the shard's files under `shards/`.
    pub fn stem(&self) -> String {
        format!("{}-of-{}", self.index, self.count)
    }
}

/// What validating one grasp at one density under one protocol costs, in single-hand
/// annealing iterations of one grasp (`pipeline bench` on this 2-core machine: about 0.5 s
/// of simulation per grasp and density, against about 24 µs per hand and iteration).
pub const VALIDATION_COST: u64 = 20_000;
/// Planning on a partial view first observes the object and builds the GPIS grid the
/// optimiser queries (about 8 s at the default 2 mm voxels, `pipeline bench gpis`); the
/// queries then cost about what the mesh's grid does.
pub const GPIS_SETUP_COST: u64 = 300_000;

/// The estimated cost of a cell, in single-hand grasp-iterations: batch × iterations × the
/// hands optimised (2 for the bimanual variants and for uni2bim's two one-hand halves, 1
/// for left and right), plus [`GPIS_SETUP_COST`] when planned on a partial view, plus, when
/// the run validates, batch × densities × protocols × [`VALIDATION_COST`]. Only the ratios
/// between cells matter; the object's size is not counted.
pub fn cell_cost(spec: &RunSpec, cell: &Cell) -> u64 {
    let hands: u64 = match cell.variant {
        Variant::Left | Variant::Right => 1,
        _ => 2,
    };
    let setup = match cell.seen {
        PlannedOn::Full => 0,
        PlannedOn::Views(_) => GPIS_SETUP_COST,
    };
    let batch = spec.optimize.batch as u64;
    let optimise = batch * spec.optimize.iters as u64 * hands;
    let validate = if spec.validate {
        batch * spec.densities.len() as u64 * spec.validations().len() as u64 * VALIDATION_COST
    } else {
        0
    };
    optimise + setup + validate
}

/// The split of a run's cells into `count` shares: per shard (index 0 is shard 1/N), the
/// indices into [`cells`] it runs, in run order. Longest-processing-time greedy on
/// [`cell_cost`]: deterministic, and no share's estimated load exceeds another's by more
/// than the costliest cell.
pub fn assign(spec: &RunSpec, count: usize) -> Vec<Vec<usize>> {
    assert!(count > 0, "at least one shard");
    let all = cells(spec);
    let costs: Vec<u64> = all.iter().map(|c| cell_cost(spec, c)).collect();
    let mut order: Vec<usize> = (0..all.len()).collect();
    order.sort_by(|&a, &b| costs[b].cmp(&costs[a]).then(a.cmp(&b)));
    let mut load = vec![0u64; count];
    let mut shares = vec![Vec::new(); count];
    for i in order {
        let least = (0..count).min_by_key(|&s| (load[s], s)).expect("count > 0");
        load[least] += costs[i];
        shares[least].push(i);
    }
    for s in &mut shares {
        s.sort_unstable();
    }
    shares
}

/// A shard's share of a run, as recorded in `shards/K-of-N.json` when it starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Assignment {
    /// `K/N`.
    pub shard: String,
    pub index: usize,
    pub count: usize,
    /// Its cells (`<folder>/<object>`), in run order.
    pub cells: Vec<String>,
    /// The estimated cost of its cells ([`cell_cost`]), and of the whole run.
    pub cost: u64,
    pub total_cost: u64,
}

impl Assignment {
    /// Shard `shard`'s share of `spec`'s run.
    pub fn of(spec: &RunSpec, shard: Shard) -> Self {
        let all = cells(spec);
        let share = &assign(spec, shard.count)[shard.index - 1];
        Assignment {
            shard: shard.to_string(),
            index: shard.index,
            count: shard.count,
            cells: share.iter().map(|&i| all[i].name()).collect(),
            cost: share.iter().map(|&i| cell_cost(spec, &all[i])).sum(),
            total_cost: all.iter().map(|c| cell_cost(spec, c)).sum(),
        }
    }
}

/// `<run>/shards/`.
pub fn shards_dir(dir: &RunDir) -> PathBuf {
    dir.root.join("shards")
}

/// The assignment file of a shard.
pub fn assignment_path(dir: &RunDir, shard: Shard) -> PathBuf {
    shards_dir(dir).join(format!("{}.json", shard.stem()))
}

/// The assignments recorded in a run folder (none for a run that was never sharded), by
/// shard count then index.
pub fn read_assignments(dir: &RunDir) -> anyhow::Result<Vec<Assignment>> {
    let folder = shards_dir(dir);
    let entries = match std::fs::read_dir(&folder) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => anyhow::bail!("cannot read {}: {e}", folder.display()),
    };
    let mut out = Vec::new();
    for e in entries {
        let path = e?.path();
        let is_assignment = path.extension().is_some_and(|x| x == "json")
            && !path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if !is_assignment {
            continue;
        }
        let text = std::fs::read_to_string(&path)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        let a: Assignment = serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{} is not a shard assignment written by `pipeline run --shard` ({e})",
                path.display()
            )
        })?;
        out.push(a);
    }
    out.sort_by_key(|a| (a.count, a.index));
    Ok(out)
}

/// Where a cell of a sharded run stands, for `pipeline report`.
#[derive(Debug, Clone, PartialEq)]
pub struct CellStatus {
    /// `<folder>/<object>`.
    pub cell: String,
    pub state: CellState,
    /// The shards that own it (`K/N`), with whether each has started (recorded its
    /// assignment): one per shard count used on the folder.
    pub owners: Vec<(String, bool)>,
}

impl CellStatus {
    /// Finished: complete or failed ([`CellState::is_finished`]).
    pub fn finished(&self, spec: &RunSpec) -> bool {
        self.state.is_finished(spec.validate)
    }

    /// `shard 2/4`, `shard 2/4 (not started)`, several joined by ` or `.
    pub fn owners_text(&self) -> String {
        let names: Vec<String> = self
            .owners
            .iter()
            .map(|(s, started)| {
                if *started {
                    format!("shard {s}")
                } else {
                    format!("shard {s} (not started)")
                }
            })
            .collect();
        names.join(" or ")
    }
}

/// Every cell of a sharded run with its state and owners: for each shard count recorded
/// under `shards/`, the owner is the shard whose assignment file lists the cell, or the one
/// the split gives it to if that shard has not started.
pub fn status(dir: &RunDir, spec: &RunSpec, assignments: &[Assignment]) -> Vec<CellStatus> {
    let all = cells(spec);
    let mut counts: Vec<usize> = assignments.iter().map(|a| a.count).collect();
    counts.dedup();
    let splits: Vec<(usize, Vec<Vec<usize>>)> =
        counts.iter().map(|&n| (n, assign(spec, n))).collect();
    all.iter()
        .enumerate()
        .map(|(i, c)| {
            let name = c.name();
            let mut owners = Vec::new();
            for (n, split) in &splits {
                let recorded = assignments
                    .iter()
                    .find(|a| a.count == *n && a.cells.contains(&name));
                match recorded {
                    Some(a) => owners.push((a.shard.clone(), true)),
                    None => {
                        if let Some(k) = split.iter().position(|s| s.contains(&i)) {
                            let started = assignments
                                .iter()
                                .any(|a| a.count == *n && a.index == k + 1);
                            owners.push((format!("{}/{n}", k + 1), started));
                        }
                    }
                }
            }
            CellStatus {
                cell: name,
                state: dir.cell_state(spec, c),
                owners,
            }
        })
        .collect()
}
