//! The shaker: band-limited white-noise force on a body point (modal laboratory).
use crate::driven::{MultisinePlan, SteadyWatch};
use crate::rig::split_blocks;
use crate::view::ViewKind;
use crate::{Block, Error, Result, Rig, RigDeclaration, RigOptions};
use crate::{BlockDriver, BlockRun};
use carvib_analysis::Method;
use carvib_mech::frf::FrfInput;
use carvib_model::{Model, Scenario, Shaker, ShakerExcitation};
use carvib_record::ScalarChannel;
use carvib_signal::NoiseOptions;
use carvib_sim::Inputs;
use std::sync::Mutex;

/// Runs of up to this many steps (131 s at the BiW's 0.5 ms, 262 s at the vehicle's 1 ms)
/// get the whole run's force precomputed, exactly as carvib always made it
/// (`band_limited_noise` over all steps, 8 bytes per step: at most 2 MiB); every shipped
/// scenario is such a run, so its results do not change. Longer runs generate the force
/// chunk by chunk as the simulation goes ([`ChunkedNoise`]), in constant memory.
pub const EXACT_NOISE_MAX_STEPS: usize = 1 << 18;

/// Chunk length of [`ChunkedNoise`] [steps]: 16.4 s at 0.5 ms (lines 0.061 Hz apart).
const NOISE_CHUNK: usize = 1 << 15;

pub struct ShakerRig {
    shaker: Shaker,
    /// Force per step [N] (level applied).
    force: Force,
    duration_s: f64,
    blocks: Vec<Block>,
    /// Records `[start, end)` [s] of the analysis (one per block).
    records: Vec<[f64; 2]>,
    /// Resolution the analysis uses (coarsened for a shortened run).
    resolution_hz: f64,
    /// A multisine run (`shaker.excitation = "multisine"`): the force is then this.
    multisine: Option<MultisinePlan>,
    n_sensors: usize,
}

/// The fewest FRF lines over the analysis band a shortened run may have.
const MIN_BAND_LINES: f64 = 10.0;

/// A derived number to 6 significant digits (0.001 s, not 0.0009999999999998899).
fn approx(x: f64) -> String {
    format!("{}", format!("{x:.5e}").parse::<f64>().unwrap_or(x))
}

