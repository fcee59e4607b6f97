//! Sharded runs (issue 10): which Monte Carlo chunks a study has ([`chunk_plan`]), how they
//! are dealt to N shards ([`assign`]), and which shard this process is ([`ShardSpec`]).
//!
//! A shard runs the whole engine with a [`ChunkStore`](super::ChunkStore) whose
//! [`wanted`](super::ChunkStore::wanted) is true for its own chunks only: it simulates the
//! clean passes and computes and saves its chunks, and its statistics (built on placeholders
//! for the chunks of other shards) are never written. `merge` runs the engine once more with
//! every chunk from the shards, so the statistics are those of an unsharded run, bit for bit:
//! a chunk's peaks depend only on its key (counter-based noise streams), never on who
//! computed them.
//!
//! **Assignment (choice).** The plan lists the chunks unit by unit (a speed, or a variability
//! configuration), each unit's null chunks before its indicator chunks. A *group* is the
//! null or the indicator chunks of one unit: the null chunks read the unit's healthy pass
//! alone, the indicator chunks all its clean passes (a variability configuration whose every
//! pass differs: one nominal reference pass; its other passes are its chunks' own). A shard
//! simulates the passes of the groups it holds chunks of, and no other (`run::run_chunks`);
//! so sharding costs more CPU than one machine only where a group is split across shards.
//! [`assign`] starts with every group whole and, while there are fewer pieces than shards,
//! splits the costliest piece once more (its group into k + 1 runs of consecutive chunks of
//! about equal cost) — unless that group has no more chunks, or the passes simulated more than
//! once would then exceed [`MAX_OVERHEAD`] of the study's cost. Then the pieces go to the
//! shards, costliest first, each to the least loaded (ties: plan order, lowest shard). So the
//! total CPU of the shards stays within [`MAX_OVERHEAD`] of one machine's (as far as the cost
//! model is right), and a study whose clean passes outweigh its Monte Carlo (the paper's:
//! 31 passes, 2 s of Monte Carlo) leaves shards idle rather than simulating its passes on
//! each: `driveby validate --shards N` says so. Deterministic and depending on nothing but
//! the study, so every shard of an array computes the same assignment on its own.
//! [`shard_passes`] counts the clean passes a shard simulates, [`unsharded_passes`] those of
//! one machine.
//!
//! **Cost.** A chunk's cost is its realisations (or null pairs) times one plus the signals
//! each forms (the damage cases × noise levels of a realisation, the noise levels of a null
//! pair), plus, in a variability configuration whose every pass differs, [`PASS_COST`] × cars
//! per pass it simulates (K baseline passes and one tested pass per damage case a
//! realisation, K + 1 a null pair). A group's clean passes cost [`PASS_COST`] × cars each;
//! with the scan (issue 12), every chunk of a speed also reads that speed's template bank
//! (zones × levels passes), so a bank counts as clean passes of both kinds of chunk and a
//! speed is split across shards only while re-simulating its bank stays under the cap. The
//! pass-count sweep's chunks (`pass_sweep`) follow the study's own null (indicator) chunks
//! of a speed in its null (indicator) group, each costing one unit more per noise slot
//! beyond the study's K + 1. A model of the time, for balance and for the overhead cap.
//!
//! Pure: no file or environment access (the environment comes in as a lookup function).

use std::fmt;

use super::chunks::{ChunkKey, chunk_ranges};
use crate::study::Study;
use crate::study::variability::{Domain, Sensors};

/// The cost of simulating one pass of one car, in the units of a chunk's cost (module docs):
/// measured on the paper's study, one CPU core, a pass takes 41 ms and an indicator chunk of
/// common random numbers 0.12 s for its cost of 11 968 (10 µs a unit).
pub const PASS_COST: u64 = 4000;

/// The most that the clean passes simulated by more than one shard may add to a study's cost
/// (module docs): 5 %.
pub const MAX_OVERHEAD: f64 = 0.05;

