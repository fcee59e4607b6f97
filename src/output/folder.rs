//! A results folder belongs to one run at a time and holds only what its manifest vouches
//! for.
//!
//! - [`RunLock`]: an advisory lock (`File::try_lock`, `flock` on Unix) on `DIR/.driveby-lock`,
//!   held for the whole run, with the holder's pid in the file; a second run into the same
//!   folder is refused with that pid. The lock file is removed (while still locked) when the
//!   run ends; a run killed outright leaves it, unlocked, and the next run takes it over.
//! - [`remove_partials`]: the `.driveby-partial-*` temporaries of an interrupted write
//!   ([`super::table::write_atomically`], the PNG writer), removed when the next run starts.
//! - [`remove_stale`]: every file a driveby command could have written into the folder
//!   ([`is_driveby_output`]: the tables and plots of `run`, the files of `detect`,
//!   `manifest.json`) that this run did not write, removed before its manifest is written.
//!   Files driveby did not write are never touched.
//!
//! Both removals are only safe while the lock is held (another run's temporaries are not
//! orphans).

use std::fs::{File, OpenOptions, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::OutputError;

/// The lock file inside a results folder.
pub const LOCK_FILE: &str = ".driveby-lock";
/// How every temporary file driveby writes is named.
pub const PARTIAL_PREFIX: &str = ".driveby-partial-";

/// The tables `driveby run` writes (`output::results`).
const RUN_TABLES: [&str; 11] = [
    "detectability.parquet",
    "roc.parquet",
    "pod_model.parquet",
    "pod_model_curves.parquet",
    "pass_sweep.parquet",
    "pass_sweep_summary.parquet",
    "summary.parquet",
    "realisations.parquet",
    "passes.parquet",
    "signals.parquet",
    "scalograms.parquet",
];
/// The tables `driveby detect` writes (`output::detection`); its maps are `maps/pass_N.*`.
const DETECT_TABLES: [&str; 2] = ["detect.parquet", "null.parquet"];
/// The sub-folder of `driveby detect`'s maps.
const MAPS_DIR: &str = "maps";

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Removes `path`; a file already gone is not an error.
///
/// # Errors
/// Any other failure to remove it.
pub fn remove_file(path: &Path) -> Result<(), OutputError> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(OutputError::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

/// The exclusive hold of one run on a results folder (module docs). Dropping it removes
/// the lock file, then releases the lock.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
    file: File,
}

impl RunLock {
    /// Takes the lock of `dir` (created if missing) and writes this process's pid into it.
    ///
    /// # Errors
    /// [`OutputError::Busy`] naming the holder's pid when another run holds it; an I/O
    /// failure creating the folder or the lock file.
    pub fn acquire(dir: &Path) -> Result<Self, OutputError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let path = dir.join(LOCK_FILE);
        // The holder removes the file before it unlocks; a run that opened the old file in
        // between locks an unlinked inode, sees that the path is no longer it, and retries.
        for _ in 0..100 {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io(&path))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let pid = std::fs::read_to_string(&path)
                        .ok()
                        .map(|s| s.trim().to_string())
                        .filter(|s| !s.is_empty());
                    return Err(OutputError::Busy {
                        dir: dir.to_path_buf(),
                        pid: pid.unwrap_or_else(|| "unknown".into()),
                    });
                }
                Err(TryLockError::Error(source)) => {
                    return Err(OutputError::Io { path, source });
                }
            }
            if !same_file(&file, &path) {
                continue;
            }
            file.set_len(0).map_err(io(&path))?;
            writeln!(file, "{}", std::process::id()).map_err(io(&path))?;
            file.sync_all().map_err(io(&path))?;
            return Ok(Self { path, file });
        }
        Err(OutputError::Format {
            path,
            message: "the lock file keeps being replaced; is another run starting and \
                      stopping in a loop?"
                .into(),
        })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Removed while still locked, so no other run can have taken this file meanwhile.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Whether the open `file` is the file now at `path`.
fn same_file(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        path.exists()
    }
}

/// Whether `rel` (a path relative to a results folder, `/`-separated) names a file a
/// driveby command writes there.
pub fn is_driveby_output(rel: &str) -> bool {
    if let Some(name) = rel.strip_prefix(MAPS_DIR).and_then(|r| r.strip_prefix('/')) {
        return is_detect_map(name);
    }
    rel == "manifest.json"
        || RUN_TABLES.contains(&rel)
        || DETECT_TABLES.contains(&rel)
        || super::plot::is_plot_name(rel)
}

