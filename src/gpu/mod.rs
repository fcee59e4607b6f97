//! The GPU backend of the CWT: the only module that imports wgpu.
