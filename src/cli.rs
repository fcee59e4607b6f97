//! The command line: clap derive structs and the value parsers of their arguments (every
//! `A:B`-style value and every range rule of an argument is here, once). Handlers live in
//! `src/app/`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use driveby::wavelet::{PYWT_PRECISION, ScaleSpec};

/// Drive-by structural health monitoring of railway bridges: simulate train–track–bridge
/// passes, transform bogie accelerations with a Mexican-hat CWT (GPU or CPU), and turn
/// healthy-vs-damaged differences into detectability statistics.
#[derive(Debug, Parser)]
#[command(name = "driveby", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a detectability study: simulate, add noise, transform, write statistics and plots.
    Run(RunArgs),
    /// Merge the shard folders of a sharded run into the dataset an unsharded run writes.
    Merge(MergeArgs),
    /// Done and missing chunks of each shard folder of a sharded run.
    Status(StatusArgs),
    /// Write a Slurm array job (one task per shard) and its dependent merge job.
    Slurm(SlurmArgs),
    /// Print a Kubernetes Indexed Job (one index per shard) and its merge Job.
    K8s(K8sArgs),
    /// Check a study file and report every problem at once.
    Validate(ValidateArgs),
    /// Simulate one pass (or a moving force on the bare beam) and write its time histories.
    Simulate(SimulateArgs),
    /// Natural frequencies of the bridge beam (or of the coupled track + bridge).
    Modes(ModesArgs),
    /// Continuous wavelet transform of one column of a signal file.
    Cwt(CwtArgs),
    /// Score recorded passes against a healthy baseline fleet (calibrated false-alarm rate).
    Detect(DetectArgs),
    /// List the GPU adapters found and which one `--backend auto` picks.
    Devices,
    /// Convert every Parquet table of a results folder to CSV or MATLAB (.mat, Level 5).
    Export(ExportArgs),
    /// Redraw every figure of a results folder from its tables (PNG, SVG or PDF).
    Plot(PlotArgs),
}

/// The figure format of `driveby plot`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlotFormat {
    /// Raster, at --dpi (default 150), with its resolution recorded in the file.
    Png,
    /// Vector; text as outlines (looks the same without the font).
    Svg,
    /// Vector, one page per figure, 1 CSS pixel = 0.75 pt.
    Pdf,
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A results folder of `driveby run` (or `merge`).
    pub dir: PathBuf,
    #[arg(long, value_enum, default_value_t = PlotFormat::Png)]
    pub format: PlotFormat,
    /// Resolution of PNG figures, dots per inch (24 to 2400; a figure is 7.5 in wide).
    #[arg(long, default_value_t = driveby::output::plot::DEFAULT_DPI, value_parser = dpi())]
    pub dpi: u32,
    /// Where the figures go (default: the results folder itself).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn dpi() -> clap::builder::RangedI64ValueParser<u32> {
    let r = driveby::output::plot::DPI_RANGE;
    clap::value_parser!(u32).range(i64::from(*r.start())..=i64::from(*r.end()))
}

/// The flat-file format of `driveby export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
    /// One `.csv` per table (NULL is an empty cell; units in `units.csv`).
    Csv,
    /// One MATLAB Level 5 `.mat` per table: structs `data`, `units`, `metadata`.
    Mat,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A results folder (of `driveby run`, `detect`, or any folder of driveby Parquet files).
    pub dir: PathBuf,
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// Where the files go (default: the results folder itself).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Explicit raises of the resource limits a command checks before any work (as a study's
/// `[limits]` section: `driveby::study::limits`).
#[derive(Debug, Args)]
pub struct LimitArgs {
    /// Most time steps of the solver (default 1e9).
    #[arg(long, value_name = "N", value_parser = positive_f64)]
    pub max_time_steps: Option<f64>,
    /// Most memory, GB (default 16).
    #[arg(long, value_name = "GB", value_parser = positive_f64)]
    pub max_memory_gb: Option<f64>,
    /// Most bridge elements (default 100000).
    #[arg(long, value_name = "N", value_parser = positive_f64)]
    pub max_elements: Option<f64>,
}