/// `pass_NNNN.parquet` / `pass_NNNN.png` (`output::detection::map_stem`).
fn is_detect_map(name: &str) -> bool {
    let Some(stem) = name
        .strip_suffix(".parquet")
        .or_else(|| name.strip_suffix(".png"))
    else {
        return false;
    };
    stem.strip_prefix("pass_")
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// Every `.driveby-partial-*` file directly in `dir` (and in its `maps/`); returns how
/// many were removed. A missing folder has none.
///
/// # Errors
/// The folder cannot be read or a temporary file cannot be removed.
pub fn remove_partials(dir: &Path) -> Result<usize, OutputError> {
    let mut n = 0;
    for d in [dir.to_path_buf(), dir.join(MAPS_DIR)] {
        for (name, path) in files_in(&d)? {
            if name.starts_with(PARTIAL_PREFIX) {
                remove_file(&path)?;
                n += 1;
            }
        }
    }
    Ok(n)
}

/// Removes every driveby output in `dir` ([`is_driveby_output`]) that is not in `keep`;
/// returns the paths removed. An emptied `maps/` goes too.
///
/// # Errors
/// The folder cannot be read or a file cannot be removed.
pub fn remove_stale(dir: &Path, keep: &[PathBuf]) -> Result<Vec<PathBuf>, OutputError> {
    // A kept path is as written (`out/x.parquet` under a relative `dir = out`) or relative
    // to `dir` (`x.parquet`): both forms are kept (before, the first was joined to `dir`
    // once more, so a relative `--out` removed the dataset it had just written).
    let keep: Vec<PathBuf> = keep.iter().flat_map(|p| [p.clone(), dir.join(p)]).collect();
    let mut removed = Vec::new();
    for (sub, prefix) in [(dir.to_path_buf(), ""), (dir.join(MAPS_DIR), "maps/")] {
        for (name, path) in files_in(&sub)? {
            if is_driveby_output(&format!("{prefix}{name}")) && !keep.contains(&path) {
                remove_file(&path)?;
                removed.push(path);
            }
        }
    }
    // Only when empty: a maps/ holding anything else stays.
    let _ = std::fs::remove_dir(dir.join(MAPS_DIR));
    Ok(removed)
}

/// The plain files directly in `dir` (name, path); none when it does not exist.
fn files_in(dir: &Path) -> Result<Vec<(String, PathBuf)>, OutputError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => {
            return Err(OutputError::Io {
                path: dir.to_path_buf(),
                source,
            });
        }
    };
    let mut v = Vec::new();
    for e in entries {
        let e = e.map_err(io(dir))?;
        if e.file_type().map_err(io(dir))?.is_file() {
            v.push((e.file_name().to_string_lossy().into_owned(), e.path()));
        }
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driveby_names_are_recognised_and_others_are_not() {
        for yes in [
            "manifest.json",
            "summary.parquet",
            "passes.parquet",
            "max_difference_vs_damage.png",
            "pod_vs_damage.png",
            "pod_vs_damage_speed1_loc0.png",
            "pod_vs_damage_track_profile.png",
            "detectability_map_all_speed0_loc1.png",
            "d90_by_configuration.png",
            "d90_by_configuration_speed0_loc1.png",
            "detectability_map_speed0_loc2.png",
            "difference_map_speed0_loc0_damage10.0pct_noise1.00pct.png",
            "detect.parquet",
            "maps/pass_0001.png",
            "maps/pass_12345.parquet",
            // Names with values (issue 13), in every figure format.
            "pod_vs_damage_120kmh_el22-23.png",
            "pod_vs_damage_track_profile_120kmh_el22-23.pdf",
            "detectability_map_80.5kmh_el22-23+50-51.svg",
            "d90_by_configuration_120kmh_el22-23.png",
            "difference_map_120kmh_el22-23_damage10pct_noise0.5pct.png",
            "max_difference_vs_damage.pdf",
        ] {
            assert!(is_driveby_output(yes), "{yes}");
        }
        for no in [
            "notes.txt",
            "summary.csv",
            "my_plot.png",
            "pod_vs_damage_speedX_loc0.png",
            "pod_vs_damage_mine.png",
            "d90_by_configuration_all.png",
            "maps/pass_.png",
            "maps/other.png",
            "pod_vs_damage_120kmh_el22-23.jpg",
            "pod_vs_damage_120kmh_el22-23_final.png",
            // Earlier names are only ever PNG.
            "pod_vs_damage.pdf",
            "sub/summary.parquet",
            "study.toml",
        ] {
            assert!(!is_driveby_output(no), "{no}");
        }
    }

    #[test]
    fn a_second_lock_is_refused_with_the_holders_pid_and_released_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let lock = RunLock::acquire(dir.path()).unwrap();
        let pid = std::process::id().to_string();
        assert_eq!(
            std::fs::read_to_string(lock.path()).unwrap().trim(),
            pid.as_str()
        );
        let err = RunLock::acquire(dir.path()).unwrap_err();
        assert!(
            matches!(&err, OutputError::Busy { pid: p, .. } if *p == pid),
            "{err}"
        );
        drop(lock);
        assert!(!dir.path().join(LOCK_FILE).exists());
        let again = RunLock::acquire(dir.path()).unwrap();
        drop(again);
    }

    #[test]
    fn stale_outputs_and_partials_go_and_foreign_files_stay() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("maps")).unwrap();
        for f in [
            "summary.parquet",
            "signals.parquet",
            "pod_vs_damage.png",
            "notes.txt",
            ".driveby-partial-abc",
            "maps/pass_0003.png",
            "maps/.driveby-partial-1",
        ] {
            std::fs::write(d.join(f), b"x").unwrap();
        }
        assert_eq!(remove_partials(d).unwrap(), 2);
        let removed = remove_stale(d, &[d.join("summary.parquet")]).unwrap();
        assert_eq!(removed.len(), 3, "{removed:?}");
        let mut left: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["notes.txt", "summary.parquet"]);
    }
}
