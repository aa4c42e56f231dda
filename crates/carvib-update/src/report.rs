//! The outputs of an update: the updated scene (a copy with only the adjusted numbers
//! changed, each with a comment giving the old value), `report.md`, `update.json` and the
//! residual-history plot.

use crate::update::UpdateResult;
use crate::{Error, Result};
use std::fmt::Write;
use std::path::{Path, PathBuf};

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |e| Error::Io {
        path: path.to_path_buf(),
        cause: e,
    }
}

/// The header of a Markdown table of `k` numbered columns after a first column `corner`.
fn numbered_header(s: &mut String, corner: &str, k: usize) {
    let _ = write!(s, "|{corner}|");
    for j in 0..k {
        let _ = write!(s, " {} |", j + 1);
    }
    let _ = write!(s, "\n|---|");
    for _ in 0..k {
        let _ = write!(s, "---|");
    }
    let _ = writeln!(s);
}

fn pct(a: f64, b: f64) -> f64 {
    100.0 * (a / b - 1.0)
}

impl UpdateResult {
    /// How the Jacobian was obtained, in words.
    pub fn jacobian_text(&self) -> String {
        let n = self.parameters.len();
        match (self.jacobian, self.analytic_parameters) {
            (crate::JacobianMethod::Differences, _) => "Jacobian by central differences".into(),
            (_, 0) => "Jacobian by central differences: FRF or amplitude targets, or no parameter with a known matrix derivative".into(),
            (_, a) if a == n => "Jacobian from eigenvalue and eigenvector derivatives".into(),
            (_, a) => format!("Jacobian from eigenvalue and eigenvector derivatives for {a} of {n} parameters, central differences for the others"),
        }
    }