impl LimitArgs {
    /// The limits, defaults raised by the flags given.
    pub fn limits(&self) -> driveby::study::limits::Limits {
        let d = driveby::study::limits::Limits::default();
        driveby::study::limits::Limits {
            max_time_steps: self.max_time_steps.unwrap_or(d.max_time_steps),
            max_memory_gb: self.max_memory_gb.unwrap_or(d.max_memory_gb),
            max_elements: self.max_elements.unwrap_or(d.max_elements),
        }
    }
}

fn positive_f64(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a positive finite number, got {v}")),
        Err(e) => Err(e.to_string()),
    }
}

/// Which CWT backend runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// A hardware GPU if one can be created, else the CPU (says which and why).
    Auto,
    /// A GPU adapter (software adapters such as lavapipe accepted); an error if none.
    Gpu,
    /// The CPU (rayon).
    Cpu,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The study file (TOML).
    pub study: PathBuf,
    /// Results folder (default: `results/<study name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overrides the study's `backend`.
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print only errors.
    #[arg(long)]
    pub quiet: bool,
    /// Run one shard of a sharded run: `I/N` (1-based) or `auto` (from the scheduler's
    /// array variables: Slurm, Kubernetes Indexed Job, AWS Batch). The shard computes its
    /// chunks into its folder (default `results/<study name>-shards/I-of-N`) and writes no
    /// statistics; `driveby merge` does.
    #[arg(long)]
    pub shard: Option<String>,
    /// The number of shards with `--shard auto`: needed under Kubernetes
    /// (`JOB_COMPLETION_INDEX`); under Slurm it takes the place of `SLURM_ARRAY_TASK_COUNT`,
    /// so that a task resubmitted alone (`sbatch --array=I`) is still shard I + 1 of N.
    #[arg(long, requires = "shard")]
    pub shard_count: Option<usize>,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard folders (`driveby run STUDY --shard I/N --out DIR`), any order.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Results folder of the merged dataset.
    #[arg(long)]
    pub out: PathBuf,
    /// The CWT backend of the clean passes (must be the shards' backend class and precision).
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print only errors.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// The study file (TOML).
    pub study: PathBuf,
    /// Also print which chunks each of N shards computes (`driveby run --shard I/N`).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub shards: Option<u64>,
}

#[derive(Debug, Args)]
pub struct SlurmArgs {
    /// The study file (TOML).
    pub study: PathBuf,
    /// Number of shards (array tasks).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub shards: u64,
    /// Results folder: shards in `DIR/shards/`, the dataset in `DIR/merged/`, the scripts in
    /// `DIR/slurm/` (default `results/<study name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `#SBATCH --partition`.
    #[arg(long)]
    pub partition: Option<String>,
    /// `#SBATCH --time` of each task (e.g. 02:00:00).
    #[arg(long)]
    pub time: Option<String>,
    /// `#SBATCH --cpus-per-task` (also the shard's `--threads`).
    #[arg(long)]
    pub cpus_per_task: Option<u32>,
    /// `#SBATCH --mem` (e.g. 4G).
    #[arg(long)]
    pub mem: Option<String>,
}

#[derive(Debug, Args)]
pub struct K8sArgs {
    /// The study file (TOML), as it is found inside the container under `--data`.
    pub study: PathBuf,
    /// Number of shards (completions of the Indexed Job).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub shards: u64,
    /// The container image holding `driveby` on its PATH.
    #[arg(long)]
    pub image: String,
    /// The persistent volume claim mounted at `/data` (study and results).
    #[arg(long, default_value = "driveby-data")]
    pub pvc: String,
}

