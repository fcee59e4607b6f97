//! Sharded runs (issue 10): which Monte Carlo chunks a study has and which clean passes each
//! reads ([`chunk_plan`]), how they are dealt to N shards ([`assign`]), and which shard this
//! process is ([`ShardSpec`]).
//!
//! A shard runs the whole engine with a [`ChunkStore`](super::ChunkStore) whose
//! [`wanted`](super::ChunkStore::wanted) is true for its own chunks only: it simulates the
//! clean passes and computes and saves its chunks, and its statistics (built on placeholders
//! for the chunks of other shards) are never written. `merge` runs the engine once more with
//! every chunk from the shards, so the statistics are those of an unsharded run, bit for bit:
//! a chunk's peaks depend only on its key (counter-based noise streams), never on who
//! computed them. It simulates the study's clean passes again, not the scan's template
//! banks, whose summary the first realisation chunks carry (`bank.rs`, "The summary").
//!
//! **What a chunk reads.** The plan lists the chunks unit by unit (a speed, or a variability
//! configuration), each unit's null chunks before its indicator chunks. Each chunk reads
//! some of its unit's [`PassSet`]s, the sets of clean passes the engine simulates for the
//! unit: a speed's healthy pass, its damaged passes, and with the scan (issue 12) its
//! template bank (zones × levels passes); a variability configuration's nominal reference
//! pass where every other pass is its chunks' own. A speed's null chunks read its healthy
//! pass and its bank, its indicator chunks all three. A shard simulates, per unit, the union
//! of the sets its chunks read, and nothing else (`run::run_chunks`); so sharding costs more
//! CPU than one machine only where chunks that read a common set are on different shards:
//! the **duplication** is Σ over shards of what each simulates − what one machine does.
//!
//! **Assignment (choice).** A *group* is the consecutive chunks of one unit of one kind
//! (null or not) that read the same sets. [`assign`] cuts the plan into *sequences*, each
//! dealt as k runs of consecutive chunks of about equal cost (`split`); a run is a
//! *piece*, and costs its chunks plus the sets they read. It starts with one sequence per
//! unit (no duplication) and, while there are fewer pieces than shards, refines the
//! sequence of the costliest piece (ties: plan order) by the cheaper (in duplication) of:
//! a unit's sequence not yet split becomes one sequence per group (what its groups read in
//! common is then simulated once per group: for a speed, the healthy pass and the bank), or
//! the sequence is split into k + 1 runs — whichever keeps the duplication (counted as if
//! every piece were on its own shard: an upper bound) within [`MAX_OVERHEAD`] of the
//! study's cost; when neither does, or the sequence has no more chunks, the refining stops.
//! Then the pieces go to the shards, costliest first, each to the least loaded (ties: plan
//! order, lowest shard). So the total CPU of the shards stays within [`MAX_OVERHEAD`] of one
//! machine's (as far as the cost model is right), and a study whose clean passes outweigh
//! its Monte Carlo (the paper's: 31 passes and a bank of 300, against 2 s of Monte Carlo)
//! keeps a speed's chunks together and leaves shards idle rather than simulating its passes
//! on each: `driveby validate --shards N` says so. Deterministic and depending on nothing
//! but the study, so every shard of an array computes the same assignment on its own.
//! [`shard_passes`] counts the clean passes a shard simulates, [`unsharded_passes`] those of
//! one machine.
//!
//! **Cost.** A chunk's cost is its realisations (or null pairs) times one plus the signals
//! each forms (the damage cases × noise levels of a realisation, the noise levels of a null
//! pair), plus, in a variability configuration whose every pass differs, [`PASS_COST`] × cars
//! per pass it simulates (K baseline passes and one tested pass per damage case a
//! realisation, K + 1 a null pair). A pass set costs [`PASS_COST`] × cars a pass. With the
//! scan, a variability study's ensemble configurations all read one study-wide set, the
//! nominal template bank ([`ChunkPlan::shared_sets`]): every shard holding any of their
//! chunks simulates it once, so spreading configurations over shards duplicates it and the
//! cap weighs that too: when a shard per configuration would pass the cap, those
//! configurations start as one sequence whose runs part only while it holds (a
//! configuration the plain engine runs has its own bank). The
//! pass-count sweep's chunks (`pass_sweep`) follow the study's own null (indicator) chunks
//! of a speed in its null (indicator) group and read the same pass sets, each costing one
//! unit more per noise slot beyond the study's K + 1. A model of the time, for balance and
//! for the overhead cap.
//!
//! Pure: no file or environment access (the environment comes in as a lookup function).

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;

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