    /// The report as Markdown (plots referenced by their file names in the same folder).
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        self.md_summary(&mut s);
        self.md_warnings(&mut s);
        self.md_parameters(&mut s);
        self.md_mode_targets(&mut s);
        self.md_frf_targets(&mut s);
        self.md_out_of_reach(&mut s);
        self.md_final_mac(&mut s);
        self.md_identifiability(&mut s);
        s
    }

    /// The title, the status and what was run.
    fn md_summary(&self, s: &mut String) {
        let _ = writeln!(s, "# Model update: {}\n", self.update_file);
        let _ = writeln!(s, "**{}.**\n", self.status);
        let _ = writeln!(
            s,
            "Scene `{}` (model file `{}`), {:?} friction. {} iterations, {} model evaluations ({}), {:.2} s; {}. Cost ½Σr² {:.4e} → {:.4e}.\n",
            self.scene,
            self.model_file,
            self.friction,
            self.iterations,
            self.evaluations,
            self.jacobian_text(),
            self.wall_s,
            self.termination,
            self.cost_before,
            self.cost_after
        );
    }

    /// Warnings (serious in bold) and notes.
    fn md_warnings(&self, s: &mut String) {
        if !self.warnings.is_empty() {
            let _ = writeln!(s, "## Warnings\n");
            for w in &self.warnings {
                if w.serious {
                    let _ = writeln!(s, "* **{}**", w.message);
                } else {
                    let _ = writeln!(s, "* (note) {}", w.message);
                }
            }
            let _ = writeln!(s);
        }
    }

    /// The parameters: start, updated, change, bounds, σ.
    fn md_parameters(&self, s: &mut String) {
        let _ = writeln!(s, "## Parameters\n");
        let _ = writeln!(
            s,
            "| # | parameter | keys | start | updated | change | bounds | σ |\n|---|---|---|---|---|---|---|---|"
        );
        for (i, p) in self.parameters.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.6e} | {:.6e} | {:+.2} %{} | {:.3e} … {:.3e} | {} |",
                i + 1,
                p.name,
                p.param.keys.len(),
                p.start,
                p.updated,
                p.change_percent,
                if p.at_bound { " (at bound)" } else { "" },
                p.bounds.0,
                p.bounds.1,
                p.std_percent.map_or("–".into(), |v| format!("{v:.2} %"))
            );
        }
        let _ = writeln!(
            s,
            "\nσ: standard deviation of ln p from the scatter of the residuals at the solution (a fit to exact synthetic data has σ → 0)."
        );
    }

    /// Mode targets before and after, and their amplitudes.
    fn md_mode_targets(&self, s: &mut String) {
        if !self.mode_targets.is_empty() {
            let _ = writeln!(s, "\n## Mode targets\n");
            let _ = writeln!(
                s,
                "| target | f [Hz] | ζ [%] | pairing | before: mode, f, Δf, MAC | after: mode, f, Δf, ζ [%], MAC |\n|---|---|---|---|---|---|"
            );
            for t in &self.mode_targets {
                let mac = |m: Option<f64>| m.map_or("–".into(), |m| format!("{m:.3}"));
                let before = t.before.as_ref().map_or("–".into(), |b| {
                    format!(
                        "{} {:.3} Hz {:+.2} % {}",
                        b.number,
                        b.frequency_hz,
                        pct(b.frequency_hz, t.frequency_hz),
                        mac(b.mac)
                    )
                });
                let after = t.after.as_ref().map_or("–".into(), |b| {
                    format!(
                        "{} {:.3} Hz {:+.3} % {:.2} {}",
                        b.number,
                        b.frequency_hz,
                        pct(b.frequency_hz, t.frequency_hz),
                        100.0 * b.damping_ratio,
                        mac(b.mac)
                    )
                });
                let _ = writeln!(
                    s,
                    "| {}{} | {:.3} | {} | {} | {} | {} |",
                    if t.name.is_empty() { "" } else { &t.name },
                    if t.name.is_empty() {
                        t.origin.clone()
                    } else {
                        format!(" ({})", t.origin)
                    },
                    t.frequency_hz,
                    t.damping_ratio
                        .map_or("–".into(), |z| format!("{:.2}", 100.0 * z)),
                    t.pairing,
                    before,
                    after
                );
            }
            if self.mode_targets.iter().any(|t| !t.amplitudes.is_empty()) {
                let _ = writeln!(
                    s,
                    "\nAmplitudes: |H| at the sensor at the mode's damped natural frequency (the rig's linear FRF), model against measurement.\n\n| target | sensor | measured | before | Δ [dB] | after | Δ [dB] |\n|---|---|---|---|---|---|---|"
                );
                for t in &self.mode_targets {
                    for a in &t.amplitudes {
                        let v = |h: Option<f64>| h.map_or("–".into(), |h| format!("{h:.4e}"));
                        let db = |h: Option<f64>| {
                            h.map_or("–".into(), |h| {
                                format!("{:+.2}", 20.0 * (h / a.target).log10())
                            })
                        };
                        let _ = writeln!(
                            s,
                            "| {} ({:.3} Hz) | {} | {:.4e} | {} | {} | {} | {} |",
                            if t.name.is_empty() {
                                &t.origin
                            } else {
                                &t.name
                            },
                            t.frequency_hz,
                            a.sensor,
                            a.target,
                            v(a.before),
                            db(a.before),
                            v(a.after),
                            db(a.after)
                        );
                    }
                }
            }
        }
    }

    /// FRF targets: RMS dB difference per channel before and after.
    fn md_frf_targets(&self, s: &mut String) {
        if !self.frf_channels.is_empty() {
            let _ = writeln!(s, "\n## FRF targets\n");
            let _ = writeln!(
                s,
                "| file | channel | lines | RMS dB difference before | after |\n|---|---|---|---|---|"
            );
            for c in &self.frf_channels {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.3} | {:.3} |",
                    c.target, c.channel, c.lines, c.rms_db_before, c.rms_db_after
                );
            }
        }
    }

    /// Targets out of reach at the solution, and the parameters that would reach them.
    fn md_out_of_reach(&self, s: &mut String) {
        if !self.unreachable.is_empty() {
            let _ = writeln!(s, "\n## Out of reach\n");
            let _ = writeln!(
                s,
                "At the solution the parameters cannot reduce the residual further (a Gauss–Newton step would remove less than {:.0e} of the cost), yet these targets are left off by more than {} (weighted %):\n",
                crate::update::STATIONARY,
                crate::update::REACH_TOL
            );
            let _ = writeln!(
                s,
                "| target | quantity | target | closest reachable | residual | limited by a bound |\n|---|---|---|---|---|---|"
            );
            for u in &self.unreachable {
                let f = |v: f64| match u.quantity.as_str() {
                    "frequency" => format!("{v:.3} Hz"),
                    "damping" => format!("{:.2} %", 100.0 * v),
                    _ => format!("MAC {v:.3}"),
                };
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {:+.2} | {} |",
                    u.target,
                    u.quantity,
                    f(u.target_value),
                    f(u.closest),
                    u.residual,
                    if u.bound_limited { "yes" } else { "no" }
                );
            }
            if !self.suggestions.is_empty() {
                let _ = writeln!(
                    s,
                    "\nOther parameters of the scene, by the cost they would leave if freed as well (linear prediction at the solution, the fitted ones re-adjusting; each within a factor of {} of its file value and what the scene accepts):\n",
                    crate::update::SUGGESTION_RANGE
                );
                let _ = writeln!(
                    s,
                    "| parameter | file value | change needed | targets' cost now → predicted | residuals left |\n|---|---|---|---|---|"
                );
                for g in &self.suggestions {
                    let _ = writeln!(
                        s,
                        "| `{}` | {:.6e} | {:+.1} %{} | {:.3e} → {:.3e} | {} |",
                        g.selector,
                        g.nominal,
                        g.change_percent,
                        g.limited_by
                            .as_ref()
                            .map_or(String::new(), |l| format!(" (limited by {l})")),
                        g.cost_now,
                        g.cost_predicted,
                        g.residuals_predicted
                            .iter()
                            .map(|v| format!("{v:+.2}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                }
            }
        }
    }

    /// MAC of the final pairs.
    fn md_final_mac(&self, s: &mut String) {
        if !self.final_mac.is_empty() {
            let _ = writeln!(
                s,
                "\n## MAC of the final pairs\n\nRows: the measured shapes; columns: the final model modes paired with the same targets (a clean pairing has a dominant diagonal).\n"
            );
            numbered_header(s, " measured \\ model ", self.final_mac.len());
            for (i, row) in self.final_mac.iter().enumerate() {
                let _ = write!(s, "| {} {} |", i + 1, self.final_mac_labels[i]);
                for v in row {
                    let _ = write!(s, " {v:.2} |");
                }
                let _ = writeln!(s);
            }
        }
    }

    /// The plots, and identifiability: singular values, folds, bounds, correlations.
    fn md_identifiability(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\n## Residual history\n\n![residual history](residual_history.svg)\n\n![trajectories](trajectories.svg)\n"
        );
        let _ = writeln!(s, "## Identifiability\n");
        let smax = self.singular_values.first().copied().unwrap_or(0.0);
        let _ = writeln!(
            s,
            "Singular values of the weighted Jacobian ∂r/∂ln p at the solution (targets only, no priors): {}.\n",
            self.singular_values
                .iter()
                .map(|v| format!("{v:.3e} ({:.1e})", v / smax.max(1e-300)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if self.unidentifiable.is_empty()
            && self.folds.is_empty()
            && self.correlated_pairs.is_empty()
            && !self.parameters.iter().any(|p| p.at_bound)
        {
            let _ = writeln!(
                s,
                "Every parameter is determined by the targets (smallest singular value ≥ {:.0e} of the largest, no |ρ| > {}).\n",
                crate::update::SINGULAR_RATIO,
                crate::update::CORRELATION_FLAG
            );
        }
        for u in &self.unidentifiable {
            let _ = writeln!(s, "* **Not identifiable:** {}", u.message);
        }
        for u in &self.folds {
            let _ = writeln!(
                s,
                "* **Determined by the residual left (a fold):** {}",
                u.message
            );
        }
        for p in self.parameters.iter().filter(|p| p.at_bound) {
            let _ = writeln!(
                s,
                "* {} is at a bound: fixed by the bound, not by the data",
                p.name
            );
        }
        for &(i, j, c) in &self.correlated_pairs {
            let _ = writeln!(
                s,
                "* {} and {}: correlation {c:+.3}",
                self.parameters[i].name, self.parameters[j].name
            );
        }
        let _ = writeln!(s, "\nParameter correlation matrix:\n");
        let n = self.parameters.len();
        numbered_header(s, " ", n);
        for i in 0..n {
            let _ = write!(s, "| {} |", i + 1);
            for j in 0..n {
                let _ = write!(s, " {:+.2} |", self.correlation[i][j]);
            }
            let _ = writeln!(s);
        }
    }

    /// Writes the updated scene (the model file under its own name, a scenario that names it
    /// and the tyre property files it refers to by relative paths, so the folder is a scene
    /// of its own), `report.md`, `update.json` and `residual_history.svg` / `.png` into `dir`.
    pub fn write(&self, dir: &Path, scene_file: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut out = Vec::new();
        let model_file = Path::new(&self.model_file);
        let name = model_file.file_name().ok_or_else(|| Error::NoFileName {
            path: self.model_file.clone(),
        })?;
        let p = dir.join(name);
        std::fs::write(&p, &self.updated_text).map_err(io(&p))?;
        out.push(p);
        let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => a == b,
        };
        if !same(scene_file, model_file) {
            if let Some(n) = scene_file.file_name() {
                let q = dir.join(n);
                std::fs::copy(scene_file, &q).map_err(io(&q))?;
                out.push(q);
            }
        }
        // Tyre property files by relative path.
        if let Ok(v) = self.updated_text.parse::<toml::Table>() {
            if let Some(toml::Value::Table(tyres)) = v.get("tyres") {
                let base = model_file.parent().unwrap_or(Path::new("."));
                for t in tyres.values() {
                    if let Some(toml::Value::String(pf)) = t.get("property_file") {
                        let rel = Path::new(pf);
                        if rel.is_relative() && !pf.contains("..") {
                            let q = dir.join(rel);
                            if let Some(par) = q.parent() {
                                std::fs::create_dir_all(par).map_err(io(par))?;
                            }
                            std::fs::copy(base.join(rel), &q).map_err(io(&q))?;
                            if !out.contains(&q) {
                                out.push(q);
                            }
                        }
                    }
                }
            }
        }
        let r = dir.join("report.md");
        std::fs::write(&r, self.to_markdown()).map_err(io(&r))?;
        out.push(r);
        let j = dir.join("update.json");
        let text = serde_json::to_string_pretty(self).map_err(|cause| Error::Json {
            what: "update.json",
            cause,
        })?;
        std::fs::write(&j, text).map_err(io(&j))?;
        out.push(j);
        for ext in ["svg", "png"] {
            let h = dir.join(format!("residual_history.{ext}"));
            crate::plots::residual_history(&h, &self.history, "Model update: residual history")?;
            out.push(h);
        }
        let names: Vec<String> = self.parameters.iter().map(|p| p.name.clone()).collect();
        let targets: Vec<(String, f64)> = self
            .mode_targets
            .iter()
            .map(|t| {
                (
                    if t.name.is_empty() {
                        t.origin.clone()
                    } else {
                        t.name.clone()
                    },
                    t.frequency_hz,
                )
            })
            .collect();
        if self.history.iter().any(|h| h.accepted) {
            for ext in ["svg", "png"] {
                let h = dir.join(format!("trajectories.{ext}"));
                crate::plots::trajectories(
                    &h,
                    &self.history,
                    &names,
                    &targets,
                    "Model update: parameters and target frequencies per iteration",
                )?;
                out.push(h);
            }
        }
        Ok(out)
    }
}
