//! Excitations that react to the simulated responses (issue 15): a multisine realisation
//! that stops once its transient has died out and its steady periods are recorded, and
//! the adaptive stepped sine that settles each step until the sensors' harmonic amplitudes
//! stop changing. Both are [`BlockDriver`]s: the run loop asks them for the inputs of each
//! step and hands them every sample.
use crate::{Block, BlockRun, Result};
use carvib_analysis::{AdaptiveStep, Method};
use carvib_model::{AdaptiveSettle, MultisineSpec};
use carvib_signal::multisine as ms;
use carvib_signal::{Complex64, SineStep};
use std::f64::consts::PI;

/// A multisine run: M realisations, each a block from rest of at most `periods_max`
/// periods, each period `n_steps` simulation steps.
pub(crate) struct MultisinePlan {
    pub spec: MultisineSpec,
    pub dt: f64,
    pub n_steps: usize,
    /// Simulation steps per recorded sample.
    pub decim: usize,
    pub periods_max: usize,
    /// One period per realisation at the step rate (level applied).
    pub signals: Vec<Vec<f64>>,
    pub crest: Vec<f64>,
}

impl MultisinePlan {
    pub fn new(
        spec: &MultisineSpec,
        dt: f64,
        sample_rate: f64,
        seed: u64,
        level: f64,
    ) -> Result<MultisinePlan> {
        let fs = 1.0 / dt;
        let n_steps = ms::period_samples(fs, spec.resolution_hz)?;
        let n_rec = ms::period_samples(sample_rate, spec.resolution_hz)?;
        let decim = (fs / sample_rate).round() as usize;
        if n_rec * decim != n_steps {
            return Err(crate::Error::RigSetting {
                key: "simulation.sample_rate",
                message: format!(
                    "multisine period: {n_steps} steps is not {n_rec} samples × {decim}"
                ),
            });
        }
        let o = options(spec, seed);
        let mut signals = Vec::new();
        let mut crest = Vec::new();
        for m in 0..spec.realisations {
            let mut x = ms::multisine_period_shaped(&o, fs, m, &spec.amplitude)?;
            x.iter_mut().for_each(|v| *v *= level);
            crest.push(ms::crest_factor(&x));
            signals.push(x);
        }
        Ok(MultisinePlan {
            spec: spec.clone(),
            dt,
            n_steps,
            decim,
            periods_max: spec.max_transient_periods + spec.periods.max(2),
            signals,
            crest,
        })
    }

    pub fn blocks(&self) -> Vec<Block> {
        let len = self.periods_max * self.n_steps;
        (0..self.spec.realisations)
            .map(|m| Block {
                warm_start: m * len,
                record_start: m * len,
                end: (m + 1) * len,
            })
            .collect()
    }

    pub fn duration_s(&self) -> f64 {
        (self.spec.realisations * self.periods_max * self.n_steps) as f64 * self.dt
    }

    /// The analysis of realisations `records` (`[start, end)` [s]).
    pub fn method(&self, records: Vec<[f64; 2]>) -> Method {
        Method::Multisine {
            period_s: self.n_steps as f64 * self.dt,
            band_hz: self.spec.band,
            periods: self.spec.periods,
            transient_tolerance: self.spec.transient_tolerance,
            records,
            crest_factors: self.crest.clone(),
        }
    }

    pub fn planned_method(&self) -> Method {
        self.method(
            self.blocks()
                .iter()
                .map(|b| [b.record_start as f64 * self.dt, b.end as f64 * self.dt])
                .collect(),
        )
    }

    pub fn method_after(&self, runs: &[BlockRun]) -> Method {
        self.method(
            runs.iter()
                .map(|r| {
                    [
                        (r.first_recorded as i64 + r.shift) as f64 * self.dt,
                        (r.end as i64 + r.shift) as f64 * self.dt,
                    ]
                })
                .collect(),
        )
    }

    /// The signal value of realisation `m` at step `k` of its block starting at `k0`.
    pub fn value(&self, m: usize, k0: usize, k: usize) -> f64 {
        self.signals[m][(k - k0) % self.n_steps]
    }

    pub fn watch(&self, sensors: usize) -> SteadyWatch {
        SteadyWatch {
            n: self.n_steps / self.decim,
            tol: self.spec.transient_tolerance,
            periods: self.spec.periods,
            periods_max: self.periods_max,
            prev: vec![Vec::new(); sensors],
            cur: vec![Vec::new(); sensors],
            done: 0,
            first_steady: None,
        }
    }
}

pub(crate) fn options(spec: &MultisineSpec, seed: u64) -> ms::MultisineOptions {
    ms::MultisineOptions {
        f_lo_hz: spec.band[0],
        f_hi_hz: spec.band[1],
        resolution_hz: spec.resolution_hz,
        rms: spec.rms,
        phases: spec.phases,
        realisations: spec.realisations,
        periods: spec.periods,
        seed,
    }
}

