//! The train–track–bridge model: *what* the structure is (no time stepping here).
//!
//! - [`params`]: every parameter with the paper's defaults.
pub mod params;

pub use params::{
    BridgeParams, Damage, DamageZone, ModelParams, SimulationParams, TrackParams, VehicleParams,
};
