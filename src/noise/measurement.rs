//! Measurement noise: y_noisy = y + ε·r(y)·n, n ~ N(0, 1) i.i.d. (DESIGN.md §4).

/// What "ε % noise" is relative to. Detectability depends strongly on it, so every output
/// names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseReference {
    /// ε·σ(y)·n with σ the standard deviation of the clean recorded signal **(choice)**.
    #[default]
    Std,
    /// ε·rms(y)·n.
    Rms,
    /// ε·max|y|·n.
    Peak,
    /// ε·|y(t)|·n(t), pointwise multiplicative (needs the direct path: no single scale).
    Pointwise,
}

impl NoiseReference {
    /// The name used in study files and outputs.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Std => "std",
            Self::Rms => "rms",
            Self::Peak => "peak",
            Self::Pointwise => "pointwise",
        }
    }
}
