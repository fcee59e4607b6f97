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
//! configuration), each unit's null chunks before its indicator chunks, and [`assign`] cuts
//! that list into N consecutive runs of about equal cost: chunk i goes to shard
//! ⌊N·(C_i + c_i/2)/C⌋, C_i the cost of the chunks before it, c_i its own, C the total. So a
//! shard's cost is within one chunk of C/N, the assignment depends on nothing but the study
//! (every shard of an array computes it on its own), and a shard touches as few units as it
//! can: the clean passes a unit's chunks read are simulated by the shards that own its chunks
//! only (`run::run_chunks`), a unit's null chunks reading its healthy pass alone, its
//! indicator chunks all its passes. [`shard_passes`] counts what a shard simulates,
//! [`unsharded_passes`] what one machine would: their difference is the sharding's
//! duplication (`driveby validate --shards N` prints both).
//!
//! **Cost.** A chunk's cost is its realisations (or null pairs) times one plus the signals
//! each transforms (the damage cases × noise levels of a realisation, the noise levels of a
//! null pair), plus, for a configuration of a variability study whose every pass differs,
//! [`PASS_COST`] per pass it simulates (K baseline passes and one tested pass per damage case
//! per realisation, K + 1 per null pair). A rough model of the time, for balance only.
//!
//! Pure: no file or environment access (the environment comes in as a lookup function).

use std::fmt;

use super::chunks::{ChunkKey, chunk_ranges};
use crate::study::Study;
use crate::study::variability::{Domain, Sensors};

/// The cost of simulating one pass, in transforms of one signal (module docs): a paper pass
/// takes about 40 ms on one core, a 3-car pass 160 ms, a transform of its signal at the
/// paper's 41 scales a few tenths of a millisecond.
pub const PASS_COST: u64 = 200;

/// One chunk of the plan, its cost, and the clean passes it reads (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannedChunk {
    pub key: ChunkKey,
    pub cost: u64,
    /// The unit (speed or configuration, in plan order) whose clean passes it reads.
    pub unit: usize,
    /// How many of the unit's clean passes it reads (its healthy pass, or all of them).
    pub passes: usize,
}

/// Every chunk a run of `study` with chunks of `chunk` realisations computes, in the order
/// the engine asks for them: per configuration (variability) or speed, the null chunks, then
/// the indicator chunks.
pub fn chunk_plan(study: &Study, chunk: usize) -> Vec<PlannedChunk> {
    let chunk = chunk.max(1);
    let levels = study.noise_levels.len() as u64;
    let cases = (study.damage_locations.len() * study.damage_levels.len()) as u64;
    // Clean passes of a speed: the healthy one and one per (location, level > 0).
    let damaged =
        study.damage_locations.len() * study.damage_levels.iter().filter(|&&l| l > 0.0).count();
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
    let mut out = Vec::new();
    for (unit, &(configuration, speed_index, (per_r, per_j), passes)) in units.iter().enumerate() {
        for (null, total, per, sims, reads) in [
            (true, study.null_pairs, levels, per_j, 1.min(passes)),
            (false, study.realisations, cases * levels, per_r, passes),
        ] {
            for rs in chunk_ranges(total, chunk) {
                out.push(PlannedChunk {
                    key: ChunkKey::new(speed_index, null, &rs).in_configuration(configuration),
                    cost: rs.len() as u64 * (1 + per + sims * PASS_COST),
                    unit,
                    passes: reads,
                });
            }
        }
    }
    out
}

/// The shard (0-based) of each chunk of `plan` among `shards` (module docs); `shards` ≥ 1.
pub fn assign(plan: &[PlannedChunk], shards: usize) -> Vec<usize> {
    let shards = shards.max(1) as u128;
    let total: u128 = plan.iter().map(|c| c.cost as u128).sum::<u128>().max(1);
    let mut before = 0u128;
    plan.iter()
        .map(|c| {
            // ⌊N·(C_i + c_i/2)/C⌋, in integers: ⌊N·(2·C_i + c_i) / (2·C)⌋.
            let s = (shards * (2 * before + c.cost as u128) / (2 * total)).min(shards - 1);
            before += c.cost as u128;
            s as usize
        })
        .collect()
}