/// One set of clean passes of a unit that chunks read (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PassSet {
    /// What the passes are, e.g. `template bank`.
    pub name: &'static str,
    pub passes: usize,
    /// What simulating them costs.
    pub cost: u64,
}

/// One chunk of the plan, its cost, and the clean passes it reads (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannedChunk {
    pub key: ChunkKey,
    pub cost: u64,
    /// The unit (speed or configuration, in plan order) whose clean passes it reads.
    pub unit: usize,
    /// The unit's pass sets it reads: bit i stands for [`ChunkPlan::pass_sets`]`[unit][i]`.
    pub reads: u64,
    /// Whether it also reads the study-wide sets, [`ChunkPlan::shared_sets`].
    pub shared: bool,
}

/// A study's chunks in the order the engine asks for them, and the pass sets of each unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkPlan {
    pub chunks: Vec<PlannedChunk>,
    /// Per unit, its pass sets (at most 64).
    pub pass_sets: Vec<Vec<PassSet>>,
    /// Pass sets that belong to no one unit: a variability study's nominal template bank,
    /// which every ensemble configuration's chunks read (simulated once per process).
    pub shared_sets: Vec<PassSet>,
}

impl ChunkPlan {
    /// The clean passes one process computing `chunks` simulates, and their cost: per unit,
    /// the union of the sets its chunks read.
    pub fn passes_read<'a>(
        &self,
        chunks: impl IntoIterator<Item = &'a PlannedChunk>,
    ) -> (usize, u64) {
        let mut reads: BTreeMap<usize, u64> = BTreeMap::new();
        let mut shared = false;
        for c in chunks {
            *reads.entry(c.unit).or_default() |= c.reads;
            shared |= c.shared;
        }
        let mut out = (0, 0);
        if shared {
            for set in &self.shared_sets {
                out.0 += set.passes;
                out.1 += set.cost;
            }
        }
        for (unit, bits) in reads {
            for (i, set) in self.pass_sets[unit].iter().enumerate() {
                if bits >> i & 1 == 1 {
                    out.0 += set.passes;
                    out.1 += set.cost;
                }
            }
        }
        out
    }

    /// The cost of the plan's chunks, without the clean passes.
    pub fn chunk_cost(&self) -> u64 {
        self.chunks.iter().map(|c| c.cost).sum()
    }
}