impl ShakerRig {
    pub fn new(sc: &Scenario, shaker: &Shaker, opts: &RigOptions) -> Result<ShakerRig> {
        let dt = sc.model.simulation.dt;
        if let ShakerExcitation::Multisine(spec) = &shaker.excitation {
            let plan = MultisinePlan::new(
                spec,
                dt,
                sc.model.simulation.sample_rate,
                sc.seed,
                opts.level,
            )?;
            return Ok(ShakerRig {
                shaker: shaker.clone(),
                force: Force::Whole(Vec::new()),
                duration_s: plan.duration_s(),
                blocks: plan.blocks(),
                records: Vec::new(),
                resolution_hz: spec.resolution_hz,
                multisine: Some(plan),
                n_sensors: sc.model.sensors.len(),
            });
        }
        let a = &sc.analysis;
        let mut resolution_hz = a.resolution_hz;
        // On two cores: two independent records (each from rest, each with its own
        // settling), half of the Welch averages each; the analysis averages the spectra.
        let (duration_s, split) = match opts.duration_s.or(sc.duration_s) {
            Some(d) => {
                if !(d.is_finite() && d > sc.settle_s) {
                    return Err(Error::RigSetting { key: "scenario.duration", message: format!(
                        "duration {d} s: expected more than the {} s settling time (scenario.settle)",
                        sc.settle_s
                    ) });
                }
                if d > carvib_model::MAX_DURATION_S {
                    return Err(Error::RigSetting {
                        key: "scenario.duration",
                        message: format!(
                            "duration {d} s is longer than the limit of {} s per run",
                            carvib_model::MAX_DURATION_S
                        ),
                    });
                }
                // A shorter run than the analysis asks for keeps the averages and
                // coarsens the resolution (reported by the run).
                let n = a.averages as f64;
                let spans = 1.0 + (n - 1.0) * (1.0 - a.overlap);
                let need = spans / (d - sc.settle_s);
                // At least MIN_BAND_LINES lines over the analysis band, or the "FRF" is
                // a couple of numbers (a duration just over the settling time).
                let coarsest = (a.band[1] - a.band[0]) / MIN_BAND_LINES;
                if need > coarsest {
                    let min_d = sc.settle_s + spans / coarsest;
                    return Err(Error::RigSetting { key: "scenario.duration", message: format!(
                        "{} {d} s leaves {} s after the {} s settling: with {} averages the FRF would have {} Hz lines, fewer than {MIN_BAND_LINES} over the {}–{} Hz band; give at least {} s",
                        if opts.duration_s.is_some() { "--duration" } else { "scenario.duration" },
                        approx(d - sc.settle_s),
                        sc.settle_s,
                        a.averages,
                        approx(need),
                        a.band[0],
                        a.band[1],
                        (min_d * 100.0).ceil() / 100.0
                    ) });
                }
                if need > resolution_hz {
                    resolution_hz = need * 1.0001;
                }
                (d, None)
            }
            None if opts.threads > 1 && a.averages >= 2 => {
                let da = carvib_model::shaker_record_s(
                    sc.settle_s,
                    a.overlap,
                    resolution_hz,
                    a.averages.div_ceil(2),
                );
                let db = carvib_model::shaker_record_s(
                    sc.settle_s,
                    a.overlap,
                    resolution_hz,
                    a.averages / 2,
                );
                let k = (da / dt).round() as usize;
                (da + db, Some((k, k)))
            }
            None => (
                carvib_model::shaker_record_s(sc.settle_s, a.overlap, resolution_hz, a.averages),
                None,
            ),
        };
        if duration_s > carvib_model::MAX_DURATION_S {
            return Err(Error::RigSetting { key: "analysis.resolution", message: format!(
                "the analysis needs {duration_s:.0} s of simulation (resolution {} Hz, {} averages), longer than the limit of {} s per run",
                a.resolution_hz,
                a.averages,
                carvib_model::MAX_DURATION_S
            ) });
        }
        let n = (duration_s / dt).round() as usize;
        let noise = NoiseOptions {
            f_lo_hz: shaker.band[0],
            f_hi_hz: shaker.band[1],
            rms: shaker.rms,
            seed: sc.seed,
        };
        let blocks = split_blocks(n, split);
        let force = if n <= EXACT_NOISE_MAX_STEPS {
            let mut force = carvib_signal::band_limited_noise(n.max(2), 1.0 / dt, &noise)?;
            if opts.level != 1.0 {
                force.iter_mut().for_each(|f| *f *= opts.level);
            }
            Force::Whole(force)
        } else {
            Force::Chunked(ChunkedNoise::new(
                noise,
                1.0 / dt,
                opts.level,
                blocks.len(),
            )?)
        };
        let records = match split {
            Some((k, _)) => vec![[0.0, k as f64 * dt], [k as f64 * dt, duration_s]],
            None => vec![[0.0, duration_s]],
        };
        Ok(ShakerRig {
            shaker: shaker.clone(),
            force,
            duration_s,
            blocks,
            records,
            resolution_hz,
            multisine: None,
            n_sensors: sc.model.sensors.len(),
        })
    }

    /// FRF resolution of this run [Hz] (coarser than the scenario's for a shortened run).
    pub fn resolution_hz(&self) -> f64 {
        self.resolution_hz
    }
}

