//! Orchestration: a study file (TOML) → a validated [`Study`] → the grid of scenarios → the
//! Monte Carlo loop. Also the model-file schema shared by `--model FILE` and a study's model
//! sections. The only module that touches toml/serde.
pub mod diag;
pub mod grid;
pub mod model_spec;
pub mod spec;
pub mod types;
pub mod validate;

pub use diag::{Diagnostics, Problem, StudyErrors};
pub use grid::Scenario;
pub use types::{DamageLocation, Method, Outputs, Study};
pub use validate::{from_toml_str, load};