/// Every chunk a run of `study` with chunks of `chunk` realisations computes, in the order
/// the engine asks for them: per configuration (variability) or speed, the null chunks, then
/// the indicator chunks; with the pass sets each reads (module docs).
pub fn chunk_plan(study: &Study, chunk: usize) -> ChunkPlan {
    let chunk = chunk.max(1);
    let levels = study.noise_levels.len() as u64;
    let cases = (study.damage_locations.len() * study.damage_levels.len()) as u64;
    let per_pass = PASS_COST * study.model.train.cars.max(1) as u64;
    // Clean passes of a speed: the healthy one and one per (location, level > 0).
    let damaged =
        study.damage_locations.len() * study.damage_levels.iter().filter(|&&l| l > 0.0).count();
    // The scan's template passes (issue 12), which every chunk of a speed reads, null and
    // indicator alike.
    let bank = study.scan.as_ref().map_or(0, |b| {
        super::bank::bank_zones(study, b).len() * b.levels.count()
    });
    let set = |name, passes: usize| PassSet {
        name,
        passes,
        cost: passes as u64 * per_pass,
    };
    // The unit's pass sets with what its null and its indicator chunks read of them (bit
    // masks); the plain engine's speed: healthy, damaged, bank.
    let plain_unit = || {
        let mut sets = vec![set("healthy pass", 1), set("damaged passes", damaged)];
        let (mut null, mut cells) = (0b01, 0b11);
        if bank > 0 {
            sets.push(set("template bank", bank));
            null |= 0b100;
            cells |= 0b100;
        }
        (sets, null, cells)
    };
    // Per unit: (configuration, speed index, passes per realisation and per null pair when
    // every pass differs, its pass sets, the null and indicator chunks' reads, whether its
    // chunks read the study-wide sets).
    type Unit = (usize, usize, (u64, u64), (Vec<PassSet>, u64, u64), bool);
    // A variability study's ensemble configurations share one nominal template bank.
    let shared_sets: Vec<PassSet> = if study.variability.is_some() && bank > 0 {
        vec![set("nominal template bank", bank)]
    } else {
        Vec::new()
    };
    let units: Vec<Unit> = match &study.variability {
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
                    (c, 0, (0, 0), plain_unit(), false)
                } else {
                    // The ensemble: one nominal reference pass, every other pass its chunk's,
                    // and with the scan the study's nominal bank.
                    let sets = vec![set("nominal reference pass", 1)];
                    let shared = !shared_sets.is_empty();
                    (
                        c,
                        0,
                        (k + 1 + damaged as u64, k + 1),
                        (sets, 0b1, 0b1),
                        shared,
                    )
                }
            })
            .collect(),
        None => (0..study.speeds_mps.len())
            .map(|s| (0, s, (0, 0), plain_unit(), false))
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
    let mut chunks = Vec::new();
    let mut pass_sets = Vec::new();
    for (
        unit,
        (configuration, speed_index, (per_r, per_j), (sets, null_reads, cell_reads), shared),
    ) in units.into_iter().enumerate()
    {
        pass_sets.push(sets);
        for (null, total, per, sims, reads) in [
            (true, study.null_pairs, levels, per_j, null_reads),
            (false, study.realisations, cases * levels, per_r, cell_reads),
        ] {
            for &(point, slots) in &points {
                for rs in chunk_ranges(total, chunk) {
                    chunks.push(PlannedChunk {
                        key: ChunkKey::new(speed_index, null, &rs)
                            .in_configuration(configuration)
                            .at_passes(point),
                        cost: rs.len() as u64 * (1 + per + slots + sims * per_pass),
                        unit,
                        reads,
                        shared,
                    });
                }
            }
        }
    }
    ChunkPlan {
        chunks,
        pass_sets,
        shared_sets,
    }
}

/// The maximal runs of consecutive chunks of `plan` on which `same` holds pairwise with the
/// run's first chunk, as index ranges.
fn runs_of(
    plan: &[PlannedChunk],
    same: impl Fn(&PlannedChunk, &PlannedChunk) -> bool,
) -> Vec<Range<usize>> {
    let mut out: Vec<Range<usize>> = Vec::new();
    for (i, c) in plan.iter().enumerate() {
        match out.last_mut() {
            Some(g) if same(&plan[g.start], c) => g.end = i + 1,
            _ => out.push(i..i + 1),
        }
    }
    out
}

