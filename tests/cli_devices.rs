//! `driveby devices`: lists the adapters with their limits and says what `auto` picks; with
//! the Vulkan drivers hidden it finds none (GL is never used) and `auto` is the CPU.

use crate::common::driveby;

const LIMITS: [&str; 5] = [
    "max_storage_buffer_binding_size",
    "max_buffer_size",
    "max_compute_workgroups_per_dimension",
    "max_compute_invocations_per_workgroup",
    "max_compute_workgroup_storage_size",
];

fn run(hide_drivers: bool) -> (bool, String) {
    let mut cmd = driveby();
    cmd.arg("devices").env_remove("WGPU_BACKEND");
    if hide_drivers {
        cmd.env("VK_ICD_FILENAMES", "/nonexistent")
            .env("VK_DRIVER_FILES", "/nonexistent");
    }
    let out = cmd.output().expect("spawn driveby devices");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

#[test]
fn devices_lists_adapters_with_limits_and_the_auto_choice() {
    let (ok, text) = run(false);
    assert!(ok, "driveby devices failed:\n{text}");
    let auto = text
        .lines()
        .find(|l| l.starts_with("auto: "))
        .unwrap_or_else(|| panic!("no `auto:` line:\n{text}"));
    if text.contains("none found") {
        assert!(
            std::env::var("DRIVEBY_REQUIRE_GPU").as_deref() != Ok("1"),
            "DRIVEBY_REQUIRE_GPU=1 but no adapter listed:\n{text}"
        );
        assert!(auto.starts_with("auto: cpu"), "{auto}");
        return;
    }
    for limit in LIMITS {
        assert!(text.contains(limit), "limit {limit} not listed:\n{text}");
    }
    assert!(
        text.lines().any(|l| l.trim_start().starts_with("timestamp queries ")
            && l.contains(", subgroups ")),
        "the optional features are not listed:\n{text}"
    );
    // Software adapters only (lavapipe in CI): auto runs the CPU and says why; a hardware
    // adapter: auto runs the GPU on it.
    let hardware = text
        .lines()
        .any(|l| l.contains("device type") && !l.contains("(software)"));
    if hardware {
        assert!(
            auto.starts_with("auto: gpu"),
            "a hardware adapter is listed:\n{text}"
        );
    } else {
        assert!(
            auto.starts_with("auto: cpu") && auto.contains("only software adapters"),
            "only software adapters are listed:\n{text}"
        );
    }
}

#[test]
fn devices_without_a_vulkan_driver_lists_none_and_auto_picks_cpu() {
    let (ok, text) = run(true);
    assert!(ok, "driveby devices failed:\n{text}");
    assert!(
        text.contains(": 0\n") && text.contains("none found"),
        "{text}"
    );
    assert!(
        text.contains("mesa-vulkan-drivers"),
        "no install hint:\n{text}"
    );
    assert!(
        text.lines()
            .any(|l| l.starts_with("auto: cpu") && l.contains("no GPU adapter")),
        "auto must say it runs the CPU because there is no adapter:\n{text}"
    );
}

/// `driveby run --backend gpu` with the Vulkan drivers hidden: the backend's own error (the
/// clean passes simulated while it opens are stopped, and their stop is not what is
/// reported), a non-zero exit and no results folder.
#[test]
fn run_without_a_gpu_fails_with_the_backend_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let study = concat!(env!("CARGO_MANIFEST_DIR"), "/studies/bowe2015.toml");
    let o = driveby()
        .args(["run", study, "--backend", "gpu", "--quiet", "--out"])
        .arg(&out)
        .env_remove("WGPU_BACKEND")
        .env("VK_ICD_FILENAMES", "/nonexistent")
        .env("VK_DRIVER_FILES", "/nonexistent")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("selecting the CWT backend"), "{err}");
    assert!(err.contains("no GPU adapter"), "{err}");
    assert!(!err.contains("stopped"), "{err}");
    assert!(!out.exists(), "a results folder was left");
}