/// One chunk of the plan, its cost, and the clean passes it reads (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannedChunk {
    pub key: ChunkKey,
    pub cost: u64,
    /// The unit (speed or configuration, in plan order) whose clean passes it reads.
    pub unit: usize,
    /// How many of the unit's clean passes it reads (its healthy pass, or all of them).
    pub passes: usize,
    /// What simulating those passes costs.
    pub pass_cost: u64,
}

/// Every chunk a run of `study` with chunks of `chunk` realisations computes, in the order
/// the engine asks for them: per configuration (variability) or speed, the null chunks, then
/// the indicator chunks.
pub fn chunk_plan(study: &Study, chunk: usize) -> Vec<PlannedChunk> {
    let chunk = chunk.max(1);
    let levels = study.noise_levels.len() as u64;
    let cases = (study.damage_locations.len() * study.damage_levels.len()) as u64;
    let per_pass = PASS_COST * study.model.train.cars.max(1) as u64;
    // Clean passes of a speed: the healthy one and one per (location, level > 0).
    let damaged =
        study.damage_locations.len() * study.damage_levels.iter().filter(|&&l| l > 0.0).count();
    // The scan's template passes (issue 12), which every chunk of a speed reads, null and
    // indicator alike: a shard simulates its speeds' banks.
    let bank = study
        .scan
        .as_ref()
        .map_or(0, |b| super::bank::bank_zones(study, b).len() * b.levels);
    // Per unit: (configuration, speed index, passes per realisation and per null pair when
    // every pass differs, clean passes of its indicator chunks).
    let units: Vec<(usize, usize, (u64, u64), usize)> = match &study.variability {
        Some(v) => v
            .configurations()
            .iter()
            .enumerate()
            .map(|(c, config)| {
                let plain = !config.varying.any()
                    && v.sensors == Sensors::FrontBogie
                    && v.domain == Domain::Time;
                let k = v.baseline_passes as u64;
                if plain {
                    // The plain engine: clean passes shared by the configuration's chunks.
                    (c, 0, (0, 0), 1 + damaged)
                } else {
                    // The ensemble: one nominal reference pass, every other pass its chunk's.
                    (c, 0, (k + 1 + damaged as u64, k + 1), 1)
                }
            })
            .collect(),
        None => (0..study.speeds_mps.len())
            .map(|s| (0, s, (0, 0), 1 + damaged))
            .collect(),
    };
    // The pass-count sweep (`pass_sweep`, plain studies): after the study's own null (or
    // indicator) chunks of a speed, each point's, in the same group; a point's chunk reads
    // what the study's own does and costs a unit more per noise slot beyond the study's
    // K + 1.
    let own = (study.baseline_passes + 1) as u64;
    let points: Vec<(Option<crate::study::PassPoint>, u64)> = std::iter::once((None, 0))
        .chain(super::pass_sweep::points(study).into_iter().map(|p| {
            (
                Some(p),
                ((p.baseline + p.tested) as u64).saturating_sub(own),
            )
        }))
        .collect();
    let mut out = Vec::new();
    for (unit, &(configuration, speed_index, (per_r, per_j), passes)) in units.iter().enumerate() {
        for (null, total, per, sims, reads) in [
            (true, study.null_pairs, levels, per_j, 1.min(passes) + bank),
            (
                false,
                study.realisations,
                cases * levels,
                per_r,
                passes + bank,
            ),
        ] {
            for &(point, slots) in &points {
                for rs in chunk_ranges(total, chunk) {
                    out.push(PlannedChunk {
                        key: ChunkKey::new(speed_index, null, &rs)
                            .in_configuration(configuration)
                            .at_passes(point),
                        cost: rs.len() as u64 * (1 + per + slots + sims * per_pass),
                        unit,
                        passes: reads,
                        pass_cost: reads as u64 * per_pass,
                    });
                }
            }
        }
    }
    out
}

