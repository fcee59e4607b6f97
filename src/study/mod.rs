//! Orchestration: a study file (TOML) → a validated [`Study`] → the grid of scenarios → the
//! Monte Carlo engine → [`results::StudyResults`]. Also the model-file schema shared by
//! `--model FILE` and a study's model sections. The only module that touches toml/serde.
//!
//! Where each concept lives:
//!
//! | file | holds |
//! |---|---|
//! | [`spec`] | phase 1: the study file's raw serde schema ([`spec::RawStudy`]), string enums by name ([`spec::Choice`]) |
//! | [`validate`] | phase 2: every rule and default of a study file → [`Study`] ([`from_toml_str`], [`load`]) |
//! | [`model_spec`] | the model-file schema, one declarative table per section (`[vehicle]`, `[track]`, `[bridge]`, `[simulation]`, `[damage]`), and [`model_spec::model_to_toml`] |
//! | [`fields`] | the engine of those tables: reading (unknown keys with hints, types, rules), writing back |
//! | [`damage`] | the one damage-zone rule (model files, study files, `--damage-elements`) and positions → elements |
//! | [`diag`] | problems as `path:line:col: field: rule, got value`, and the one snippet rule |
//! | [`types`] | the validated [`Study`] and its parts |
//! | [`variability`] | robustness studies: `[variability]` and `[analysis]`, pass-to-pass factors, the site's rail profile, configurations |
//! | [`grid`] | the scenario grid ([`Scenario`]) and the study's one-paragraph summary |
//! | [`run`] | the Monte Carlo engine, one file per phase (`run/passes.rs`, `run/monte_carlo.rs`, `run/tabulate.rs`, `run/maps.rs`, `run/chunks.rs`) |
//! | [`results`] | what a run produces, in memory |
pub mod damage;
pub mod diag;
pub mod fields;
pub mod fleet;
pub mod grid;
pub mod limits;
pub mod model_spec;
pub mod results;
pub mod run;
pub mod spec;
pub mod types;
pub mod validate;
pub mod variability;

pub use diag::{Diagnostics, Problem, StudyErrors};
pub use grid::Scenario;
pub use types::{
    BankLevels, DamageLocation, Method, Outputs, PassPoint, PassSweep, ScanBank, Study, Sweep,
};
pub use validate::{from_toml_str, load};
