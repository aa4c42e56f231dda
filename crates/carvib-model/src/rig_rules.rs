//! What each kind of rig implies before anything runs: the run's length, the analysis
//! defaults, whether a duration override applies. One place, read by the scenario checks
//! (scene.rs), carvib-rig's rigs, the CLI and the Python bindings, so that a rule is
//! written once per rig kind (docs/architecture.md, "How to add a rig").
use crate::{Analysis, FourPost, FrictionMode, MultisineSpec, PostDrive, Rig, ShakerExcitation};

impl Rig {
    /// Where the run's length comes from when it is fixed by the rig's own settings, said
    /// to refuse a duration override (`--duration`); `None` for a broadband shaker run,
    /// whose length an override may set, and without a rig (refused for having none).
    pub fn fixed_length(&self) -> Option<&'static str> {
        match self {
            Rig::None => None,
            Rig::Shaker(s) => match s.excitation {
                ShakerExcitation::Multisine(_) => Some(
                    "a multisine run's length follows the realisations and periods (`shaker.multisine`)",
                ),
                _ => None,
            },
            Rig::FourPost(_) => Some(
                "a four-post run's length follows its schedule, road duration (`four_post.road.duration`) or table",
            ),
            Rig::Drive(_) => Some("a drive lasts `scenario.duration`"),
        }
    }

    /// The analysis band when `analysis.band` is not given [Hz].
    pub(crate) fn default_band(&self, nyquist: f64) -> [f64; 2] {
        match self {
            Rig::Shaker(crate::Shaker {
                excitation: ShakerExcitation::Multisine(m),
                ..
            }) => m.band,
            Rig::FourPost(FourPost {
                drive: PostDrive::Multisine { spec, .. },
            }) => spec.band,
            Rig::Shaker(s) => s.band,
            Rig::FourPost(FourPost {
                drive: PostDrive::SteppedSine { schedule, .. },
            }) => [schedule.start_hz, schedule.stop_hz.min(nyquist)],
            // Broadband road runs (four-post road or table, drive) and no rig.
            _ => [0.5, nyquist.min(100.0)],
        }
    }

    /// The friction treatment of the linear reference when `analysis.friction` is not
    /// given: posts or a road moving millimetres break the strut friction loose; a shaker
    /// does not.
    pub(crate) fn default_friction(&self) -> FrictionMode {
        match self {
            Rig::FourPost(_) | Rig::Drive(_) => FrictionMode::Sliding,
            _ => FrictionMode::Stuck,
        }
    }

    /// The longest simulated time of the run [s] (bounded before anything is allocated
    /// for it); `duration_s` is `scenario.duration`. `None` without a rig.
    pub fn run_length_s(
        &self,
        duration_s: Option<f64>,
        settle_s: f64,
        analysis: &Analysis,
    ) -> Option<f64> {
        match self {
            Rig::None => None,
            Rig::Shaker(crate::Shaker {
                excitation: ShakerExcitation::Multisine(m),
                ..
            }) => Some(multisine_length_s(m)),
            Rig::Shaker(_) => Some(match duration_s {
                Some(d) => d,
                None => shaker_length_s(settle_s, analysis),
            }),
            Rig::FourPost(FourPost { drive }) => Some(match drive {
                PostDrive::Multisine { spec, .. } => multisine_length_s(spec),
                PostDrive::SteppedSine { schedule, .. } => schedule.duration_s(),
                PostDrive::Road(r) => r.duration_s,
                PostDrive::Table(t) => *t.times.last().unwrap_or(&0.0),
            }),
            Rig::Drive(d) => Some(d.duration_s),
        }
    }

    /// The length of a broadband run given by the scenario (`scenario.duration`, a road's
    /// duration, a table's last time) [s]; `None` when it follows from the analysis or a
    /// schedule.
    pub(crate) fn given_length_s(&self, duration_s: Option<f64>) -> Option<f64> {
        match self {
            Rig::Shaker(_) => duration_s,
            Rig::FourPost(FourPost {
                drive: PostDrive::Road(r),
            }) => Some(r.duration_s),
            Rig::FourPost(FourPost {
                drive: PostDrive::Table(t),
            }) => t.times.last().copied(),
            Rig::Drive(d) => Some(d.duration_s),
            _ => None,
        }
    }
}

/// Simulated time of one shaker record with `averages` Welch segments of
/// 1/`resolution_hz` at the scenario's overlap after the settling, plus 10 ms [s]
/// (carvib-rig's shaker builds its records with it; the scenario checks bound the run).
pub fn shaker_record_s(settle_s: f64, overlap: f64, resolution_hz: f64, averages: usize) -> f64 {
    let seg = 1.0 / resolution_hz;
    settle_s + seg * (1.0 + (averages as f64 - 1.0) * (1.0 - overlap)) + 0.01
}

/// Longest simulated time of a multisine run: every realisation at its transient bound.
fn multisine_length_s(m: &MultisineSpec) -> f64 {
    (m.realisations * (m.periods + m.max_transient_periods + 1)) as f64 / m.resolution_hz
}

/// Simulated time of a shaker run whose length follows from the analysis: the longer of
/// one record with all the averages and two records (two cores) with half each.
fn shaker_length_s(settle_s: f64, a: &Analysis) -> f64 {
    let record = |n: usize| shaker_record_s(settle_s, a.overlap, a.resolution_hz, n);
    let one = record(a.averages);
    if a.averages >= 2 {
        one.max(record(a.averages.div_ceil(2)) + record(a.averages / 2))
    } else {
        one
    }
}
