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

/// The Mexican-hat CWT: `transform`, `combine_partial`, `peaks_final`.
pub const CWT_MEXICAN_HAT: Shader = Shader {
    name: "cwt_mexican_hat.wgsl",
    source: include_str!("../../shaders/cwt_mexican_hat.wgsl"),
};

/// Every shader, for the validation tests.
pub const ALL: &[Shader] = &[CWT_MEXICAN_HAT];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::cwt::{
        BINDINGS, GROUP, MAX_COMBINE_SIGNALS, OUTPUTS_PER_THREAD, Params, TAP_CHUNK,
    };
    use wgpu::naga;

    fn parse(shader: &Shader) -> naga::Module {
        naga::front::wgsl::parse_str(shader.source)
            .unwrap_or_else(|e| panic!("{}: {}", shader.name, e.emit_to_string(shader.source)))
    }

    #[test]
    fn every_shader_validates_with_naga() {
        for shader in ALL {
            let module = parse(shader);
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", shader.name, e.emit_to_string(shader.source)));
        }
    }

    #[test]
    fn cwt_bindings_match_the_rust_constants() {
        let module = parse(&CWT_MEXICAN_HAT);
        let mut seen = Vec::new();
        for (_, var) in module.global_variables.iter() {
            let (Some(name), Some(rb)) = (&var.name, &var.binding) else {
                continue;
            };
            let expected = BINDINGS.iter().find(|(n, _)| n == name);
            assert_eq!(
                expected.map(|&(_, b)| (GROUP, b)),
                Some((rb.group, rb.binding)),
                "{name}: (group, binding) in the WGSL vs src/gpu/cwt.rs BINDINGS"
            );
            seen.push(name.clone());
        }
        for (name, _) in BINDINGS {
            assert!(
                seen.iter().any(|s| s == name),
                "{name} is in BINDINGS but not bound in the WGSL"
            );
        }
    }

    #[test]
    fn cwt_params_size_matches_the_rust_struct() {
        let module = parse(&CWT_MEXICAN_HAT);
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
        let module = parse(&CWT_MEXICAN_HAT);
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
}
