//! The on-disk pipeline cache: compiled compute pipelines kept between runs, so that a
//! small study's start-up is not decided by shader compilation.
//!
//! Where the device has `Features::PIPELINE_CACHE` (wgpu offers it on Vulkan, lavapipe
//! included), every pipeline of [`super::GpuCwt`] is created through one
//! `wgpu::PipelineCache`, seeded from the file `<dir>/<key>.bin` when it exists and written
//! back (a temporary file, then a rename, so a reader never sees half a file and two runs
//! writing at once leave one whole file) after pipelines were made. `<key>` is
//! `wgpu::util::pipeline_cache_key` of the adapter (vendor and device); wgpu checks a
//! loaded file's header — its own format version, the adapter, the driver's validation
//! key, the length and a checksum of the data — and starts an empty cache when any of them
//! does not match (`fallback`), so a stale, foreign or damaged file costs a compilation,
//! never a wrong pipeline. A cache that cannot be read or written is no error: the
//! pipelines are then compiled as without one.
//!
//! `<dir>` ([`CacheLocation::from_env`]): `$DRIVEBY_PIPELINE_CACHE` if set (`off` turns the
//! cache off), else `$XDG_CACHE_HOME/driveby/pipelines`, else
//! `$HOME/.cache/driveby/pipelines`; with none of them, no cache.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The environment variable naming the cache's folder, or `off`.
pub const ENV: &str = "DRIVEBY_PIPELINE_CACHE";

/// Where the pipeline cache lives (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheLocation {
    /// No cache: every pipeline is compiled.
    Off,
    /// Files in this folder (created when the first one is written).
    Dir(PathBuf),
}

impl CacheLocation {
    /// The location the environment gives (module docs).
    pub fn from_env() -> Self {
        let var = |name| std::env::var_os(name).filter(|v| !v.is_empty());
        if let Some(v) = var(ENV) {
            return if v == "off" {
                Self::Off
            } else {
                Self::Dir(PathBuf::from(v))
            };
        }
        let base = var("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| var("HOME").map(|h| PathBuf::from(h).join(".cache")));
        base.map_or(Self::Off, |b| {
            Self::Dir(b.join("driveby").join("pipelines"))
        })
    }
}

/// A device's pipeline cache and the file it is kept in.
pub(super) struct DiskCache {
    pub(super) cache: wgpu::PipelineCache,
    path: PathBuf,
    /// What the file held when opened or last written (nothing is written if unchanged).
    saved: Mutex<Option<Vec<u8>>>,
}

impl std::fmt::Debug for DiskCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DiskCache")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl DiskCache {
    /// The cache of `device` (on `adapter`) at `location`, seeded from its file; `None`
    /// where the device has no `PIPELINE_CACHE`, wgpu gives the adapter no key, or the
    /// location is [`CacheLocation::Off`].
    pub(super) fn open(
        device: &wgpu::Device,
        adapter: &wgpu::AdapterInfo,
        location: &CacheLocation,
    ) -> Option<Self> {
        let CacheLocation::Dir(dir) = location else {
            return None;
        };
        if !device.features().contains(wgpu::Features::PIPELINE_CACHE) {
            return None;
        }
        let key = wgpu::util::pipeline_cache_key(adapter)?;
        let path = dir.join(format!("{key}.bin"));
        let data = std::fs::read(&path).ok();
        // SAFETY: `data` is what `PipelineCache::get_data` returned for an adapter with the
        // same `pipeline_cache_key` (the file is named by it and only `save` writes it,
        // atomically). wgpu validates its header and checksum against this adapter and
        // driver before any of it reaches the driver, and `fallback` makes a file that
        // fails (stale, foreign, damaged, or not ours at all) an empty cache.
        let cache = unsafe {
            device.create_pipeline_cache(&wgpu::PipelineCacheDescriptor {
                label: Some("driveby pipeline cache"),
                data: data.as_deref(),
                fallback: true,
            })
        };
        Some(Self {
            cache,
            path,
            saved: Mutex::new(data),
        })
    }

    /// The file the cache is kept in.
    pub(super) fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the cache's data to its file if it changed (module docs); failures are
    /// ignored (the next run compiles again).
    pub(super) fn save(&self) {
        let Some(data) = self.cache.get_data() else {
            return;
        };
        let mut saved = self.saved.lock().unwrap_or_else(|p| p.into_inner());
        if saved.as_deref() == Some(data.as_slice()) {
            return;
        }
        if write_atomically(&self.path, &data).is_ok() {
            *saved = Some(data);
        }
    }
}

/// `data` into `path` through a temporary file in the same folder and a rename.
fn write_atomically(path: &Path, data: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = path.with_extension(format!("bin.tmp-{}", std::process::id()));
    std::fs::write(&tmp, data)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}
