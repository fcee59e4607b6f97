//! Every WGSL shader of the crate, included from `shaders/` (one file per kernel family,
//! named like its host module: `shaders/cwt_mexican_hat.wgsl` ↔ `src/gpu/cwt.rs`).
//!
//! The tests validate each with naga (no GPU needed) and check the shader's interface
//! against the Rust side: `(group, binding)` of every resource, the size of the uniform
//! `Params`, and the constants the host relies on.

/// A WGSL source and its file name.
#[derive(Debug, Clone, Copy)]
pub struct Shader {
    pub name: &'static str,
    pub source: &'static str,
}

/// The Mexican-hat CWT: `transform`, `combine_partial`, `peaks_final`; their workgroup
/// reduction (`reduce_workgroup`, `Ids`) comes from [`REDUCE_SHARED`] or
/// [`REDUCE_SUBGROUPS`] ([`cwt_module`]).
pub const CWT_MEXICAN_HAT: Shader = Shader {
    name: "cwt_mexican_hat.wgsl",
    source: include_str!("../../shaders/cwt_mexican_hat.wgsl"),
};

/// The workgroup reduction in workgroup memory (every adapter).
pub const REDUCE_SHARED: Shader = Shader {
    name: "reduce_shared.wgsl",
    source: include_str!("../../shaders/reduce_shared.wgsl"),
};

/// The workgroup reduction with subgroup operations (adapters with `Features::SUBGROUP`).
pub const REDUCE_SUBGROUPS: Shader = Shader {
    name: "reduce_subgroups.wgsl",
    source: include_str!("../../shaders/reduce_subgroups.wgsl"),
};

/// The CWT by FFT: `fft_maps` (the maps of the fused reduction for long filters); the
/// host sets its size with [`fft_module`].
pub const CWT_FFT: Shader = Shader {
    name: "cwt_fft.wgsl",
    source: include_str!("../../shaders/cwt_fft.wgsl"),
};

/// The FFT sizes [`fft_module`] builds: 2^6 … 2^14 (the largest that a workgroup memory of
/// 128 KiB would hold; an adapter's limit decides which it can run).
pub const FFT_LOG2_SIZES: std::ops::RangeInclusive<u32> = 6..=14;

/// A shader module as compiled: its files joined.
#[derive(Debug, Clone)]
pub struct Module {
    /// The files it is made of, `+`-joined (for labels and messages).
    pub name: String,
    pub source: String,
    /// Whether it uses subgroup operations (needs `Features::SUBGROUP`).
    pub subgroups: bool,
}

/// The CWT module: [`CWT_MEXICAN_HAT`] with [`REDUCE_SUBGROUPS`] or [`REDUCE_SHARED`]
/// appended. (No `enable subgroups;` directive: naga 30 refuses it as "not yet supported"
/// and takes the subgroup built-ins under its `SUBGROUP` capability instead, which wgpu
/// grants with `Features::SUBGROUP`.)
pub fn cwt_module(subgroups: bool) -> Module {
    let reduce = if subgroups {
        REDUCE_SUBGROUPS
    } else {
        REDUCE_SHARED
    };
    Module {
        name: format!("{}+{}", CWT_MEXICAN_HAT.name, reduce.name),
        source: format!("{}\n{}", CWT_MEXICAN_HAT.source, reduce.source),
        subgroups,
    }
}

/// The FFT module for P = 2^`log2_size` ([`FFT_LOG2_SIZES`]): [`CWT_FFT`] with its
/// `LOG2_SIZE` constant set (a workgroup array's size must be known when the module is
/// compiled).
///
/// # Panics
/// If `log2_size` is outside [`FFT_LOG2_SIZES`].
pub fn fft_module(log2_size: u32) -> Module {
    assert!(
        FFT_LOG2_SIZES.contains(&log2_size),
        "FFT size 2^{log2_size}"
    );
    const LINE: &str = "const LOG2_SIZE: u32 = 11u;";
    debug_assert_eq!(CWT_FFT.source.matches(LINE).count(), 1);
    Module {
        name: format!("{} (P = 2^{log2_size})", CWT_FFT.name),
        source: CWT_FFT
            .source
            .replace(LINE, &format!("const LOG2_SIZE: u32 = {log2_size}u;")),
        subgroups: false,
    }
}