/// The clean passes shard `shard` simulates under `owner`: per unit it owns chunks of, the
/// most any of them reads.
pub fn shard_passes(plan: &[PlannedChunk], owner: &[usize], shard: usize) -> usize {
    let mut per_unit = std::collections::BTreeMap::new();
    for (c, _) in plan.iter().zip(owner).filter(|&(_, &o)| o == shard) {
        let p = per_unit.entry(c.unit).or_insert(0);
        *p = c.passes.max(*p);
    }
    per_unit.values().sum()
}

/// The clean passes one unsharded run simulates for `plan`'s chunks.
pub fn unsharded_passes(plan: &[PlannedChunk]) -> usize {
    shard_passes(plan, &vec![0; plan.len()], 0)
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
                unit: 0,
                passes: 1,
            })
            .collect();
        let owner = assign(&plan, 3);
        assert_eq!(owner, assign(&plan, 3), "not deterministic");
        // Consecutive runs: 3 + 3 + 4 chunks, costs 192, 192, 202.
        assert_eq!(owner, [0, 0, 0, 1, 1, 1, 2, 2, 2, 2]);
        let load = shard_costs(&plan, &owner, 3);
        assert_eq!(load, [192, 192, 202]);
        // More shards than chunks: some shards get nothing, every chunk one owner.
        let owner = assign(&plan, 16);
        assert!(owner.iter().all(|&s| s < 16));
        assert!(owner.windows(2).all(|w| w[0] < w[1]), "{owner:?}");
    }

    /// The paper's grid with two speeds: 31 clean passes a speed; 16 null chunks (cost
    /// 64·(1 + 2) = 192 each) and 16 indicator chunks (64·(1 + 31·2) = 4032 each) a speed,
    /// 135 168 in all. Worked by hand: 2 shards split at the speed boundary; in 4 (33 792
    /// each) shard 1 owns speed 0's null chunks and indicator chunks 0–7 (the midpoint of
    /// chunk 8 is 3072 + 8·4032 + 2016 > 33 792), shard 2 the rest of speed 0, and so on.
    #[test]
    fn shards_simulate_the_passes_of_their_own_chunks_only() {
        let study = crate::study::from_toml_str(
            "realisations = 1024\nspeeds_kmh = [100, 120]\n[noise]\nlevels = [0.0, 0.01]\n",
            std::path::Path::new("s.toml"),
        )
        .unwrap();
        let plan = chunk_plan(&study, 64);
        assert_eq!(plan.len(), 2 * (16 + 16));
        assert_eq!(unsharded_passes(&plan), 2 * 31);
        let one = assign(&plan, 1);
        assert_eq!(shard_passes(&plan, &one, 0), 62);
        let passes = |n: usize| {
            let owner = assign(&plan, n);
            (0..n)
                .map(|s| shard_passes(&plan, &owner, s))
                .collect::<Vec<_>>()
        };
        assert_eq!(passes(2), [31, 31]);
        let owner = assign(&plan, 4);
        assert_eq!(owner[..25], [vec![0; 16 + 8], vec![1]].concat());
        assert_eq!(passes(4), [31, 31, 31, 31]);
        // 128 shards: each indicator chunk alone (4032 > 135 168 / 128 = 1056), so 64 shards
        // read all 31 passes of their speed, and the null chunks fall into shards of their own
        // (1 pass each).
        let owner = assign(&plan, 128);
        let with_nulls: std::collections::BTreeSet<usize> = plan
            .iter()
            .zip(&owner)
            .filter(|(c, _)| c.key.null)
            .map(|(_, &o)| o)
            .collect();
        let total: usize = (0..128).map(|s| shard_passes(&plan, &owner, s)).sum();
        assert_eq!(total, 32 * 31 + with_nulls.len());
    }
}