/// The groups of `plan` (module docs): consecutive chunks of one unit and kind, as index
/// ranges into the plan.
fn groups(plan: &[PlannedChunk]) -> Vec<std::ops::Range<usize>> {
    let mut out: Vec<std::ops::Range<usize>> = Vec::new();
    for (i, c) in plan.iter().enumerate() {
        match out.last_mut() {
            Some(g) if plan[g.start].unit == c.unit && plan[g.start].key.null == c.key.null => {
                g.end = i + 1;
            }
            _ => out.push(i..i + 1),
        }
    }
    out
}

/// `k` runs (at most one a chunk) of consecutive chunks of `group` of about equal cost:
/// chunk i of the group goes to run ⌊k·(C_i + c_i/2)/C⌋, C_i the cost of the group's chunks
/// before it, c_i its own, kept to the run of the chunk before or the next one and leaving a
/// chunk for every later run, so that no run is empty.
fn split(plan: &[PlannedChunk], group: &std::ops::Range<usize>, k: usize) -> Vec<usize> {
    let n = group.len();
    let k = k.clamp(1, n.max(1));
    let total: u128 = plan[group.clone()]
        .iter()
        .map(|c| c.cost as u128)
        .sum::<u128>()
        .max(1);
    let mut before = 0u128;
    let mut last = 0usize;
    plan[group.clone()]
        .iter()
        .enumerate()
        .map(|(j, c)| {
            let mid = (k as u128 * (2 * before + c.cost as u128) / (2 * total)) as usize;
            let floor = (k + j).saturating_sub(n); // runs after this one need a chunk each
            let r = mid.clamp(last, (last + 1).min(k - 1)).max(floor);
            before += c.cost as u128;
            last = r;
            r
        })
        .collect()
}

/// The cost of each run of a group split by [`split`], its passes included.
fn run_costs(plan: &[PlannedChunk], group: &std::ops::Range<usize>, run: &[usize]) -> Vec<u64> {
    let runs = run.iter().max().map_or(0, |&r| r + 1);
    let mut cost = vec![group_pass_cost(plan, group); runs];
    for (i, &r) in group.clone().zip(run) {
        cost[r] += plan[i].cost;
    }
    cost
}

/// The most clean passes' cost any chunk of `group` reads (a run of it simulates that).
fn group_pass_cost(plan: &[PlannedChunk], group: &std::ops::Range<usize>) -> u64 {
    plan[group.clone()]
        .iter()
        .map(|c| c.pass_cost)
        .max()
        .unwrap_or(0)
}

/// Whether every chunk of `group` is a null chunk.
fn null_only(plan: &[PlannedChunk], group: &std::ops::Range<usize>) -> bool {
    plan[group.clone()].iter().all(|c| c.key.null)
}