/// Every module the crate compiles, for the validation tests.
pub fn all_modules() -> Vec<Module> {
    let mut all = vec![cwt_module(false), cwt_module(true)];
    all.extend(FFT_LOG2_SIZES.map(fft_module));
    all
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::cwt::{
        BINDINGS, GROUP, MAX_COMBINE_SIGNALS, OUTPUTS_PER_THREAD, Params, TAP_CHUNK,
    };
    use wgpu::naga;

    fn parse(m: &Module) -> naga::Module {
        naga::front::wgsl::parse_str(&m.source)
            .unwrap_or_else(|e| panic!("{}: {}", m.name, e.emit_to_string(&m.source)))
    }

    /// Both CWT modules validate: the shared-memory one with no capabilities, the subgroup
    /// one with exactly the subgroup capability and operations `Features::SUBGROUP` gives
    /// (and not without them).
    #[test]
    fn every_shader_validates_with_naga() {
        for m in all_modules() {
            let module = parse(&m);
            let caps = if m.subgroups {
                naga::valid::Capabilities::SUBGROUP
            } else {
                naga::valid::Capabilities::empty()
            };
            let validate = |caps| {
                let mut v = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps);
                if m.subgroups {
                    v.subgroup_stages(naga::valid::ShaderStages::COMPUTE)
                        .subgroup_operations(naga::valid::SubgroupOperationSet::all());
                }
                v.validate(&module)
                    .map(|_| ())
                    .map_err(|e| e.emit_to_string(&m.source))
            };
            validate(caps).unwrap_or_else(|e| panic!("{}: {e}", m.name));
            if m.subgroups {
                assert!(
                    validate(naga::valid::Capabilities::empty()).is_err(),
                    "{}: validates without the subgroup capability",
                    m.name
                );
            }
        }
    }

    /// Checks every bound resource of `module` against `bindings` (group [`GROUP`]);
    /// returns their names.
    fn check_bindings(module: &naga::Module, bindings: &[(&str, u32)]) -> Vec<String> {
        let mut seen = Vec::new();
        for (_, var) in module.global_variables.iter() {
            let (Some(name), Some(rb)) = (&var.name, &var.binding) else {
                continue;
            };
            let expected = bindings.iter().find(|(n, _)| n == name);
            assert_eq!(
                expected.map(|&(_, b)| (GROUP, b)),
                Some((rb.group, rb.binding)),
                "{name}: (group, binding) in the WGSL vs the Rust side"
            );
            seen.push(name.clone());
        }
        seen
    }

    #[test]
    fn cwt_bindings_match_the_rust_constants() {
        let module = parse(&cwt_module(false));
        let seen = check_bindings(&module, BINDINGS);
        for (name, _) in BINDINGS {
            assert!(
                seen.iter().any(|s| s == name),
                "{name} is in BINDINGS but not bound in the WGSL"
            );
        }
    }

    #[test]
    fn cwt_params_size_matches_the_rust_struct() {
        let module = parse(&cwt_module(false));
        let params = module
            .global_variables
            .iter()
            .find(|(_, v)| v.name.as_deref() == Some("params"))
            .expect("a `params` uniform");
        let ty = &module.types[params.1.ty];
        let naga::TypeInner::Struct { span, ref members } = ty.inner else {
            panic!("params is not a struct: {ty:?}");
        };
        assert_eq!(
            span as usize,
            size_of::<Params>(),
            "WGSL Params size vs Rust"
        );
        assert_eq!(members.len() * 4, size_of::<Params>(), "all fields are u32");
    }

    #[test]
    fn cwt_constants_match_the_rust_constants() {
        let module = parse(&cwt_module(false));
        for (name, expected) in [
            ("OUTPUTS_PER_THREAD", OUTPUTS_PER_THREAD),
            ("TAP_CHUNK", TAP_CHUNK),
            ("NO_INDEX", u32::MAX),
            ("MAX_COMBINE_SIGNALS", MAX_COMBINE_SIGNALS),
        ] {
            let (_, c) = module
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some(name))
                .unwrap_or_else(|| panic!("constant {name} not in the WGSL"));
            let naga::Expression::Literal(naga::Literal::U32(v)) =
                module.global_expressions[c.init]
            else {
                panic!("{name} is not a u32 literal");
            };
            assert_eq!(v, expected, "{name}: WGSL vs Rust");
        }
        assert!(
            module
                .overrides
                .iter()
                .any(|(_, o)| o.name.as_deref() == Some("WORKGROUP_SIZE")),
            "the workgroup size is an override constant"
        );
    }

    /// The FFT module at every size: its bindings and `FftParams` match the host's
    /// (`src/gpu/fft.rs`), and its size constant is the one asked for.
    #[test]
    fn fft_interface_matches_the_rust_side_at_every_size() {
        use crate::gpu::fft::{FFT_BINDINGS, FftParams};
        for log2 in FFT_LOG2_SIZES {
            let module = parse(&fft_module(log2));
            let seen = check_bindings(&module, FFT_BINDINGS);
            assert_eq!(seen.len(), FFT_BINDINGS.len(), "2^{log2}: {seen:?}");
            let (_, params) = module
                .global_variables
                .iter()
                .find(|(_, v)| v.name.as_deref() == Some("fft"))
                .expect("the `fft` uniform");
            let naga::TypeInner::Struct { span, .. } = module.types[params.ty].inner else {
                panic!("fft is not a struct");
            };
            assert_eq!(span as usize, size_of::<FftParams>());
            let (_, c) = module
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some("LOG2_SIZE"))
                .expect("LOG2_SIZE");
            let naga::Expression::Literal(naga::Literal::U32(v)) =
                module.global_expressions[c.init]
            else {
                panic!("LOG2_SIZE is not a u32 literal");
            };
            assert_eq!(v, log2);
        }
    }
}
