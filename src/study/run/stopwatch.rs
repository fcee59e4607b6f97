//! Wall-clock time per phase of a run ([`Timings`]), kept apart from the numerics: a phase's
//! work runs inside [`Stopwatch::time`], which adds its duration to that phase. Timings are
//! reported (manifest, progress lines), never part of the data. Where the statistics run
//! beside a GPU's call (`monte_carlo`, "Beside the device") the time both spent at once is
//! counted once, to the call's phase, so the phases still add up to the wall time.

use std::sync::Mutex;
use std::time::Instant;

use crate::study::results::Timings;

/// The phases a run's time is split into (the `timings_s` of the manifest).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    /// The clean passes (Newmark).
    Simulation,
    /// Drawing unit noise and forming the signals to transform.
    Noise,
    /// Wavelet transforms (clean difference maps, noise maps, null maps, example maps).
    Cwt,
    /// Indicators, thresholds, POD, localisation, summaries.
    Statistics,
}

/// Seconds spent per [`Phase`] so far.
#[derive(Debug, Default)]
pub(super) struct Stopwatch {
    seconds: Mutex<[f64; 4]>,
}

impl Stopwatch {
    /// Runs `work` and adds its wall-clock duration to `phase`.
    pub(super) fn time<T>(&self, phase: Phase, work: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let out = work();
        self.add(phase, start.elapsed().as_secs_f64());
        out
    }

    /// Adds `seconds` to `phase` (work timed elsewhere: the clean passes simulated ahead).
    pub(super) fn add(&self, phase: Phase, seconds: f64) {
        self.seconds.lock().unwrap_or_else(|p| p.into_inner())[phase as usize] += seconds;
    }

    /// Seconds spent in `phase` so far.
    pub(super) fn seconds(&self, phase: Phase) -> f64 {
        self.seconds.lock().unwrap_or_else(|p| p.into_inner())[phase as usize]
    }

    /// Seconds spent in every phase so far.
    #[cfg(test)]
    fn total(&self) -> f64 {
        self.seconds
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .sum()
    }

    /// Adds the phases of a sub-run's `timings` (a configuration run by the plain engine).
    pub(super) fn absorb(&self, timings: &Timings) {
        for (phase, secs) in [
            (Phase::Simulation, timings.simulation_s),
            (Phase::Noise, timings.noise_s),
            (Phase::Cwt, timings.cwt_s),
            (Phase::Statistics, timings.statistics_s),
        ] {
            self.add(phase, secs);
        }
    }

    /// The phases as [`Timings`] (`output_s` is filled in by whoever writes the files).
    pub(super) fn timings(&self) -> Timings {
        Timings {
            simulation_s: self.seconds(Phase::Simulation),
            noise_s: self.seconds(Phase::Noise),
            cwt_s: self.seconds(Phase::Cwt),
            statistics_s: self.seconds(Phase::Statistics),
            output_s: 0.0,
            device_kernels_s: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_adds_to_its_phase_only() {
        let clock = Stopwatch::default();
        let v = clock.time(Phase::Cwt, || {
            std::thread::sleep(std::time::Duration::from_millis(5));
            7
        });
        assert_eq!(v, 7);
        assert!(clock.seconds(Phase::Cwt) >= 0.005);
        assert_eq!(clock.seconds(Phase::Noise), 0.0);
        clock.time(Phase::Cwt, || ());
        let t = clock.timings();
        assert_eq!(t.cwt_s, clock.seconds(Phase::Cwt));
        assert_eq!(clock.total(), t.cwt_s);
    }
}