/// `k` runs (at most one a chunk) of consecutive chunks of `seq` of about equal cost:
/// chunk i of the sequence goes to run ⌊k·(C_i + c_i/2)/C⌋, C_i the cost of its chunks
/// before it, c_i its own, kept to the run of the chunk before or the next one and leaving a
/// chunk for every later run, so that no run is empty.
fn split(plan: &[PlannedChunk], seq: &Range<usize>, k: usize) -> Vec<usize> {
    let n = seq.len();
    let k = k.clamp(1, n.max(1));
    let total: u128 = plan[seq.clone()]
        .iter()
        .map(|c| c.cost as u128)
        .sum::<u128>()
        .max(1);
    let mut before = 0u128;
    let mut last = 0usize;
    plan[seq.clone()]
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

/// A sequence of [`assign`]: consecutive chunks dealt as `k` runs, and per run its cost
/// (chunks and the passes they read) and the cost of its passes alone.
struct Sequence {
    range: Range<usize>,
    k: usize,
    run: Vec<usize>,
    cost: Vec<u64>,
    passes: Vec<u64>,
}

impl Sequence {
    fn new(plan: &ChunkPlan, range: Range<usize>, k: usize) -> Self {
        let run = split(&plan.chunks, &range, k);
        let runs = run.iter().max().map_or(0, |&r| r + 1);
        let mut members: Vec<Vec<&PlannedChunk>> = vec![Vec::new(); runs];
        for (c, &r) in plan.chunks[range.clone()].iter().zip(&run) {
            members[r].push(c);
        }
        let passes: Vec<u64> = members
            .iter()
            .map(|m| plan.passes_read(m.iter().copied()).1)
            .collect();
        let cost = members
            .iter()
            .zip(&passes)
            .map(|(m, p)| p + m.iter().map(|c| c.cost).sum::<u64>())
            .collect();
        Self {
            range,
            k: runs,
            run,
            cost,
            passes,
        }
    }

    fn pass_cost(&self) -> u64 {
        self.passes.iter().sum()
    }
}

/// The shard (0-based) of each chunk of `plan` among `shards` (module docs); `shards` ≥ 1.
pub fn assign(plan: &ChunkPlan, shards: usize) -> Vec<usize> {
    let shards = shards.max(1);
    let chunks = &plan.chunks;
    let alone = unsharded_pass_cost(plan);
    let budget = (MAX_OVERHEAD * (plan.chunk_cost() + alone) as f64) as u64;
    let groups = runs_of(chunks, |a, b| {
        a.unit == b.unit && a.key.null == b.key.null && a.reads == b.reads
    });
    // One sequence per unit; but when the units that read the study-wide sets would
    // duplicate them past the cap that way, those units start as one sequence (their runs
    // then part only while the cap allows).
    let by_unit = runs_of(chunks, |a, b| a.unit == b.unit);
    let separate = by_unit
        .iter()
        .map(|u| plan.passes_read(&chunks[u.clone()]).1)
        .sum::<u64>()
        - alone;
    let start = if separate > budget {
        runs_of(chunks, |a, b| a.unit == b.unit || (a.shared && b.shared))
    } else {
        by_unit
    };
    let mut seqs: Vec<Sequence> = start
        .into_iter()
        .map(|u| Sequence::new(plan, u, 1))
        .collect();
    // Passes simulated more than once, counting every piece as on a shard of its own.
    let mut extra = seqs.iter().map(Sequence::pass_cost).sum::<u64>() - alone;
    while seqs.iter().map(|s| s.k).sum::<usize>() < shards {
        // The sequence of the costliest piece (ties: plan order).
        let Some(s) = seqs
            .iter()
            .enumerate()
            .flat_map(|(s, q)| q.cost.iter().map(move |&c| (c, s)))
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)))
            .map(|(_, s)| s)
        else {
            break;
        };
        let q = &seqs[s];
        let now = q.pass_cost();
        // The refinements of it, each with the duplication it adds: a unit's sequence not yet
        // split into one sequence per group, or one more run.
        let mut options: Vec<(u64, Vec<Sequence>)> = Vec::new();
        let inner: Vec<&Range<usize>> = groups
            .iter()
            .filter(|g| q.range.start <= g.start && g.end <= q.range.end)
            .collect();
        if q.k == 1 && inner.len() > 1 {
            let v: Vec<Sequence> = inner
                .iter()
                .map(|g| Sequence::new(plan, (*g).clone(), 1))
                .collect();
            options.push((v.iter().map(Sequence::pass_cost).sum::<u64>() - now, v));
        }
        if q.k < q.range.len() {
            let v = Sequence::new(plan, q.range.clone(), q.k + 1);
            options.push((v.pass_cost() - now, vec![v]));
        }
        // The cheapest within the cap (ties: the first).
        let Some((added, v)) = options
            .into_iter()
            .filter(|(added, _)| extra + added <= budget)
            .min_by_key(|(added, _)| *added)
        else {
            break;
        };
        extra += added;
        seqs.splice(s..=s, v);
    }
    // The pieces, costliest first (ties: plan order), each to the least loaded shard.
    let mut pieces: Vec<(u64, usize, usize)> = seqs
        .iter()
        .enumerate()
        .flat_map(|(s, q)| {
            q.cost
                .iter()
                .enumerate()
                .map(move |(r, &cost)| (cost, s, r))
        })
        .collect();
    pieces.sort_by(|a, b| b.0.cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut load = vec![0u64; shards];
    let mut shard_of = std::collections::HashMap::new();
    for (cost, s, r) in pieces {
        let shard = (0..shards)
            .min_by_key(|&i| (load[i], i))
            .expect("at least one shard");
        load[shard] += cost;
        shard_of.insert((s, r), shard);
    }
    let mut owner = vec![0; chunks.len()];
    for (s, q) in seqs.iter().enumerate() {
        for (i, &r) in q.range.clone().zip(&q.run) {
            owner[i] = shard_of[&(s, r)];
        }
    }
    owner
}