/// Watches the responses of a multisine realisation period by period: the first steady
/// period is the first p whose difference to p + 1 is below the tolerance at every sensor
/// (`first_steady_period` on the two periods, so the analysis, which runs the same test
/// over the whole record, finds the same p); the block ends when `periods` periods from
/// it on are recorded.
pub(crate) struct SteadyWatch {
    n: usize,
    tol: f64,
    periods: usize,
    periods_max: usize,
    prev: Vec<Vec<f64>>,
    cur: Vec<Vec<f64>>,
    done: usize,
    first_steady: Option<usize>,
}

impl SteadyWatch {
    /// One sample of every sensor; false when the realisation has what it needs.
    pub fn push(&mut self, sensors: &[f64]) -> bool {
        for (c, &y) in self.cur.iter_mut().zip(sensors) {
            c.push(y);
        }
        if self.cur[0].len() < self.n {
            return true;
        }
        if self.done >= 1 && self.first_steady.is_none() {
            let two: Vec<Vec<f64>> = self
                .prev
                .iter()
                .zip(&self.cur)
                .map(|(a, b)| a.iter().chain(b).copied().collect())
                .collect();
            let refs: Vec<&[f64]> = two.iter().map(|v| v.as_slice()).collect();
            if ms::first_steady_period(&refs, self.n, self.tol) == Some(0) {
                self.first_steady = Some(self.done - 1);
            }
        }
        self.done += 1;
        std::mem::swap(&mut self.prev, &mut self.cur);
        self.cur.iter_mut().for_each(|c| c.clear());
        match self.first_steady {
            Some(p) => self.done < (p + self.periods).max(p + 2),
            None => self.done < self.periods_max,
        }
    }

    pub fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "periods_simulated": self.done,
            "first_steady_period": self.first_steady,
        })
    }
}

/// The adaptive stepped sine of one block: the steps `first..end` of the fixed schedule's
/// frequencies, phase-continuous; steps before `record_from` are a warm-up (not recorded).
pub(crate) struct AdaptiveSine {
    pub freqs: Vec<f64>,
    /// Measure cycles per step (the fixed schedule's rule).
    pub cycles: Vec<u32>,
    pub settle: AdaptiveSettle,
    pub dt: f64,
    pub step: usize,
    pub end_step: usize,
    pub record_from: usize,
    pub current: SineStep,
    /// Settling blocks: index of the block being accumulated and its fit sums per sensor.
    block: usize,
    sums: Vec<Sums>,
    prev: Option<Vec<Complex64>>,
    last_change: f64,
    converged: bool,
    pub done: Vec<(SineStep, AdaptiveStep)>,
    finished: bool,
}

#[derive(Clone, Copy, Default)]
struct Sums {
    m: [[f64; 3]; 3],
    r: [f64; 3],
}

impl Sums {
    fn add(&mut self, w: f64, t: f64, y: f64) {
        let (s, c) = (w * t).sin_cos();
        let b = [c, s, 1.0];
        for p in 0..3 {
            self.r[p] += b[p] * y;
            for q in 0..3 {
                self.m[p][q] += b[p] * b[q];
            }
        }
    }
    fn amplitude(&self) -> Complex64 {
        let mm = nalgebra::Matrix3::from_fn(|p, q| self.m[p][q]);
        match mm
            .lu()
            .solve(&nalgebra::Vector3::new(self.r[0], self.r[1], self.r[2]))
        {
            Some(x) => Complex64::new(x[0], -x[1]),
            None => Complex64::new(0.0, 0.0),
        }
    }
}