impl ShakerRig {
    fn describe(&self, model: &Model) -> String {
        let s = &self.shaker;
        if let Some(p) = &self.multisine {
            let m = &p.spec;
            return format!(
                "shaker on {} at ({}, {}, {}) m, multisine {:.1} N RMS {}–{} Hz at {} Hz ({} s period), {:?} phases, {} realisations × {} steady periods (transient: period-to-period difference < {}, at most {} periods), crest factor {}",
                model.bodies[s.body].name,
                s.point.x,
                s.point.y,
                s.point.z,
                (p.signals[0].iter().map(|f| f * f).sum::<f64>() / p.signals[0].len() as f64).sqrt(),
                m.band[0],
                m.band[1],
                m.resolution_hz,
                1.0 / m.resolution_hz,
                m.phases,
                m.realisations,
                m.periods,
                m.transient_tolerance,
                m.max_transient_periods,
                p.crest
                    .iter()
                    .map(|c| format!("{c:.2}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        format!(
            "shaker on {} at ({}, {}, {}) m, {:.1} N RMS white noise {}–{} Hz",
            model.bodies[s.body].name,
            s.point.x,
            s.point.y,
            s.point.z,
            match &self.force {
                Force::Whole(f) => (f.iter().map(|f| f * f).sum::<f64>() / f.len() as f64).sqrt(),
                Force::Chunked(c) => c.rms(),
            },
            s.band[0],
            s.band[1]
        )
    }
    fn excitation_channels(&self, model: &Model) -> Vec<ScalarChannel> {
        vec![ScalarChannel {
            topic: "/excitation/shaker_force".into(),
            unit: "N".into(),
            description: format!(
                "shaker force on {} along its axis",
                model.bodies[self.shaker.body].name
            ),
        }]
    }
    fn reference(&self) -> (String, String) {
        ("/excitation/shaker_force".into(), "N".into())
    }
    fn method(&self, sc: &Scenario) -> Method {
        if let Some(p) = &self.multisine {
            return p.planned_method();
        }
        Method::broadband(sc, self.resolution_hz, self.records.clone())
    }
    fn linear_input(&self) -> FrfInput {
        FrfInput::Force {
            body: self.shaker.body,
            point: self.shaker.point,
            axis: self.shaker.axis.into_inner(),
        }
    }
}

impl Rig for ShakerRig {
    fn declaration(&self, sc: &Scenario) -> RigDeclaration {
        RigDeclaration {
            description: self.describe(&sc.model),
            duration_s: self.duration_s,
            channels: self.excitation_channels(&sc.model),
            reference: self.reference(),
            method: self.method(sc),
            view: ViewKind::Shaker,
            linear_input: Ok(self.linear_input()),
            ride_comfort: false,
            posts: Vec::new(),
            travel_speed_mps: 0.0,
        }
    }
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }
    fn initial_inputs(&self, _model: &Model) -> Inputs {
        Inputs::default()
    }
    fn driver(&self, b: usize) -> Option<Box<dyn BlockDriver + '_>> {
        let p = self.multisine.as_ref()?;
        Some(Box::new(ShakerMultisineDriver {
            rig: self,
            plan: p,
            m: b,
            k0: self.blocks[b].warm_start,
            watch: p.watch(self.n_sensors),
        }))
    }
    fn block_note(&self, block: usize) -> String {
        let n = self.blocks.len();
        match (&self.multisine, n) {
            (Some(_), _) => format!("multisine realisation {} of {n}", block + 1),
            (None, 1) => String::new(),
            // Each half is an independent record of the averaged FRF (its own settling).
            (None, _) => format!("record {} of {n} of the averaged FRF", block + 1),
        }
    }
    fn method_after(&self, sc: &Scenario, runs: &[BlockRun]) -> Method {
        match &self.multisine {
            Some(p) => p.method_after(runs),
            None => self.method(sc),
        }
    }
    fn inputs(&self, k: usize, block: &Block, inputs: &mut Inputs, excitation: &mut Vec<f64>) {
        if let Some(p) = &self.multisine {
            let m = self.blocks.iter().position(|b| b == block).unwrap_or(0);
            let f = p.value(m, block.warm_start, k);
            let s = &self.shaker;
            inputs.point_forces = vec![(s.body, s.point, s.axis.into_inner() * f)];
            excitation.push(f);
            return;
        }
        let f = match &self.force {
            Force::Whole(f) => f[k],
            Force::Chunked(c) => {
                let b = self.blocks.iter().position(|b| b == block).unwrap_or(0);
                c.at(b, k)
            }
        };
        let s = &self.shaker;
        inputs.point_forces = vec![(s.body, s.point, s.axis.into_inner() * f)];
        excitation.push(f);
    }
}

struct ShakerMultisineDriver<'a> {
    rig: &'a ShakerRig,
    plan: &'a MultisinePlan,
    m: usize,
    k0: usize,
    watch: SteadyWatch,
}