/// The total cost per shard of an assignment ([`assign`]): its chunks' costs, without the
/// clean passes.
pub fn shard_costs(plan: &ChunkPlan, owner: &[usize], shards: usize) -> Vec<u64> {
    let mut load = vec![0u64; shards.max(1)];
    for (c, &s) in plan.chunks.iter().zip(owner) {
        load[s] += c.cost;
    }
    load
}

/// The clean passes shard `shard` simulates under `owner`, and their cost: per unit it owns
/// chunks of, the union of the sets they read.
fn shard_reads(plan: &ChunkPlan, owner: &[usize], shard: usize) -> (usize, u64) {
    plan.passes_read(
        plan.chunks
            .iter()
            .zip(owner)
            .filter(|&(_, &o)| o == shard)
            .map(|(c, _)| c),
    )
}

/// The clean passes shard `shard` simulates under `owner` (module docs).
pub fn shard_passes(plan: &ChunkPlan, owner: &[usize], shard: usize) -> usize {
    shard_reads(plan, owner, shard).0
}

/// What simulating [`shard_passes`] costs.
pub fn shard_pass_cost(plan: &ChunkPlan, owner: &[usize], shard: usize) -> u64 {
    shard_reads(plan, owner, shard).1
}

/// The clean passes one unsharded run simulates for `plan`'s chunks.
pub fn unsharded_passes(plan: &ChunkPlan) -> usize {
    plan.passes_read(&plan.chunks).0
}

