//! The common position grid every pass is resampled onto.
//!
//! Grid sample j sits at x_j = x0 + (j − j0)·Δx, anchored on the bridge start x0 so that a
//! grid of step Δx = v·Δt coincides with the samples of a simulated pass at speed v and time
//! step Δt (the study engine's samples: [`DEFAULT_STEP_M`] is the paper's). It reaches a
//! margin m beyond each end of the bridge (j0 = ⌈m/Δx⌉ samples before x0, and after x1 as
//! many as reach x1 + m), so that the wavelet transform at the bridge ends sees recorded signal rather than
//! the zeros beyond the cut. The **window** is the samples with x0 ≤ x_j ≤ x1, the front
//! bogie on the bridge, where indicators are taken (as the study engine's window).

use std::ops::Range;

/// The paper's sampling in space: Δt = 1.25 ms at 120 km/h, Δx = (120/3.6 m/s)·1.25 ms =
/// 1/24 m (Bowe et al. 2015, §3). Scales 10–50 on this grid are the paper's 20–4 Hz at
/// 120 km/h, i.e. 0.42–2.08 m of track.
pub const DEFAULT_STEP_M: f64 = 1.0 / 24.0;

/// Relative slack on grid counts, so that a bridge length that is a whole number of steps up
/// to rounding (20 m at Δx = 0.05 m) includes its last sample.
const COUNT_SLACK: f64 = 1e-9;

/// The grid of positions, m, and the window of samples on the bridge.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionGrid {
    /// x0, m.
    pub bridge_start_m: f64,
    /// x1, m.
    pub bridge_end_m: f64,
    /// m beyond each end of the bridge.
    pub margin_m: f64,
    /// Δx, m.
    pub step_m: f64,
    /// Number of grid samples.
    pub len: usize,
    /// The samples with x0 ≤ x ≤ x1.
    pub window: Range<usize>,
}

impl PositionGrid {
    /// The grid over `[bridge_start_m − margin_m, bridge_end_m + margin_m]` at `step_m` (all m).
    ///
    /// # Errors
    /// A non-finite value, a bridge end not after its start, a negative margin, a step that is
    /// not positive or gives more than 10⁷ samples; the message names the argument.
    pub fn try_new(
        bridge_start_m: f64,
        bridge_end_m: f64,
        margin_m: f64,
        step_m: f64,
    ) -> Result<Self, String> {
        for (name, v) in [
            ("--bridge-start-m", bridge_start_m),
            ("--bridge-end-m", bridge_end_m),
            ("--margin-m", margin_m),
            ("--grid-step-m", step_m),
        ] {
            if !v.is_finite() {
                return Err(format!("{name}: must be a finite number, got {v}"));
            }
        }
        if bridge_end_m <= bridge_start_m {
            return Err(format!(
                "--bridge-end-m: must be after --bridge-start-m ({bridge_start_m} m), got \
                 {bridge_end_m}"
            ));
        }
        if margin_m < 0.0 {
            return Err(format!("--margin-m: must be ≥ 0, got {margin_m}"));
        }
        if step_m <= 0.0 {
            return Err(format!("--grid-step-m: must be > 0, got {step_m}"));
        }
        let before = (margin_m / step_m - COUNT_SLACK).ceil().max(0.0);
        let on_bridge = ((bridge_end_m - bridge_start_m) / step_m + COUNT_SLACK).floor() + 1.0;
        // From the last sample on the bridge to at least x1 + margin.
        let last_on_bridge = (on_bridge - 1.0) * step_m;
        let after = ((bridge_end_m - bridge_start_m + margin_m - last_on_bridge) / step_m
            - COUNT_SLACK)
            .ceil()
            .max(0.0);
        let len = before + on_bridge + after;
        if len > 1e7 {
            return Err(format!(
                "--grid-step-m: {step_m} m gives {len} grid samples over the bridge and its \
                 margins (at most 10⁷)"
            ));
        }
        let (before, on_bridge, after) = (before as usize, on_bridge as usize, after as usize);
        Ok(Self {
            bridge_start_m,
            bridge_end_m,
            margin_m,
            step_m,
            len: before + on_bridge + after,
            window: before..before + on_bridge,
        })
    }

    /// The position of grid sample `j`, m.
    pub fn x_m(&self, j: usize) -> f64 {
        self.bridge_start_m + (j as f64 - self.window.start as f64) * self.step_m
    }

    /// The first grid position, m (≤ x0 − margin).
    pub fn start_m(&self) -> f64 {
        self.x_m(0)
    }

    /// The last grid position, m (≥ x1 + margin).
    pub fn end_m(&self) -> f64 {
        self.x_m(self.len - 1)
    }

    /// Every grid position, m.
    pub fn positions_m(&self) -> Vec<f64> {
        (0..self.len).map(|j| self.x_m(j)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_bridge_gives_the_study_window_of_484_samples() {
        // Span 74 × 0.2725 m = 20.165 m at Δx = 1/24 m: x = j/24 for j = 0..=483, as the
        // study engine's window (tests of detect::indicator use S = 41, W = 484).
        let g = PositionGrid::try_new(0.0, 20.165, 11.5, DEFAULT_STEP_M).unwrap();
        assert_eq!(g.window.len(), 484);
        assert_eq!(g.window.start, 276); // 11.5 m = 276/24 m
        assert_eq!(g.x_m(g.window.start), 0.0);
        assert!((g.start_m() + 11.5).abs() < 1e-12, "{}", g.start_m());
        assert!(g.end_m() >= 20.165 + 11.5 - 1e-9);
        assert!(g.x_m(g.window.end - 1) <= 20.165);
        assert!(g.x_m(g.window.end) > 20.165);
    }

    #[test]
    fn whole_steps_include_the_last_sample_and_bad_values_are_named() {
        let g = PositionGrid::try_new(0.0, 20.0, 1.0, 0.05).unwrap();
        assert_eq!((g.window.len(), g.len), (401, 441));
        assert!((g.x_m(g.window.end - 1) - 20.0).abs() < 1e-12);
        let e = PositionGrid::try_new(5.0, 5.0, 1.0, 0.1).unwrap_err();
        assert!(e.starts_with("--bridge-end-m: must be after"), "{e}");
        let e = PositionGrid::try_new(0.0, 5.0, -1.0, 0.1).unwrap_err();
        assert!(e.starts_with("--margin-m"), "{e}");
        let e = PositionGrid::try_new(0.0, 5.0, 1.0, 0.0).unwrap_err();
        assert!(e.starts_with("--grid-step-m"), "{e}");
        let e = PositionGrid::try_new(0.0, f64::NAN, 1.0, 0.1).unwrap_err();
        assert!(e.contains("finite"), "{e}");
    }
}