impl BlockDriver for ShakerMultisineDriver<'_> {
    fn inputs(
        &mut self,
        k: usize,
        _sim: &carvib_sim::Simulation,
        inputs: &mut Inputs,
        excitation: &mut Vec<f64>,
    ) {
        let f = self.plan.value(self.m, self.k0, k);
        let s = &self.rig.shaker;
        inputs.point_forces = vec![(s.body, s.point, s.axis.into_inner() * f)];
        excitation.push(f);
    }
    fn recording(&self, _k: usize) -> bool {
        true
    }
    fn observe(&mut self, _k: usize, sensors: &[f64]) -> bool {
        self.watch.push(sensors)
    }
    fn report(&self) -> serde_json::Value {
        self.watch.report()
    }
}

/// The shaker force of a run.
enum Force {
    /// Every step's force, precomputed (runs of up to [`EXACT_NOISE_MAX_STEPS`] steps).
    Whole(Vec<f64>),
    /// Generated as the blocks run (longer runs).
    Chunked(ChunkedNoise),
}

/// Band-limited white noise of any length in constant memory: chunks of
/// [`NOISE_CHUNK`] = B steps, each exactly `band_limited_noise` (flat complex Gaussian
/// spectrum on the band's DFT lines, zero elsewhere, RMS exactly `rms`), overlapping by
/// half and cross-faded with the window w(i) = sin(π(i + ½)/B). Since
/// w(i)² + w(i + B/2)² = 1 and the chunks are independent, the variance is the same at
/// every step (RMS `rms` in expectation); the spectrum is the chunks' smoothed by the
/// window (flat within 0.3 % between the lines, edges ~1.5 lines = 0.09 Hz wide at 0.5 ms).
///
/// Chunk j (j = 0, 1, ...) covers steps [(j − 1)·B/2, (j + 1)·B/2) and is seeded with the
/// (j + 1)-th output of SplitMix64 started at the scenario's seed, so step k's force does
/// not depend on which block asks for it, nor in which order. Each block keeps the half
/// chunk it is in and the next chunk.
struct ChunkedNoise {
    opts: NoiseOptions,
    fs: f64,
    level: f64,
    window: Vec<f64>,
    /// Per block.
    hops: Vec<Mutex<Hop>>,
}

struct Hop {
    /// Index m of the half chunk held: steps [m·B/2, (m + 1)·B/2).
    m: Option<usize>,
    /// Its force (level applied).
    force: Vec<f64>,
    /// Chunk m + 1 (it starts at step m·B/2).
    next: Vec<f64>,
}