impl AdaptiveSine {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        freqs: Vec<f64>,
        cycles: Vec<u32>,
        settle: AdaptiveSettle,
        dt: f64,
        first: usize,
        end_step: usize,
        record_from: usize,
        start_s: f64,
        phase_rad: f64,
        sensors: usize,
    ) -> AdaptiveSine {
        let current = SineStep {
            index: first,
            frequency_hz: freqs[first],
            start_s,
            measure_start_s: f64::INFINITY,
            measure_end_s: f64::INFINITY,
            measure_cycles: cycles[first],
            phase_rad,
        };
        AdaptiveSine {
            freqs,
            cycles,
            settle,
            dt,
            step: first,
            end_step,
            record_from,
            current,
            block: 0,
            sums: vec![Sums::default(); sensors],
            prev: None,
            last_change: f64::INFINITY,
            converged: false,
            done: Vec::new(),
            finished: false,
        }
    }

    /// The step's sine at step `k` (held over [k·dt, (k+1)·dt), mid-step value), after
    /// moving on to the next step when this one's measurement is over.
    pub fn phase(&mut self, k: usize) -> (f64, f64) {
        let t = k as f64 * self.dt;
        if t >= self.current.measure_end_s - 1e-12 && self.step + 1 < self.end_step {
            let c = self.current;
            let phase = (c.phase_rad + 2.0 * PI * c.frequency_hz * (c.measure_end_s - c.start_s))
                % (2.0 * PI);
            self.step += 1;
            self.current = SineStep {
                index: self.step,
                frequency_hz: self.freqs[self.step],
                start_s: c.measure_end_s,
                measure_start_s: f64::INFINITY,
                measure_end_s: f64::INFINITY,
                measure_cycles: self.cycles[self.step],
                phase_rad: phase,
            };
            self.block = 0;
            self.prev = None;
            self.sums.iter_mut().for_each(|s| *s = Sums::default());
            self.last_change = f64::INFINITY;
            self.converged = false;
        }
        (
            self.current.phase_at(t + 0.5 * self.dt),
            self.current.frequency_hz,
        )
    }

    pub fn recording(&self) -> bool {
        self.step >= self.record_from
    }

    /// A sample at the end of step `k`; false when the block's last step is measured.
    pub fn observe(&mut self, k: usize, sensors: &[f64]) -> bool {
        if self.finished {
            return false;
        }
        // The sample's time, as the analysis places the schedule's windows.
        let t = (k + 1) as f64 * self.dt;
        let c = self.current;
        let f = c.frequency_hz;
        if c.measure_start_s.is_finite() {
            if t >= c.measure_end_s - 1e-9 {
                // This sample is past the measure window: the step is done.
                return self.step_done(t);
            }
            return true;
        }
        // Block length: `block_periods`, or (0) half the step's measure window.
        let b_periods = match self.settle.block_periods {
            0 => c.measure_cycles.div_ceil(2),
            b => b,
        };
        let b_len = b_periods as f64 / f;
        let t_b = c.start_s + self.settle.min_settle_s;
        if t < t_b - 1e-9 {
            return true;
        }
        let w = 2.0 * PI * f;
        let end_of_block = t_b + (self.block + 1) as f64 * b_len;
        if t >= end_of_block - 1e-9 {
            // Block complete: compare with the previous one.
            let amps: Vec<Complex64> = self.sums.iter().map(|s| s.amplitude()).collect();
            let top = amps.iter().map(|a| a.norm()).fold(0.0, f64::max);
            if let Some(prev) = &self.prev {
                // Largest change of a sensor's harmonic amplitude, relative to the largest
                // amplitude (a sensor near a node line or an antiresonance has a tiny
                // amplitude whose relative change is noise).
                self.last_change = if top > 0.0 {
                    amps.iter()
                        .zip(prev)
                        .map(|(a, p)| (a - p).norm() / top)
                        .fold(0.0, f64::max)
                } else {
                    0.0
                };
            }
            self.block += 1;
            self.converged = self.last_change < self.settle.tolerance;
            let settled_for = end_of_block - c.start_s;
            if self.converged || settled_for >= self.settle.max_settle_s - 1e-9 {
                let cur = &mut self.current;
                if self.settle.measure_after || self.block < 2 {
                    // Measure the schedule's whole periods from here.
                    cur.measure_start_s = end_of_block;
                    cur.measure_end_s = end_of_block + cur.measure_cycles as f64 / f;
                    return true;
                }
                // The two blocks that agree are the measurement (whole periods).
                cur.measure_start_s = end_of_block - 2.0 * b_len;
                cur.measure_end_s = end_of_block;
                cur.measure_cycles = 2 * b_periods;
                return self.step_done(t);
            }
            self.prev = Some(amps);
            self.sums.iter_mut().for_each(|s| *s = Sums::default());
        }
        for (s, &y) in self.sums.iter_mut().zip(sensors) {
            s.add(w, t, y);
        }
        true
    }

    /// The current step's measurement is complete (at sample time `t`): record it and go
    /// on to the next step (false after the block's last step).
    fn step_done(&mut self, _t: f64) -> bool {
        let c = self.current;
        self.done.push((
            c,
            AdaptiveStep {
                settle_s: c.measure_start_s - c.start_s,
                measure_s: c.measure_end_s - c.measure_start_s,
                blocks: self.block,
                converged: self.converged,
                change: self.last_change,
            },
        ));
        if self.step + 1 >= self.end_step {
            self.finished = true;
            return false;
        }
        // The next step is current from the next simulation step on.
        self.phase(((c.measure_end_s / self.dt) - 1e-9).ceil() as usize);
        true
    }

    pub fn report(&self) -> serde_json::Value {
        serde_json::to_value(&self.done).unwrap_or_default()
    }
}