#[derive(Debug, Args)]
pub struct StatusArgs {
    /// Shard folders (`driveby run STUDY --shard I/N --out DIR`).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
}

#[derive(Debug, Args)]
pub struct DamageArgs {
    /// Depth loss α in [0, 1) of the damaged elements.
    #[arg(long, requires = "damage_elements")]
    pub damage_level: Option<f64>,
    /// Damaged beam elements, 1-based, comma-separated (e.g. 22,23).
    #[arg(long, value_delimiter = ',', requires = "damage_level")]
    pub damage_elements: Option<Vec<usize>>,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Model file (TOML with `[vehicle]`, `[track]`, `[bridge]`, `[simulation]` sections).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Vehicle (or force) speed, km/h (default: the model's, 120).
    #[arg(long)]
    pub speed_kmh: Option<f64>,
    /// Time step, s (default: the model's, 1.25e-3).
    #[arg(long)]
    pub dt: Option<f64>,
    #[command(flatten)]
    pub damage: DamageArgs,
    /// The damage arose after the track was levelled: the damaged structure's extra dead-load
    /// sag becomes a rail profile the vehicle rides over (the model file's
    /// `[damage] dead_load_sag`).
    #[arg(long)]
    pub dead_load_sag: bool,
    /// Verification mode: a constant force of this many newtons crossing the bare beam
    /// (no track, no vehicle).
    #[arg(long)]
    pub moving_force: Option<f64>,
    #[command(flatten)]
    pub variation: PassVariationArgs,
    /// Output file, `.parquet` or `.csv`.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub limits: LimitArgs,
}

/// One pass of a robustness study, set by hand: what `[variability]` draws per pass.
#[derive(Debug, Args)]
pub struct PassVariationArgs {
    /// A vertical rail irregularity drawn from a standard spectrum: `fra:1` to `fra:6`,
    /// `german-low`, `german-high`, or `psd:FILE.csv` (a PSD table, header
    /// `wavenumber_rad_per_m,psd_m2_per_rad_per_m` or `wavenumber_cycles_per_m,psd_m3`).
    #[arg(long)]
    pub track_profile: Option<String>,
    /// Seed of the profile's random phases (the same seed gives the same profile).
    #[arg(long, default_value_t = 0, requires = "track_profile")]
    pub profile_seed: u64,
    /// The profile's wavelength band, m: MIN,MAX.
    #[arg(long, value_delimiter = ',', num_args = 2, requires = "track_profile")]
    pub profile_band_m: Option<Vec<f64>>,
    /// Bridge temperature, °C: the modulus follows E(T) = E·(1 − 0.003·(T − 20)) (concrete,
    /// Xia et al. 2006; docs/MODEL.md).
    #[arg(long, allow_negative_numbers = true)]
    pub temperature_c: Option<f64>,
    /// Payload added to each car's body mass, kg.
    #[arg(long, allow_negative_numbers = true)]
    pub payload_kg: Option<f64>,
    /// Identical cars in the train (the model's `[train] cars`).
    #[arg(long)]
    pub cars: Option<usize>,
}

#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Model file (TOML).
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub damage: DamageArgs,
    /// Number of frequencies.
    #[arg(long, default_value_t = 5)]
    pub count: usize,
    /// Modes of the coupled track + bridge system (bridge-dominated modes marked).
    #[arg(long)]
    pub coupled: bool,
    /// Print `{"frequencies_hz": [...]}`.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub limits: LimitArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DiscretisationArg {
    Sampled,
    Pywt,
}