fn splitmix64(seed: u64, j: u64) -> u64 {
    let mut z = seed.wrapping_add((j + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl ChunkedNoise {
    fn new(opts: NoiseOptions, fs: f64, level: f64, blocks: usize) -> Result<ChunkedNoise> {
        let b = NOISE_CHUNK;
        let window = (0..b)
            .map(|i| (std::f64::consts::PI * (i as f64 + 0.5) / b as f64).sin())
            .collect();
        let c = ChunkedNoise {
            opts,
            fs,
            level,
            window,
            hops: (0..blocks)
                .map(|_| {
                    Mutex::new(Hop {
                        m: None,
                        force: Vec::new(),
                        next: Vec::new(),
                    })
                })
                .collect(),
        };
        // The band and length checks of every chunk are those of the first.
        c.chunk(0)?;
        Ok(c)
    }

    fn chunk(&self, j: usize) -> Result<Vec<f64>> {
        let o = NoiseOptions {
            seed: splitmix64(self.opts.seed, j as u64),
            ..self.opts.clone()
        };
        Ok(carvib_signal::band_limited_noise(NOISE_CHUNK, self.fs, &o)?)
    }

    /// Expected RMS [N].
    fn rms(&self) -> f64 {
        self.opts.rms * self.level
    }

    /// The force of step `k` for block `b`.
    fn at(&self, b: usize, k: usize) -> f64 {
        let h = NOISE_CHUNK / 2;
        let m = k / h;
        let mut hop = self.hops[b].lock().unwrap_or_else(|e| e.into_inner());
        if hop.m != Some(m) {
            // Chunks are checked in `new`: generating one cannot fail afterwards.
            let gen = |j| {
                self.chunk(j)
                    .expect("noise chunk (checked when the rig was built)")
            };
            let cur = if hop.m.is_some_and(|p| p + 1 == m) {
                std::mem::take(&mut hop.next)
            } else {
                gen(m)
            };
            let next = gen(m + 1);
            let w = &self.window;
            hop.force = (0..h)
                .map(|r| self.level * (w[h + r] * cur[h + r] + w[r] * next[r]))
                .collect();
            hop.next = next;
            hop.m = Some(m);
        }
        hop.force[k - m * h]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunked_noise_is_band_limited_white_noise_independent_of_blocks() {
        let opts = NoiseOptions {
            f_lo_hz: 0.0,
            f_hi_hz: 100.0,
            rms: 49.0,
            seed: 1,
        };
        let fs = 2000.0;
        let c = ChunkedNoise::new(opts, fs, 1.0, 2).unwrap();
        let n = 40 * NOISE_CHUNK / 2;
        let x: Vec<f64> = (0..n).map(|k| c.at(0, k)).collect();
        // Another block, starting anywhere, sees the same force.
        for k in (n / 3..n / 3 + 3 * NOISE_CHUNK).chain([5, 0, n - 1]) {
            assert_eq!(c.at(1, k), x[k], "step {k}");
        }
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        assert!((rms / 49.0 - 1.0).abs() < 0.01, "rms {rms}");
        let w = carvib_signal::WelchOptions {
            resolution_hz: 0.5,
            ..Default::default()
        };
        let g = carvib_signal::cross_spectra(&x, &[], fs, &w).unwrap();
        let band = |lo: f64, hi: f64| {
            let v: Vec<f64> = g
                .frequency_hz
                .iter()
                .zip(&g.gxx)
                .filter(|(f, _)| **f >= lo && **f <= hi)
                .map(|(_, g)| *g)
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        // Flat: 49² N² over 100 Hz, in every 10 Hz band within 5 %.
        let flat = 49.0 * 49.0 / 100.0;
        for lo in (0..9).map(|i| 2.0 + 10.0 * i as f64) {
            let p = band(lo, lo + 10.0);
            assert!((p / flat - 1.0).abs() < 0.05, "{lo} Hz: {p} vs {flat}");
        }
        assert!(band(102.0, 1000.0) < 1e-5 * flat, "out of band");
    }

    #[test]
    fn chunked_noise_checks_the_band() {
        let opts = NoiseOptions {
            f_lo_hz: 10.0,
            f_hi_hz: 10.009, // between two lines of a chunk (0.061 Hz apart)
            rms: 1.0,
            seed: 1,
        };
        assert!(ChunkedNoise::new(opts, 2000.0, 1.0, 1).is_err());
    }
}
