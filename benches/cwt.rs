//! CWT throughput benchmarks (being built).
fn main() {}