#[derive(Debug, Args)]
pub struct CwtArgs {
    /// Signal file, `.parquet` or `.csv`.
    #[arg(long)]
    pub input: PathBuf,
    /// Column holding the signal.
    #[arg(long)]
    pub column: String,
    /// Sampling period, s (default: from a `time_s` column).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Scales `A:B[:STEP]` (step default 1).
    #[arg(long, group = "scale_spec", value_name = "A:B[:STEP]", value_parser = scale_range)]
    pub scales: Option<ScaleSpec>,
    /// Scales as a list `a,b,c`.
    #[arg(long, group = "scale_spec", value_delimiter = ',')]
    pub scales_list: Option<Vec<f64>>,
    /// A pseudo-frequency band `LO:HI` in Hz (with --scale-count).
    #[arg(
        long,
        group = "scale_spec",
        requires = "scale_count",
        value_name = "LO:HI",
        value_parser = band_hz
    )]
    pub band_hz: Option<(f64, f64)>,
    /// Number of log-spaced scales in --band-hz.
    #[arg(long)]
    pub scale_count: Option<usize>,
    #[arg(long, value_enum, default_value_t = DiscretisationArg::Sampled)]
    pub discretisation: DiscretisationArg,
    /// `pywt` precision (2^P points of the integrated wavelet), in 4..=20; 12 is PyWavelets
    /// ≥ 1.9's default, 10 that of PyWavelets ≤ 1.8 and MATLAB's classic `cwt`.
    #[arg(long, default_value_t = driveby::study::validate::DEFAULT_PRECISION, value_parser = pywt_precision())]
    pub precision: u32,
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
    /// 32 or 64 (the GPU computes in 32).
    #[arg(long)]
    pub precision_bits: Option<u32>,
    /// Output file (`.parquet`).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub limits: LimitArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum UnitsArg {
    /// m/s².
    Mps2,
    /// Standard gravities (9.80665 m/s²).
    G,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum NullArg {
    /// Leave-one-out: each baseline pass against the mean of the others.
    Loo,
    /// Leave-one-out plus leave-two-out pairs (at least 100 baseline passes).
    #[value(name = "loo+pairs")]
    LooPairs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MapsArg {
    /// A difference map and its plot for every tested pass.
    All,
    /// Only for the passes detected.
    Detected,
    /// None.
    None,
}

#[derive(Debug, Args)]
#[command(group(
    clap::ArgGroup::new("track").required(true).args(["position_column", "speed_kmh"])
))]
pub struct DetectArgs {
    /// Healthy recordings, `.csv` or `.parquet`: one file a pass, or files with a `pass` column.
    #[arg(long, num_args = 1.., required = true, value_name = "FILE")]
    pub baseline: Vec<PathBuf>,
    /// Recordings to test, as --baseline.
    #[arg(long, num_args = 1.., required = true, value_name = "FILE")]
    pub test: Vec<PathBuf>,
    /// The acceleration column (default: `front_bogie_acc_mps2`, else the file's only column
    /// named `*_mps2` or `*_g`).
    #[arg(long)]
    pub column: Option<String>,
    /// The acceleration's units, for a column whose name ends in neither `_mps2` nor `_g`.
    #[arg(long, value_enum)]
    pub units: Option<UnitsArg>,
    /// The time column, s.
    #[arg(long, default_value = "time_s")]
    pub time_column: String,
    /// The column of positions along the track, m, increasing in the direction of travel.
    #[arg(long)]
    pub position_column: Option<String>,
    /// Instead of positions: every pass at this constant speed, km/h (position = speed ×
    /// time, so time 0 is the moment the sensor is at position 0).
    #[arg(long)]
    pub speed_kmh: Option<f64>,
    /// Where the bridge starts, m (in the positions' frame).
    #[arg(long, allow_negative_numbers = true)]
    pub bridge_start_m: f64,
    /// Where the bridge ends, m.
    #[arg(long, allow_negative_numbers = true)]
    pub bridge_end_m: f64,
    /// Recorded track kept beyond each end of the bridge, m (default: 3 × the largest scale
    /// in metres).
    #[arg(long)]
    pub margin_m: Option<f64>,
    /// Step of the common position grid, m (default 1/24 m: the paper's 1.25 ms at 120 km/h).
    #[arg(long)]
    pub grid_step_m: Option<f64>,
    /// Scales `A:B[:STEP]` in grid samples (default 10:50, the paper's).
    #[arg(long, value_name = "A:B[:STEP]", value_parser = scale_range)]
    pub scales: Option<ScaleSpec>,
    /// False-alarm rate α in (0, 1).
    #[arg(long, default_value_t = 0.05)]
    pub false_alarm_rate: f64,
    /// Longest step between samples, s (default: the longest that still samples the smallest
    /// scale's band at the pass's speed).
    #[arg(long)]
    pub max_gap_s: Option<f64>,
    /// How the null distribution is formed from the baseline.
    #[arg(long, value_enum, default_value_t = NullArg::Loo)]
    pub null: NullArg,
    /// Which tested passes get a difference map (Parquet) and its plot (PNG).
    #[arg(long, value_enum, default_value_t = MapsArg::All)]
    pub maps: MapsArg,
    /// Also write a study file of this fleet (its baseline passes, speed spread and
    /// pass-to-pass scatter as a noise level) for `driveby run`: what damage would this fleet
    /// detect?
    #[arg(long, value_name = "FILE.toml")]
    pub calibrate_study: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// `--precision`: an integer in [`PYWT_PRECISION`].
fn pywt_precision() -> clap::builder::RangedI64ValueParser<u32> {
    clap::value_parser!(u32)
        .range(i64::from(*PYWT_PRECISION.start())..=i64::from(*PYWT_PRECISION.end()))
}

/// Two or three numbers separated by `:` (the text of `--scales` or `--band-hz`).
fn numbers(text: &str, form: &str) -> Result<Vec<f64>, String> {
    text.split(':')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{s}` is not a number (use {form})"))
        })
        .collect()
}

/// `--scales A:B[:STEP]`: a range of scales in samples, step 1 by default (its values are
/// checked when the scales are resolved at the signal's Δ).
fn scale_range(text: &str) -> Result<ScaleSpec, String> {
    match *numbers(text, "A:B[:STEP]")?.as_slice() {
        [start, end] => Ok(ScaleSpec::Range {
            start,
            end,
            step: 1.0,
        }),
        [start, end, step] => Ok(ScaleSpec::Range { start, end, step }),
        _ => Err("expected A:B or A:B:STEP".into()),
    }
}

/// `--band-hz LO:HI`: a pseudo-frequency band in Hz.
fn band_hz(text: &str) -> Result<(f64, f64), String> {
    match *numbers(text, "LO:HI")?.as_slice() {
        [lo, hi] => Ok((lo, hi)),
        _ => Err("expected LO:HI in Hz".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_and_band_values_parse_once_here() {
        assert_eq!(
            scale_range("10:50"),
            Ok(ScaleSpec::Range {
                start: 10.0,
                end: 50.0,
                step: 1.0
            })
        );
        assert_eq!(
            scale_range(" 1:3: 0.5"),
            Ok(ScaleSpec::Range {
                start: 1.0,
                end: 3.0,
                step: 0.5
            })
        );
        assert!(
            scale_range("1:x")
                .unwrap_err()
                .contains("`x` is not a number")
        );
        assert!(scale_range("1").unwrap_err().contains("A:B or A:B:STEP"));
        assert_eq!(band_hz("2:20"), Ok((2.0, 20.0)));
        assert!(band_hz("2:20:3").unwrap_err().contains("LO:HI"));
    }

    #[test]
    fn precision_range_is_the_wavelets() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
        for (p, ok) in [("3", false), ("4", true), ("20", true), ("21", false)] {
            let r = Cli::try_parse_from([
                "driveby",
                "cwt",
                "--input",
                "x.csv",
                "--column",
                "v",
                "--scales",
                "1:3",
                "--precision",
                p,
                "--out",
                "o.parquet",
            ]);
            assert_eq!(r.is_ok(), ok, "--precision {p}");
        }
    }
}
