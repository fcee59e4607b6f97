//! Newmark pass benchmarks (being built).
fn main() {}
