//! `driveby modes`: natural frequencies of the bridge beam (finite-element, with damage), or
//! with `--coupled` of the track + bridge system with the bridge-dominated modes marked.
//! Prints a table, or `{"frequencies_hz": [...]}` (plus `"bridge_dominated": [...]` with
//! `--coupled`) with `--json`.

use std::process::ExitCode;

use driveby::solver::modes::{beam_frequencies_hz, coupled_modes};

use super::InputError;
use super::simulate::{load_model, resolve_damage, solver_error};
use crate::cli::ModesArgs;

pub fn run(args: ModesArgs) -> anyhow::Result<ExitCode> {
    let (model, file_damage) = load_model(args.model.as_deref())?;
    let mut problems = Vec::new();
    if args.count == 0 {
        problems.push("--count: must be at least 1, got 0".to_string());
    }
    let damage = resolve_damage(
        &args.damage,
        file_damage,
        model.bridge.elements,
        &mut problems,
    );
    // Refused before any work when the dense eigenproblem would exhaust memory.
    problems.extend(driveby::study::limits::check_modes(
        &model,
        args.coupled,
        &args.limits.limits(),
    ));
    if !problems.is_empty() {
        return Err(InputError(problems.join("\n")).into());
    }

    if args.coupled {
        let modes = coupled_modes(&model, &damage, args.count).map_err(solver_error)?;
        if args.json {
            let f: Vec<f64> = modes.iter().map(|m| m.frequency_hz).collect();
            let b: Vec<bool> = modes.iter().map(|m| m.bridge_dominated).collect();
            println!(
                "{}",
                serde_json::json!({ "frequencies_hz": f, "bridge_dominated": b })
            );
        } else {
            println!("coupled track + bridge modes (* = bridge-dominated)");
            println!(
                "{:>4}  {:>14}  {:>15}",
                "mode", "frequency_hz", "bridge_fraction"
            );
            for (i, m) in modes.iter().enumerate() {
                let mark = if m.bridge_dominated { " *" } else { "" };
                println!(
                    "{:>4}  {:>14.6}  {:>15.4}{mark}",
                    i + 1,
                    m.frequency_hz,
                    m.bridge_fraction
                );
            }
        }
    } else {
        let f = beam_frequencies_hz(&model, &damage, args.count).map_err(solver_error)?;
        if args.json {
            println!("{}", serde_json::json!({ "frequencies_hz": f }));
        } else {
            println!(
                "bridge beam modes ({} elements, span {:.4} m)",
                model.bridge.elements,
                model.span_m()
            );
            println!("{:>4}  {:>14}", "mode", "frequency_hz");
            for (i, fi) in f.iter().enumerate() {
                println!("{:>4}  {:>14.6}", i + 1, fi);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
