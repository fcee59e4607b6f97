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
//! **Assignment (choice).** Longest processing time first: chunks sorted by cost, largest
//! first (ties in plan order), each to the shard with the least cost so far (ties to the
//! lowest shard). Deterministic, so every shard of an array computes the same assignment on
//! its own, and within 4/3 of the optimum makespan. The cost of a chunk is its number of
//! realisations (or null pairs) times one plus the signals each transforms: the damage cases
//! × noise levels of a realisation, the noise levels of a null pair. The clean passes a shard
//! needs are simulated by every shard (they are a small share of a Monte Carlo study).
//!
//! Pure: no file or environment access (the environment comes in as a lookup function).

use std::fmt;

use super::chunks::{ChunkKey, chunk_ranges};
use crate::study::Study;

/// One chunk of the plan and its cost (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannedChunk {
    pub key: ChunkKey,
    pub cost: u64,
}

/// Every chunk a run of `study` with chunks of `chunk` realisations computes, in the order
/// the engine asks for them: per configuration (variability) or speed, the null chunks, then
/// the indicator chunks.
pub fn chunk_plan(study: &Study, chunk: usize) -> Vec<PlannedChunk> {
    let chunk = chunk.max(1);
    let levels = study.noise_levels.len() as u64;
    let cases = (study.damage_locations.len() * study.damage_levels.len()) as u64;
    // (configuration, speed index) pairs in engine order.
    let units: Vec<(usize, usize)> = match &study.variability {
        Some(v) => (0..v.configurations().len()).map(|c| (c, 0)).collect(),
        None => (0..study.speeds_mps.len()).map(|s| (0, s)).collect(),
    };
    let mut out = Vec::new();
    for (configuration, speed_index) in units {
        for (null, total, per) in [
            (true, study.null_pairs, levels),
            (false, study.realisations, cases * levels),
        ] {
            for rs in chunk_ranges(total, chunk) {
                out.push(PlannedChunk {
                    key: ChunkKey::new(speed_index, null, &rs).in_configuration(configuration),
                    cost: rs.len() as u64 * (1 + per),
                });
            }
        }
    }
    out
}

/// The shard (0-based) of each chunk of `plan` among `shards` (module docs); `shards` ≥ 1.
pub fn assign(plan: &[PlannedChunk], shards: usize) -> Vec<usize> {
    let shards = shards.max(1);
    let mut order: Vec<usize> = (0..plan.len()).collect();
    // Stable sort: equal costs keep plan order.
    order.sort_by(|&a, &b| plan[b].cost.cmp(&plan[a].cost));
    let mut load = vec![0u64; shards];
    let mut owner = vec![0; plan.len()];
    for i in order {
        let s = (0..shards)
            .min_by_key(|&s| (load[s], s))
            .expect("at least one shard");
        load[s] += plan[i].cost;
        owner[i] = s;
    }
    owner
}

/// The total cost per shard of an assignment ([`assign`]).
pub fn shard_costs(plan: &[PlannedChunk], owner: &[usize], shards: usize) -> Vec<u64> {
    let mut load = vec![0u64; shards.max(1)];
    for (c, &s) in plan.iter().zip(owner) {
        load[s] += c.cost;
    }
    load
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

    #[test]
    fn assignment_is_balanced_and_covers_every_chunk_once() {
        let plan: Vec<PlannedChunk> = (0..10)
            .map(|i| PlannedChunk {
                key: ChunkKey::new(0, false, &(i * 64..(i + 1) * 64)),
                cost: if i == 9 { 10 } else { 64 },
            })
            .collect();
        let owner = assign(&plan, 3);
        assert_eq!(owner, assign(&plan, 3), "not deterministic");
        let load = shard_costs(&plan, &owner, 3);
        assert_eq!(load.iter().sum::<u64>(), 9 * 64 + 10);
        let (min, max) = (load.iter().min().unwrap(), load.iter().max().unwrap());
        assert!(max - min <= 64, "{load:?}");
        // More shards than chunks: some shards get nothing, every chunk one owner.
        let owner = assign(&plan, 16);
        assert!(owner.iter().all(|&s| s < 16));
    }
}
