//! What `carvib run` and `carvib frf --linear` say: the progress line, the summary of a
//! run (speed, stick fractions, ride comfort, files), of a run at several levels, and the
//! header of a linear FRF.
use std::fmt::Write as _;
use std::path::Path;

use crate::{LevelsOutcome, LinearOutcome, Progress, RunOutcome, SimulationStats};

impl Progress {
    /// The progress line (redrawn with `\r`): fraction over all blocks, ETA from the rate
    /// so far; `prefix` names the level of a multi-level run.
    pub fn line(&self, prefix: &str) -> String {
        let f = self.fraction();
        let left = if f > 0.0 {
            self.elapsed_s * (1.0 - f) / f
        } else {
            f64::NAN
        };
        format!(
            "\r  {prefix}simulating {:5.1} % of {:.1} s ({:.0} s left)   ",
            100.0 * f,
            self.duration_s,
            left
        )
    }
}

impl SimulationStats {
    /// The line that replaces the progress line at the end: simulated and wall time.
    pub fn done_line(&self) -> String {
        format!(
            "\r  simulated {:.1} s in {:.1} s ({} block{}){:30}",
            self.duration_s,
            self.wall_s,
            self.blocks,
            if self.blocks > 1 { "s in parallel" } else { "" },
            ""
        )
    }
}

impl RunOutcome {
    /// The summary of scenario `name`'s run into `out`: speed, analysis, stick fractions,
    /// ride comfort and the files to open.
    pub fn summary(&self, name: &str, out: &Path) -> String {
        let st = &self.stats;
        let mut s = String::new();
        writeln!(
            s,
            "{}: simulated {:.1} s in {:.1} s wall ({:.3} s/s), {} in {:.2} s",
            name,
            st.duration_s,
            st.wall_s,
            st.wall_s / st.duration_s,
            if self.analysis.frf.channels.is_empty() {
                "PSDs (response only, no FRF)"
            } else {
                "FRFs"
            },
            self.analysis_s
        )
        .unwrap();
        for (name, frac) in &st.stuck_fraction {
            writeln!(
                s,
                "  friction {name}: stuck {:.1} % of the time",
                100.0 * frac
            )
            .unwrap();
        }
        for c in &self.analysis.comfort {
            writeln!(
                s,
                "  comfort {:<20} {} a_w {:.4} m/s²  crest {:.2}",
                c.channel, c.weighting, c.rms, c.crest_factor
            )
            .unwrap();
        }
        writeln!(s, "  recording {}", self.recording.display()).unwrap();
        writeln!(
            s,
            "  foxglove  {} (layout for this recording)",
            out.join(crate::LAYOUT_FILE).display()
        )
        .unwrap();
        writeln!(s, "  report    {}", self.report_path.display()).unwrap();
        s
    }
}

impl LevelsOutcome {
    /// The summary of scenario `name` at several levels: stick fractions per level and
    /// the overlay files.
    pub fn summary(&self, name: &str) -> String {
        let mut s = String::new();
        writeln!(s, "{}: {} levels", name, self.runs.len()).unwrap();
        for l in &self.runs {
            let st = &l.outcome.stats;
            let stuck: Vec<String> = st
                .stuck_fraction
                .iter()
                .map(|(n, f)| format!("{n} {:.0} %", 100.0 * f))
                .collect();
            writeln!(
                s,
                "  ×{}: stuck {} → {}",
                l.level,
                stuck.join(", "),
                l.out_dir.display()
            )
            .unwrap();
        }
        for f in &self.files {
            writeln!(s, "  {}", f.display()).unwrap();
        }
        s
    }
}

impl LinearOutcome {
    /// The header of a linear FRF of `input`: DOFs, friction, channels × lines, time.
    pub fn header(&self, input: &Path) -> String {
        format!(
            "{}: linear FRF, {} DOF ({:?} friction), {} channels × {} lines in {:.1} ms",
            input.display(),
            self.dofs,
            self.friction,
            self.frf.channels.len(),
            self.frf.channels[0].frequency_hz.len(),
            1e3 * self.frf_s
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_progress_line_extrapolates_the_time_left_from_the_rate() {
        // A quarter done in 10 s: 30 s left.
        let p = Progress {
            steps_done: 25,
            steps_total: 100,
            elapsed_s: 10.0,
            duration_s: 60.0,
        };
        assert_eq!(
            p.line("level 2 "),
            "\r  level 2 simulating  25.0 % of 60.0 s (30 s left)   "
        );
    }
}