/// What simulating [`unsharded_passes`] costs.
pub fn unsharded_pass_cost(plan: &ChunkPlan) -> u64 {
    plan.passes_read(&plan.chunks).1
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

    /// A plan of one pass set per unit (`sets[unit]`: its passes and cost) and chunks
    /// `(unit, null, cost)` that read it.
    fn chunks(sets: &[(usize, u64)], costs: &[(usize, bool, u64)]) -> ChunkPlan {
        ChunkPlan {
            chunks: costs
                .iter()
                .enumerate()
                .map(|(i, &(unit, null, cost))| PlannedChunk {
                    key: ChunkKey::new(unit, null, &(i * 64..(i + 1) * 64)),
                    cost,
                    unit,
                    reads: 1,
                    shared: false,
                })
                .collect(),
            shared_sets: Vec::new(),
            pass_sets: sets
                .iter()
                .map(|&(passes, cost)| {
                    vec![PassSet {
                        name: "passes",
                        passes,
                        cost,
                    }]
                })
                .collect(),
        }
    }

    #[test]
    fn assignment_is_balanced_and_covers_every_chunk_once() {
        // One group of ten chunks whose passes cost nothing: split freely.
        let plan = chunks(
            &[(1, 0)],
            &(0..10)
                .map(|i| (0, false, if i == 9 { 10 } else { 64 }))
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
            &[(1, 10), (5, 1000)],
            &(0..8)
                .map(|i| {
                    if i < 4 {
                        (0, false, 1000)
                    } else {
                        (1, false, 100)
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

    /// The paper's grid with two speeds and 1024 realisations, without the scan: 31 clean
    /// passes a speed (cost 31·4000 = 124 000); 16 null chunks (64·(1 + 2) = 192 each) and 16
    /// indicator chunks (64·(1 + 31·2) = 4032 each) a speed. Total 135 168 + 248 000, cap
    /// 19 158: a speed's null chunks may go apart from its indicator chunks (4000 for the
    /// healthy pass once more), an indicator group never (124 000 more): with four shards or
    /// more, the four groups go whole to four shards, costliest first.
    #[test]
    fn shards_simulate_the_passes_of_their_own_chunks_only() {
        let study = crate::study::from_toml_str(
            "realisations = 1024\nspeeds_kmh = [100, 120]\n[noise]\nlevels = [0.0, 0.01]\n\
             [scan]\nenabled = false\n",
            std::path::Path::new("s.toml"),
        )
        .unwrap();
        let plan = chunk_plan(&study, 64);
        assert_eq!(plan.chunks.len(), 2 * (16 + 16));
        assert_eq!(unsharded_passes(&plan), 2 * 31);
        assert_eq!(unsharded_pass_cost(&plan), 2 * 31 * PASS_COST);
        let passes = |n: usize| {
            let owner = assign(&plan, n);
            (0..n)
                .map(|s| shard_passes(&plan, &owner, s))
                .collect::<Vec<_>>()
        };
        assert_eq!(passes(1), [62]);
        // Two shards: a speed each, nothing simulated twice.
        assert_eq!(passes(2), [31, 31]);
        assert_eq!(passes(4), [31, 31, 1, 1]);
        let mut many = passes(128);
        assert_eq!(many.drain(..4).collect::<Vec<_>>(), [31, 31, 1, 1]);
        assert!(many.iter().all(|&p| p == 0));
    }

    /// A variability study with the scan: its ensemble configurations read one study-wide
    /// nominal bank, counted once for any set of their chunks however many configurations
    /// it spans (the engine simulates it once per process), while the configuration the
    /// plain engine runs ("none") has its own bank beside its healthy and damaged passes.
    /// Expected counts from the study's numbers: zones × levels templates, 1 healthy and
    /// 2 damaged passes, 1 nominal reference pass per ensemble configuration.
    #[test]
    fn a_variability_studys_nominal_bank_is_counted_once_per_process() {
        let study = crate::study::from_toml_str(
            "realisations = 2
null_pairs = 20
[damage]
levels = [0.0, 0.1, 0.2]
             [scan]
locations = 3
levels = 2
[variability]
baseline_passes = 2
             factorial = true
payload_kg = { uniform = [0, 3000] }
             temperature_c = { uniform = [0, 20] }
",
            std::path::Path::new("s.toml"),
        )
        .unwrap();
        let bank = 3 * 2;
        let plan = chunk_plan(&study, 64);
        assert_eq!(plan.shared_sets.len(), 1);
        assert_eq!(plan.shared_sets[0].passes, bank);
        let units = plan.pass_sets.len();
        assert!(units >= 3, "none, payload, temperature, all: {units}");
        let ensemble: Vec<&PlannedChunk> = plan.chunks.iter().filter(|c| c.shared).collect();
        let plain: Vec<&PlannedChunk> = plan.chunks.iter().filter(|c| !c.shared).collect();
        let ensemble_units: std::collections::BTreeSet<usize> =
            ensemble.iter().map(|c| c.unit).collect();
        assert_eq!(ensemble_units.len(), units - 1);
        assert_eq!(plan.passes_read(plain.iter().copied()).0, 1 + 2 + bank);
        assert_eq!(
            plan.passes_read(ensemble.iter().copied()).0,
            ensemble_units.len() + bank
        );
        assert_eq!(
            unsharded_passes(&plan),
            1 + 2 + bank + ensemble_units.len() + bank
        );
        // Spread over 16 shards, the bank's duplication stays within the cap.
        for shards in [2, 4, 16] {
            let owner = assign(&plan, shards);
            let total: u64 = (0..shards).map(|s| shard_pass_cost(&plan, &owner, s)).sum();
            let extra = total - unsharded_pass_cost(&plan);
            let cap = MAX_OVERHEAD * (plan.chunk_cost() + unsharded_pass_cost(&plan)) as f64;
            assert!(extra as f64 <= cap, "{shards} shards: {extra} > {cap}");
        }
        let first = ensemble[0].unit;
        let one: Vec<&PlannedChunk> = ensemble
            .iter()
            .copied()
            .filter(|c| c.unit == first)
            .collect();
        assert_eq!(
            plan.passes_read(one.iter().copied()),
            (1 + bank, (1 + bank) as u64 * PASS_COST)
        );
    }

    /// The oracle of the scan tests below, written out from the study's numbers and not from
    /// the plan's pass sets: for a study on the paper's grid (1 healthy and 30 damaged passes
    /// a speed, a one-car train) with the grid bank (30 × 10 templates, [`GRID`]), what shard
    /// `shard` simulates — per speed it has any chunk of, the healthy pass and the bank, and
    /// the 30 damaged passes when it has an indicator chunk of it — and its load: 64·(1 + 6)
    /// a null chunk of 64 pairs (six noise levels), 64·(1 + 31·6) an indicator chunk of 64
    /// realisations, plus 4000 a pass.
    fn paper_oracle(plan: &ChunkPlan, owner: &[usize], shard: usize) -> (usize, u64) {
        let mut speeds = std::collections::BTreeMap::<usize, bool>::new();
        let mut load = 0;
        for (c, _) in plan.chunks.iter().zip(owner).filter(|&(_, &o)| o == shard) {
            *speeds.entry(c.key.speed_index).or_default() |= !c.key.null;
            load += c.key.len as u64 * if c.key.null { 1 + 6 } else { 1 + 31 * 6 };
        }
        let passes: usize = speeds
            .values()
            .map(|&cells| 1 + 300 + if cells { 30 } else { 0 })
            .sum();
        (passes, load + 4000 * passes as u64)
    }

    /// The paper's scan bank as a grid of 30 zones × 10 levels (300 template passes, the cost
    /// these tests were set against; the linear bank has 30).
    const GRID: &str = "[scan]\ntemplates = \"grid\"\n";

    /// The paper's study with the grid bank of 300 templates: 1000 realisations
    /// and 1000 null pairs, 194 000 of Monte Carlo against 331 passes (1 324 000), cap 75 900.
    /// Putting the null chunks on a shard of their own would simulate the healthy pass and
    /// the bank twice (301 × 4000 = 1 204 000), far over: every chunk stays on one shard, at
    /// any shard count, and nothing is simulated twice.
    #[test]
    fn a_speeds_chunks_stay_together_when_splitting_them_would_pass_the_cap() {
        let study = crate::study::from_toml_str(GRID, std::path::Path::new("s.toml")).unwrap();
        let plan = chunk_plan(&study, 64);
        assert_eq!(unsharded_passes(&plan), 331);
        let total = paper_oracle(&plan, &vec![0; plan.chunks.len()], 0).1;
        assert_eq!(total, 194_000 + 1_324_000);
        assert!(301 * 4000 > total / 20);
        for n in [2, 4, 16] {
            let owner = assign(&plan, n);
            assert!(owner.iter().all(|&o| o == 0), "{n}: {owner:?}");
            assert_eq!(paper_oracle(&plan, &owner, 0), (331, total));
            assert_eq!(shard_passes(&plan, &owner, 0), 331);
        }
        // Three speeds: a speed a shard, every shard busy, still nothing twice.
        let study = crate::study::from_toml_str(
            &format!("speeds_kmh = [100, 110, 120]\n{GRID}"),
            std::path::Path::new("s.toml"),
        )
        .unwrap();
        let plan = chunk_plan(&study, 64);
        let owner = assign(&plan, 3);
        let mut of_speed = vec![std::collections::BTreeSet::new(); 3];
        for (c, &o) in plan.chunks.iter().zip(&owner) {
            of_speed[c.key.speed_index].insert(o);
        }
        assert_eq!(of_speed, [[0].into(), [1].into(), [2].into()]);
        for s in 0..3 {
            assert_eq!(
                paper_oracle(&plan, &owner, s),
                (331, 1_518_000),
                "shard {s}"
            );
        }
    }

    /// A million realisations and null pairs on the paper's grid with the bank: Monte Carlo
    /// 187 000 000 (indicators) + 7 000 000 (null), passes 1 324 000, cap 9 766 200. The null
    /// chunks go apart (+301 passes, 1 204 000); then each further piece of the indicator
    /// group adds 331 passes (1 324 000): six of them fit (9 148 000), a seventh would not
    /// (10 472 000). So 16 shards: the null group and 7 indicator runs on 8 shards, runs
    /// within two chunks of each other, and the duplication within the cap.
    #[test]
    fn a_large_study_is_split_as_far_as_the_cap_allows_and_balanced() {
        let study = crate::study::from_toml_str(
            &format!("realisations = 1000000\nnull_pairs = 1000000\n{GRID}"),
            std::path::Path::new("s.toml"),
        )
        .unwrap();
        let plan = chunk_plan(&study, 64);
        let owner = assign(&plan, 16);
        let shards: Vec<(usize, u64)> = (0..16).map(|s| paper_oracle(&plan, &owner, s)).collect();
        let total: u64 = 187_000_000 + 7_000_000 + 1_324_000;
        let budget = total / 20;
        let passes: usize = shards.iter().map(|s| s.0).sum();
        let extra = (passes - 331) as u64 * 4000;
        assert_eq!(extra, 1_204_000 + 6 * 1_324_000);
        assert!(extra <= budget && extra + 1_324_000 > budget);
        assert_eq!(
            (0..16)
                .map(|s| shard_passes(&plan, &owner, s))
                .sum::<usize>(),
            passes
        );
        let busy: Vec<u64> = shards.iter().filter(|s| s.0 > 0).map(|s| s.1).collect();
        assert_eq!(busy.len(), 8, "{shards:?}");
        // The null group: 7 000 000 + 301 passes, the least of the loads.
        let null = 7_000_000 + 301 * 4000;
        assert_eq!(*busy.iter().min().unwrap(), null, "{shards:?}");
        let runs: Vec<u64> = busy.iter().copied().filter(|&l| l != null).collect();
        let chunk = 64 * (1 + 31 * 6);
        assert!(
            runs.iter().max().unwrap() - runs.iter().min().unwrap() <= 2 * chunk,
            "{runs:?}"
        );
        assert_eq!(runs.iter().sum::<u64>(), 187_000_000 + 7 * 1_324_000);
    }
}