/// The shard (0-based) of each chunk of `plan` among `shards` (module docs); `shards` ≥ 1.
pub fn assign(plan: &[PlannedChunk], shards: usize) -> Vec<usize> {
    let shards = shards.max(1);
    let groups = groups(plan);
    let total = plan.iter().map(|c| c.cost).sum::<u64>() + unsharded_pass_cost(plan);
    let budget = (MAX_OVERHEAD * total as f64) as u64;
    // Every null group is counted as simulated apart from its unit's indicator group (its
    // healthy pass once more, and the scan's template bank): conservative.
    let pass_cost: Vec<u64> = groups.iter().map(|g| group_pass_cost(plan, g)).collect();
    let mut extra: u64 = groups
        .iter()
        .zip(&pass_cost)
        .filter(|(g, _)| null_only(plan, g))
        .map(|(_, &p)| p)
        .sum();
    let mut k = vec![1usize; groups.len()];
    let mut runs: Vec<Vec<usize>> = groups.iter().map(|g| split(plan, g, 1)).collect();
    let mut costs: Vec<Vec<u64>> = groups
        .iter()
        .zip(&runs)
        .map(|(g, r)| run_costs(plan, g, r))
        .collect();
    while k.iter().sum::<usize>() < shards {
        // The group of the costliest piece (ties: plan order).
        let Some(g) = (0..groups.len()).max_by_key(|&g| {
            (
                costs[g].iter().copied().max().unwrap_or(0),
                std::cmp::Reverse(g),
            )
        }) else {
            break;
        };
        if k[g] >= groups[g].len() || extra + pass_cost[g] > budget {
            break;
        }
        extra += pass_cost[g];
        k[g] += 1;
        runs[g] = split(plan, &groups[g], k[g]);
        costs[g] = run_costs(plan, &groups[g], &runs[g]);
    }
    // The pieces, costliest first (ties: plan order), each to the least loaded shard.
    let mut pieces: Vec<(u64, usize, usize)> = costs
        .iter()
        .enumerate()
        .flat_map(|(g, c)| c.iter().enumerate().map(move |(r, &cost)| (cost, g, r)))
        .collect();
    pieces.sort_by(|a, b| b.0.cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut load = vec![0u64; shards];
    let mut shard_of = std::collections::HashMap::new();
    for (cost, g, r) in pieces {
        let s = (0..shards)
            .min_by_key(|&s| (load[s], s))
            .expect("at least one shard");
        load[s] += cost;
        shard_of.insert((g, r), s);
    }
    let mut owner = vec![0; plan.len()];
    for (g, range) in groups.iter().enumerate() {
        for (i, &r) in range.clone().zip(&runs[g]) {
            owner[i] = shard_of[&(g, r)];
        }
    }
    owner
}

/// The total cost per shard of an assignment ([`assign`]): its chunks' costs, without the
/// clean passes.
pub fn shard_costs(plan: &[PlannedChunk], owner: &[usize], shards: usize) -> Vec<u64> {
    let mut load = vec![0u64; shards.max(1)];
    for (c, &s) in plan.iter().zip(owner) {
        load[s] += c.cost;
    }
    load
}

/// Per unit shard `shard` holds chunks of, the chunk reading the most clean passes.
fn shard_units(
    plan: &[PlannedChunk],
    owner: &[usize],
    shard: usize,
) -> std::collections::BTreeMap<usize, PlannedChunk> {
    let mut per_unit = std::collections::BTreeMap::new();
    for (c, _) in plan.iter().zip(owner).filter(|&(_, &o)| o == shard) {
        let p = per_unit.entry(c.unit).or_insert(*c);
        if c.passes > p.passes {
            *p = *c;
        }
    }
    per_unit
}

/// The clean passes shard `shard` simulates under `owner`: per unit it owns chunks of, the
/// most any of them reads.
pub fn shard_passes(plan: &[PlannedChunk], owner: &[usize], shard: usize) -> usize {
    shard_units(plan, owner, shard)
        .values()
        .map(|c| c.passes)
        .sum()
}

/// What simulating [`shard_passes`] costs.
pub fn shard_pass_cost(plan: &[PlannedChunk], owner: &[usize], shard: usize) -> u64 {
    shard_units(plan, owner, shard)
        .values()
        .map(|c| c.pass_cost)
        .sum()
}

/// The clean passes one unsharded run simulates for `plan`'s chunks.
pub fn unsharded_passes(plan: &[PlannedChunk]) -> usize {
    shard_passes(plan, &vec![0; plan.len()], 0)
}

/// What simulating [`unsharded_passes`] costs.
pub fn unsharded_pass_cost(plan: &[PlannedChunk]) -> u64 {
    shard_pass_cost(plan, &vec![0; plan.len()], 0)
}

/// Which shard this is: `index` (0-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardSpec {
    pub index: usize,
    pub count: usize,
}

impl fmt::Display for ShardSpec {
    /// 1-based, as `--shard` takes it: `2/7`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index + 1, self.count)
    }
}

