//! The shaker: band-limited white-noise force on a body point (modal laboratory).
use crate::analysis::Method;
use crate::rig::split_blocks;
use crate::{Block, Error, Result, Rig, RigOptions};
use carvib_mech::frf::FrfInput;
use carvib_model::{Model, Scenario, Shaker};
use carvib_record::ScalarChannel;
use carvib_sim::Inputs;

pub struct ShakerRig {
    shaker: Shaker,
    /// Force per step [N] (level applied).
    force: Vec<f64>,
    duration_s: f64,
    blocks: Vec<Block>,
    /// Records `[start, end)` [s] of the analysis (one per block).
    records: Vec<[f64; 2]>,
    /// Resolution the analysis uses (coarsened for a shortened run).
    resolution_hz: f64,
}

/// Length of one record of a broadband run: settling plus `averages` segments
/// 1/resolution long at the overlap (plus 10 ms so the last segment is complete).
pub fn record_length(sc: &Scenario, resolution_hz: f64, averages: usize) -> f64 {
    let seg = 1.0 / resolution_hz;
    sc.settle_s + seg * (1.0 + (averages as f64 - 1.0) * (1.0 - sc.analysis.overlap)) + 0.01
}

impl ShakerRig {
    pub fn new(sc: &Scenario, shaker: &Shaker, opts: &RigOptions) -> Result<ShakerRig> {
        let dt = sc.model.simulation.dt;
        let a = &sc.analysis;
        let mut resolution_hz = a.resolution_hz;
        // On two cores: two independent records (each from rest, each with its own
        // settling), half of the Welch averages each; the analysis averages the spectra.
        let (duration_s, split) = match opts.duration_s.or(sc.duration_s) {
            Some(d) => {
                if !(d.is_finite() && d > sc.settle_s) {
                    return Err(Error::Invalid(format!(
                        "duration {d} s: expected more than the {} s settling time (scenario.settle)",
                        sc.settle_s
                    )));
                }
                if d > carvib_model::MAX_DURATION_S {
                    return Err(Error::Invalid(format!(
                        "duration {d} s is longer than the limit of {} s per run",
                        carvib_model::MAX_DURATION_S
                    )));
                }
                // A shorter run than the analysis asks for keeps the averages and
                // coarsens the resolution (reported by the run).
                let n = a.averages as f64;
                let need = (1.0 + (n - 1.0) * (1.0 - a.overlap)) / (d - sc.settle_s);
                if need > resolution_hz {
                    resolution_hz = need * 1.0001;
                }
                (d, None)
            }
            None if opts.threads > 1 && a.averages >= 2 => {
                let da = record_length(sc, resolution_hz, a.averages.div_ceil(2));
                let db = record_length(sc, resolution_hz, a.averages / 2);
                let k = (da / dt).round() as usize;
                (da + db, Some((k, k)))
            }
            None => (record_length(sc, resolution_hz, a.averages), None),
        };
        if duration_s > carvib_model::MAX_DURATION_S {
            return Err(Error::Invalid(format!(
                "the analysis needs {duration_s:.0} s of simulation (resolution {} Hz, {} averages), longer than the limit of {} s per run",
                a.resolution_hz,
                a.averages,
                carvib_model::MAX_DURATION_S
            )));
        }
        let n = (duration_s / dt).round() as usize;
        let mut force = carvib_signal::band_limited_noise(
            n.max(2),
            1.0 / dt,
            &carvib_signal::NoiseOptions {
                f_lo_hz: shaker.band[0],
                f_hi_hz: shaker.band[1],
                rms: shaker.rms,
                seed: sc.seed,
            },
        )?;
        if opts.level != 1.0 {
            force.iter_mut().for_each(|f| *f *= opts.level);
        }
        let records = match split {
            Some((k, _)) => vec![[0.0, k as f64 * dt], [k as f64 * dt, duration_s]],
            None => vec![[0.0, duration_s]],
        };
        Ok(ShakerRig {
            shaker: shaker.clone(),
            force,
            duration_s,
            blocks: split_blocks(n, split),
            records,
            resolution_hz,
        })
    }

    /// FRF resolution of this run [Hz] (coarser than the scenario's for a shortened run).
    pub fn resolution_hz(&self) -> f64 {
        self.resolution_hz
    }
}

impl Rig for ShakerRig {
    fn describe(&self, model: &Model) -> String {
        let s = &self.shaker;
        format!(
            "shaker on {} at ({}, {}, {}) m, {:.1} N RMS white noise {}–{} Hz",
            model.bodies[s.body].name,
            s.point.x,
            s.point.y,
            s.point.z,
            (self.force.iter().map(|f| f * f).sum::<f64>() / self.force.len() as f64).sqrt(),
            s.band[0],
            s.band[1]
        )
    }
    fn duration_s(&self) -> f64 {
        self.duration_s
    }
    fn blocks(&self) -> &[Block] {
        &self.blocks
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
        let a = &sc.analysis;
        Method::Broadband {
            resolution_hz: self.resolution_hz,
            averages: a.averages,
            overlap: a.overlap,
            window: a.window,
            estimator: a.estimator,
            settle_s: sc.settle_s,
            records: self.records.clone(),
        }
    }
    fn initial_inputs(&self, _model: &Model) -> Inputs {
        Inputs::default()
    }
    fn inputs(&self, k: usize, _block: &Block, inputs: &mut Inputs, excitation: &mut Vec<f64>) {
        let f = self.force[k];
        let s = &self.shaker;
        inputs.point_forces = vec![(s.body, s.point, s.axis.into_inner() * f)];
        excitation.push(f);
    }
    fn linear_input(&self) -> Result<FrfInput> {
        Ok(FrfInput::Force {
            body: self.shaker.body,
            point: self.shaker.point,
            axis: self.shaker.axis.into_inner(),
        })
    }
}
