//! `driveby devices`: the GPU adapters wgpu finds (Vulkan, Metal, DX12; GL is never used),
//! the limits that bound a CWT batch, and which backend `--backend auto` picks and why.
//!
//! Exit code 0 whenever the listing could be made, also when no adapter is found (that is an
//! answer, not a failure: `auto` then runs on the CPU).

use std::process::ExitCode;

use driveby::backend::{BackendChoice, select_backend};

pub fn run() -> anyhow::Result<ExitCode> {
    print!("{}", adapters_section());
    // The same call `--backend auto` makes, so this line cannot disagree with a run.
    let auto = select_backend(BackendChoice::Auto)?;
    println!("auto: {} — {}", auto.backend.name(), auto.reason);
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "gpu")]
fn adapters_section() -> String {
    use std::fmt::Write;
    let adapters = driveby::gpu::list_adapters();
    let mut s = format!(
        "GPU adapters ({}): {}\n",
        driveby::gpu::BACKENDS_TRIED,
        adapters.len()
    );
    if adapters.is_empty() {
        s.push_str(
            "  none found (for a software Vulkan adapter install Mesa's lavapipe: \
             apt-get install mesa-vulkan-drivers libvulkan1)\n",
        );
    }
    for (i, a) in adapters.iter().enumerate() {
        let l = &a.limits;
        let _ = writeln!(s, "  {}. {}", i + 1, a.name);
        let _ = writeln!(
            s,
            "     backend {}, device type {}{}, driver {} {}",
            a.backend,
            a.device_type,
            if a.software { " (software)" } else { "" },
            a.driver,
            a.driver_info
        );
        let rows: [(&str, u64); 5] = [
            (
                "max_storage_buffer_binding_size",
                l.max_storage_buffer_binding_size,
            ),
            ("max_buffer_size", l.max_buffer_size),
            (
                "max_compute_workgroups_per_dimension",
                l.max_compute_workgroups_per_dimension.into(),
            ),
            (
                "max_compute_invocations_per_workgroup",
                l.max_compute_invocations_per_workgroup.into(),
            ),
            (
                "max_compute_workgroup_storage_size",
                l.max_compute_workgroup_storage_size.into(),
            ),
        ];
        for (name, v) in rows {
            let _ = writeln!(s, "     {name:<38} {v}{}", mib(name, v));
        }
        let yes = |b: bool| if b { "yes" } else { "no" };
        let _ = writeln!(
            s,
            "     timestamp queries {} (in-kernel time), subgroups {} (reductions)",
            yes(a.timestamp_query),
            yes(a.subgroups)
        );
    }
    s
}

/// ` (N MiB)` for byte-valued limits of at least 1 MiB, ` (N KiB)` for smaller byte sizes.
#[cfg(feature = "gpu")]
fn mib(name: &str, v: u64) -> String {
    if !name.ends_with("size") {
        String::new()
    } else if v >= 1 << 20 {
        format!(" bytes ({} MiB)", v >> 20)
    } else {
        format!(" bytes ({} KiB)", v >> 10)
    }
}

#[cfg(not(feature = "gpu"))]
fn adapters_section() -> String {
    "GPU adapters (built without the gpu feature): 0\n  none found (rebuild with the `gpu` \
     feature)\n"
        .to_string()
}
