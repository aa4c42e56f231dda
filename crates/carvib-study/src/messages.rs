//! What `carvib study` says while it runs: the opening line, the progress line (throttled
//! for a terminal or a log), a shard's outcome and the collected study's summary.
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use crate::shard::fmt_duration as fmt_s;
use crate::{Collected, Prepared, ShardOutcome, StudyProgress};

impl Prepared {
    /// The opening line: samples, design, columns, shard `k`/`n`, jobs, folder and hash.
    pub fn banner(&self, shard: (usize, usize), jobs: usize, out: &Path) -> String {
        format!(
            "study `{}`: {} samples ({:?}), {} parameters, {} result columns; shard {}/{}, {} jobs, into {} (hash {})",
            self.study.name,
            self.study.total_samples(),
            self.study.design,
            self.param_columns.len(),
            self.result_columns.len(),
            shard.0,
            shard.1,
            jobs,
            out.display(),
            self.hash
        )
    }
}

impl StudyProgress {
    /// The progress line: samples done, failed, elapsed and ETA.
    pub fn line(&self) -> String {
        let eta = self.eta_s.map(fmt_s).unwrap_or_else(|| "–".into());
        format!(
            "study: {}/{} samples done (this shard {}/{}), {} failed, {} elapsed, ETA {}",
            self.done,
            self.total,
            self.shard_done,
            self.shard_total,
            self.failed,
            fmt_s(self.elapsed_s),
            eta
        )
    }
}

/// When to show the progress line: on a terminal a line redrawn twice a second, in a log
/// about every 10 %, and always the last one.
pub struct ProgressThrottle {
    tty: bool,
    last: Mutex<(Instant, usize)>,
}

impl ProgressThrottle {
    /// `tty`: the line goes to a terminal (redrawn in place) rather than to a log.
    pub fn new(tty: bool) -> Self {
        ProgressThrottle {
            tty,
            last: Mutex::new((Instant::now(), 0)),
        }
    }

    /// The text to write to stderr for `pr`, or `None` when it is not yet due.
    pub fn due(&self, pr: &StudyProgress) -> Option<String> {
        let mut l = self.last.lock().unwrap();
        let done = pr.shard_done == pr.shard_total;
        let tenth = pr.shard_done * 10 / pr.shard_total.max(1);
        let due = if self.tty {
            l.0.elapsed().as_secs_f64() > 0.5
        } else {
            tenth > l.1
        };
        if !(due || done) {
            return None;
        }
        *l = (Instant::now(), tenth);
        let msg = pr.line();
        Some(match (self.tty, done) {
            (true, false) => format!("\r{msg}\x1b[K"),
            (true, true) => format!("\r{msg}\x1b[K\n"),
            (false, _) => format!("{msg}\n"),
        })
    }
}

impl ShardOutcome {
    /// The shard's outcome: evaluated, failed, skipped, wall time and rate, its file.
    pub fn summary(&self, shard: (usize, usize)) -> String {
        format!(
            "shard {}/{}: {} samples evaluated ({} failed), {} already done, {} ({:.1} samples/s) -> {}",
            shard.0,
            shard.1,
            self.evaluated,
            self.failed,
            self.skipped,
            fmt_s(self.wall_s),
            self.evaluated as f64 / self.wall_s.max(1e-9),
            self.file.display()
        )
    }
}

impl Collected {
    /// The summary (markdown), the sample count and the files written into `out`.
    pub fn text(&self, out: &Path) -> String {
        let mut s = String::new();
        writeln!(s, "{}", self.summary_md).unwrap();
        writeln!(
            s,
            "{} samples ({} failed); files in {}:",
            self.rows.len(),
            self.failed,
            out.display()
        )
        .unwrap();
        for f in &self.files {
            writeln!(s, "  {}", f.display()).unwrap();
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(shard_done: usize) -> StudyProgress {
        StudyProgress {
            done: shard_done,
            total: 20,
            shard_done,
            shard_total: 20,
            failed: 1,
            elapsed_s: 90.0,
            eta_s: None,
        }
    }

    #[test]
    fn a_log_gets_a_line_about_every_tenth_and_the_last() {
        let t = ProgressThrottle::new(false);
        let shown: Vec<usize> = (1..=20)
            .filter(|&k| t.due(&progress(k)).is_some())
            .collect();
        assert_eq!(shown, vec![2, 4, 6, 8, 10, 12, 14, 16, 18, 20]);
        assert_eq!(
            progress(3).line(),
            "study: 3/20 samples done (this shard 3/20), 1 failed, 1.5 min elapsed, ETA –"
        );
    }
}