impl ShardSpec {
    /// `I/N`, 1-based (`1/4` … `4/4`).
    ///
    /// # Errors
    /// A message naming the rule broken.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad =
            || format!("--shard: expected I/N with 1 ≤ I ≤ N (e.g. 2/7) or auto, got `{text}`");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let i: usize = i.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || i == 0 || i > n {
            return Err(bad());
        }
        Ok(Self {
            index: i - 1,
            count: n,
        })
    }

    /// The shard a scheduler's array task is, from its environment (`env` looks a variable
    /// up), all 0-based: `SLURM_ARRAY_TASK_ID` with `count` (`--shard-count`, what the
    /// generated sbatch script passes) or else `SLURM_ARRAY_TASK_COUNT` (or
    /// `SLURM_ARRAY_TASK_MIN`/`_MAX`); `JOB_COMPLETION_INDEX` (Kubernetes Indexed Job) with
    /// `count`; `AWS_BATCH_JOB_ARRAY_INDEX` with `AWS_BATCH_JOB_ARRAY_SIZE`.
    /// Returns the shard and a note naming the variables used.
    ///
    /// # Errors
    /// None of them set, or a value that is not a number or out of range, naming the variable.
    pub fn from_env(
        env: impl Fn(&str) -> Option<String>,
        count: Option<usize>,
    ) -> Result<(Self, String), String> {
        let num = |name: &str| -> Result<Option<usize>, String> {
            match env(name) {
                None => Ok(None),
                Some(v) => v.trim().parse().map(Some).map_err(|_| {
                    format!("--shard auto: {name}={v:?} is not a non-negative integer")
                }),
            }
        };
        let make = |index: usize, n: usize, note: String| -> Result<(Self, String), String> {
            if n == 0 || index >= n {
                return Err(format!(
                    "--shard auto: {note} gives index {index} of {n} shards (0-based: needs \
                     index < count)"
                ));
            }
            Ok((Self { index, count: n }, note))
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            // The task id is absolute: a task resubmitted alone (`sbatch --array=I`) is an
            // array of one, so only a count given with it keeps it shard I + 1 of N.
            if let Some(n) = count {
                return make(
                    id,
                    n,
                    format!("SLURM_ARRAY_TASK_ID={id}, --shard-count {n}"),
                );
            }
            if let Some(n) = num("SLURM_ARRAY_TASK_COUNT")? {
                let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
                let note = format!(
                    "SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_COUNT={n}, SLURM_ARRAY_TASK_MIN={min}"
                );
                return make(
                    id.checked_sub(min)
                        .ok_or(format!("--shard auto: {note}: id < min"))?,
                    n,
                    note,
                );
            }
            if let (Some(min), Some(max)) =
                (num("SLURM_ARRAY_TASK_MIN")?, num("SLURM_ARRAY_TASK_MAX")?)
            {
                let note = format!(
                    "SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_MIN={min}, SLURM_ARRAY_TASK_MAX={max}"
                );
                if id < min || max < min {
                    return Err(format!("--shard auto: {note}: id outside min..=max"));
                }
                return make(id - min, max - min + 1, note);
            }
            return Err(
                "--shard auto: SLURM_ARRAY_TASK_ID is set but neither SLURM_ARRAY_TASK_COUNT nor \
                 SLURM_ARRAY_TASK_MIN/MAX"
                    .into(),
            );
        }
        if let Some(id) = num("JOB_COMPLETION_INDEX")? {
            let n = count
                .ok_or("--shard auto: JOB_COMPLETION_INDEX (Kubernetes) needs --shard-count N")?;
            return make(
                id,
                n,
                format!("JOB_COMPLETION_INDEX={id}, --shard-count {n}"),
            );
        }
        if let Some(id) = num("AWS_BATCH_JOB_ARRAY_INDEX")? {
            let n = num("AWS_BATCH_JOB_ARRAY_SIZE")?.ok_or(
                "--shard auto: AWS_BATCH_JOB_ARRAY_INDEX is set but AWS_BATCH_JOB_ARRAY_SIZE is not",
            )?;
            return make(
                id,
                n,
                format!("AWS_BATCH_JOB_ARRAY_INDEX={id}, AWS_BATCH_JOB_ARRAY_SIZE={n}"),
            );
        }
        Err(
            "--shard auto: none of SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX, \
             AWS_BATCH_JOB_ARRAY_INDEX is set (not a Slurm, Kubernetes or AWS Batch array task?)"
                .into(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn shard_specs_parse_1_based_and_from_each_scheduler_0_based() {
        assert_eq!(
            ShardSpec::parse("2/7").unwrap(),
            ShardSpec { index: 1, count: 7 }
        );
        for bad in ["0/3", "4/3", "1/0", "x/2", "3", ""] {
            assert!(ShardSpec::parse(bad).is_err(), "{bad}");
        }
        let s = |v| ShardSpec::from_env(env(v), None).map(|(s, _)| s);
        assert_eq!(
            s(&[
                ("SLURM_ARRAY_TASK_ID", "3"),
                ("SLURM_ARRAY_TASK_COUNT", "4")
            ])
            .unwrap(),
            ShardSpec { index: 3, count: 4 }
        );
        assert_eq!(
            s(&[
                ("SLURM_ARRAY_TASK_ID", "5"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_MAX", "8")
            ])
            .unwrap(),
            ShardSpec { index: 4, count: 8 }
        );
        assert!(
            s(&[
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "4")
            ])
            .is_err()
        );
        assert!(s(&[("SLURM_ARRAY_TASK_ID", "1")]).is_err());
        // A task resubmitted alone (`sbatch --array=2`: an array of one, min = max = 2) with
        // the count the generated script passes is still shard 3 of 4.
        let resubmitted = [
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "1"),
            ("SLURM_ARRAY_TASK_MIN", "2"),
            ("SLURM_ARRAY_TASK_MAX", "2"),
        ];
        assert_eq!(
            ShardSpec::from_env(env(&resubmitted), Some(4)).unwrap().0,
            ShardSpec { index: 2, count: 4 }
        );
        assert_eq!(
            s(&resubmitted).unwrap(),
            ShardSpec { index: 0, count: 1 },
            "without --shard-count Slurm's own count rules"
        );
        let (k, note) =
            ShardSpec::from_env(env(&[("JOB_COMPLETION_INDEX", "0")]), Some(2)).unwrap();
        assert_eq!(k, ShardSpec { index: 0, count: 2 });
        assert!(note.contains("JOB_COMPLETION_INDEX"));
        assert!(ShardSpec::from_env(env(&[("JOB_COMPLETION_INDEX", "0")]), None).is_err());
        assert_eq!(
            s(&[
                ("AWS_BATCH_JOB_ARRAY_INDEX", "1"),
                ("AWS_BATCH_JOB_ARRAY_SIZE", "3")
            ])
            .unwrap(),
            ShardSpec { index: 1, count: 3 }
        );
        assert!(
            s(&[
                ("AWS_BATCH_JOB_ARRAY_INDEX", "x"),
                ("AWS_BATCH_JOB_ARRAY_SIZE", "3")
            ])
            .is_err()
        );
        assert!(s(&[]).is_err());
    }

    fn chunks(costs: &[(usize, bool, u64, usize, u64)]) -> Vec<PlannedChunk> {
        costs
            .iter()
            .enumerate()
            .map(|(i, &(unit, null, cost, passes, pass_cost))| PlannedChunk {
                key: ChunkKey::new(unit, null, &(i * 64..(i + 1) * 64)),
                cost,
                unit,
                passes,
                pass_cost,
            })
            .collect()
    }

    #[test]
    fn assignment_is_balanced_and_covers_every_chunk_once() {
        // One group of ten chunks whose passes cost nothing: split freely.
        let plan = chunks(
            &(0..10)
                .map(|i| (0, false, if i == 9 { 10 } else { 64 }, 1, 0))
                .collect::<Vec<_>>(),
        );
        let owner = assign(&plan, 3);
        assert_eq!(owner, assign(&plan, 3), "not deterministic");
        // Runs of 3 + 3 + 4 chunks (costs 192, 192, 202), the costliest to shard 1.
        assert_eq!(owner, [1, 1, 1, 2, 2, 2, 0, 0, 0, 0]);
        assert_eq!(shard_costs(&plan, &owner, 3), [202, 192, 192]);
        // More shards than chunks: a chunk a shard (the last, cheapest, on shard 10), the
        // rest idle.
        assert_eq!(assign(&plan, 16), [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]);
    }

    #[test]
    fn a_group_is_split_only_while_its_passes_stay_within_the_overhead_cap() {
        // Two groups of 4 chunks: A's cost 1000 each and its passes 10, B's 100 each and its
        // passes 1000 (total 4400 + 1010, cap 270). A, the costliest piece, splits into 2, 3
        // (still a run of 2010) and 4 runs (+30); then B is (1400) and would add 1000: the
        // splitting stops.
        let plan = chunks(
            &(0..8)
                .map(|i| {
                    if i < 4 {
                        (0, false, 1000, 1, 10)
                    } else {
                        (1, false, 100, 5, 1000)
                    }
                })
                .collect::<Vec<_>>(),
        );
        let owner = assign(&plan, 8);
        // B whole (1400) on shard 1, A's four chunks alone (1010 each) on shards 2–5.
        assert_eq!(owner, [1, 2, 3, 4, 0, 0, 0, 0]);
        let passes: Vec<usize> = (0..8).map(|s| shard_passes(&plan, &owner, s)).collect();
        assert_eq!(passes, [5, 1, 1, 1, 1, 0, 0, 0]);
        let extra: u64 = (0..8)
            .map(|s| shard_pass_cost(&plan, &owner, s))
            .sum::<u64>()
            - unsharded_pass_cost(&plan);
        assert_eq!(extra, 30);
    }

    /// The paper's grid with two speeds and 1024 realisations: 31 clean passes a speed (cost
    /// 31·4000 = 124 000); 16 null chunks (64·(1 + 2) = 192 each) and 16 indicator chunks
    /// (64·(1 + 31·2) = 4032 each) a speed. Total 135 168 + 248 000, cap 19 158; the null
    /// groups' healthy passes already count 8000, so an indicator group (124 000 more) is
    /// never split: the four groups go whole to four shards, costliest first.
    #[test]
    fn shards_simulate_the_passes_of_their_own_chunks_only() {
        let study = crate::study::from_toml_str(
            "realisations = 1024\nspeeds_kmh = [100, 120]\n[noise]\nlevels = [0.0, 0.01]\n\
             [scan]\nenabled = false\n",
            std::path::Path::new("s.toml"),
        )
        .unwrap();
        let plan = chunk_plan(&study, 64);
        assert_eq!(plan.len(), 2 * (16 + 16));
        assert_eq!(unsharded_passes(&plan), 2 * 31);
        assert_eq!(unsharded_pass_cost(&plan), 2 * 31 * PASS_COST);
        let passes = |n: usize| {
            let owner = assign(&plan, n);
            (0..n)
                .map(|s| shard_passes(&plan, &owner, s))
                .collect::<Vec<_>>()
        };
        assert_eq!(passes(1), [62]);
        // Shard 1: speed 0's indicators and null chunks (its healthy pass is one of the 31).
        assert_eq!(passes(2), [31, 31]);
        assert_eq!(passes(4), [31, 31, 1, 1]);
        let mut many = passes(128);
        assert_eq!(many.drain(..4).collect::<Vec<_>>(), [31, 31, 1, 1]);
        assert!(many.iter().all(|&p| p == 0));
    }
}
