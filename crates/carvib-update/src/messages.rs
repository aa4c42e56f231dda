//! What `carvib update` says: the progress line per iteration, the result's summary
//! (status, cost, parameters, warnings, suggestions) and the verify lines.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::verify::VerifiedChannel;
use crate::{Progress, UpdateResult};

impl Progress {
    /// One iteration: cost, model evaluations and the largest residual.
    pub fn line(&self) -> String {
        format!(
            "iteration {:>3}: cost {:.4e}, {} model evaluations; largest residual {:+.3} ({})",
            self.iteration, self.cost, self.evaluations, self.worst.1, self.worst.0
        )
    }
}

impl UpdateResult {
    /// The summary: status, iterations and cost, the parameter table, the warnings
    /// (`warning:` when serious, else `note:`) and the suggestions.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        writeln!(s, "{}", self.status).unwrap();
        writeln!(
            s,
            "{} iterations, {} model evaluations ({}), {:.2} s ({}); cost {:.4e} -> {:.4e}",
            self.iterations,
            self.evaluations,
            self.jacobian_text(),
            self.wall_s,
            self.termination,
            self.cost_before,
            self.cost_after
        )
        .unwrap();
        writeln!(
            s,
            "{:<60} {:>14} {:>14} {:>9}",
            "parameter", "start", "updated", "change"
        )
        .unwrap();
        for p in &self.parameters {
            writeln!(
                s,
                "{:<60} {:>14.6e} {:>14.6e} {:>+8.2}%{}",
                p.name,
                p.start,
                p.updated,
                p.change_percent,
                if p.at_bound { " at bound" } else { "" }
            )
            .unwrap();
        }
        for w in &self.warnings {
            if w.serious {
                writeln!(s, "warning: {}", w.message).unwrap();
            } else {
                writeln!(s, "note: {}", w.message).unwrap();
            }
        }
        for g in &self.suggestions {
            writeln!(
                s,
                "suggestion: freeing `{}` ({:+.1} %) would reduce the targets' cost {:.4e} -> {:.4e} (linear prediction)",
                g.selector, g.change_percent, g.cost_now, g.cost_predicted
            )
            .unwrap();
        }
        s
    }
}

impl VerifiedChannel {
    /// The verify line of a channel; `shown` gives the path to name for its plot.
    pub fn line(&self, shown: &dyn Fn(&Path) -> PathBuf) -> String {
        match self {
            VerifiedChannel::NotInRun { channel } => {
                format!("verify: {channel} is not a channel of the run")
            }
            VerifiedChannel::Compared {
                channel,
                rms_db,
                lines,
                plot,
            } => format!(
                "verify: {channel:<24} {}; wrote {}",
                match rms_db {
                    Some(d) => format!("RMS difference {d:.2} dB on {lines} lines"),
                    None => "no target line in band within the run's lines".into(),
                },
                shown(plot).display()
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_lines_name_the_channel_and_the_difference() {
        let c = VerifiedChannel::Compared {
            channel: "accel/seat_z".into(),
            rms_db: Some(1.234),
            lines: 40,
            plot: PathBuf::from("stage/seat.svg"),
        };
        let shown = |p: &Path| Path::new("verify").join(p.file_name().unwrap());
        assert_eq!(
            c.line(&shown),
            format!(
                "verify: {:<24} RMS difference 1.23 dB on 40 lines; wrote verify/seat.svg",
                "accel/seat_z"
            )
        );
        let n = VerifiedChannel::NotInRun {
            channel: "x".into(),
        };
        assert_eq!(n.line(&shown), "verify: x is not a channel of the run");
    }
}
