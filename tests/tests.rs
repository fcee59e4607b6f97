//! The integration tests: one binary, one module per area.

mod cli_simulate;
mod common;
mod physics;
