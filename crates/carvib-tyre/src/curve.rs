//! Tabulated load curves of a property file (`[DEFLECTION_LOAD_CURVE]`, `[BOTTOMING_CURVE]`):
//! rows (deflection or penetration [m], force [N]), interpolated by a monotone piecewise
//! cubic (Fritsch–Carlson / PCHIP, the interpolant of `scipy.interpolate.PchipInterpolator`)
//! so that the force is monotone between the points and its slope (the stiffness the
//! statics and modes linearise on) is continuous.

use crate::tir::{TirError, TirTable};

/// A monotone load curve through (0, 0) and the file's rows.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LoadCurve {
    /// Section the curve came from (e.g. `DEFLECTION_LOAD_CURVE`).
    pub section: String,
    /// Line of its first row or header.
    pub line: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    d: Vec<f64>,
}

impl LoadCurve {
    /// Read a two-column table: columns named `pen`/`fz` (any case) where the header names
    /// them, else (deflection, force) in that order. At least one row besides (0, 0);
    /// deflections strictly increasing from ≥ 0, forces non-decreasing and ≥ 0. A curve that
    /// does not start at (0, 0) gets that point prepended (no force without deflection).
    pub fn from_table(t: &TirTable, section: &str, file: &str) -> Result<LoadCurve, TirError> {
        let err = |line: usize, message: String| TirError::new(file, line, message);
        let cols: Vec<String> = t.columns.iter().map(|c| c.to_ascii_lowercase()).collect();
        let (ix, iy) = match (
            cols.iter()
                .position(|c| c == "pen" || c.starts_with("defl")),
            cols.iter()
                .position(|c| c == "fz" || c == "force" || c == "load"),
        ) {
            (Some(a), Some(b)) if a != b => (a, b),
            _ => (0, 1),
        };
        let mut x = vec![0.0];
        let mut y = vec![0.0];
        for (i, row) in t.rows.iter().enumerate() {
            let line = t.line + i + usize::from(t.has_header);
            if row.len() < 2 {
                return Err(err(
                    line,
                    format!(
                        "expected two numbers (deflection [m], force [N]) in the [{section}] row, found {}",
                        row.len()
                    ),
                ));
            }
            let (a, b) = (row[ix], row[iy]);
            if !(a.is_finite() && b.is_finite() && a >= 0.0 && b >= 0.0) {
                return Err(err(
                    line,
                    format!("expected a deflection ≥ 0 m and a force ≥ 0 N in [{section}], found ({a}, {b})"),
                ));
            }
            if a == 0.0 && x.len() == 1 {
                if b != 0.0 {
                    return Err(err(
                        line,
                        format!("expected no force at zero deflection in [{section}], found {b} N"),
                    ));
                }
                continue; // the (0, 0) row itself
            }
            let (px, py) = (*x.last().unwrap(), *y.last().unwrap());
            if !(a > px) || b < py {
                return Err(err(
                    line,
                    format!(
                        "expected increasing deflections and non-decreasing forces in [{section}], found ({a}, {b}) after ({px}, {py})"
                    ),
                ));
            }
            x.push(a);
            y.push(b);
        }
        if x.len() < 2 || !(y[y.len() - 1] > 0.0) {
            return Err(err(
                t.line,
                format!("expected at least one row with a positive force in [{section}]"),
            ));
        }
        let d = pchip_slopes(&x, &y);
        Ok(LoadCurve {
            section: section.to_string(),
            line: t.line,
            x,
            y,
            d,
        })
    }

    /// (force, slope) at `x`: 0 below 0, the cubic inside, linear with the end slope beyond
    /// the last point.
    pub fn eval(&self, x: f64) -> (f64, f64) {
        let n = self.x.len();
        if !(x > 0.0) {
            return (0.0, self.d[0]);
        }
        if x >= self.x[n - 1] {
            let s = self.d[n - 1];
            return (self.y[n - 1] + s * (x - self.x[n - 1]), s);
        }
        let k = self
            .x
            .partition_point(|&xi| xi <= x)
            .saturating_sub(1)
            .min(n - 2);
        let h = self.x[k + 1] - self.x[k];
        let t = (x - self.x[k]) / h;
        let (t2, t3) = (t * t, t * t * t);
        let (y0, y1, d0, d1) = (self.y[k], self.y[k + 1], self.d[k], self.d[k + 1]);
        let f = (2.0 * t3 - 3.0 * t2 + 1.0) * y0
            + (t3 - 2.0 * t2 + t) * h * d0
            + (-2.0 * t3 + 3.0 * t2) * y1
            + (t3 - t2) * h * d1;
        let df = ((6.0 * t2 - 6.0 * t) * y0
            + (3.0 * t2 - 4.0 * t + 1.0) * h * d0
            + (-6.0 * t2 + 6.0 * t) * y1
            + (3.0 * t2 - 2.0 * t) * h * d1)
            / h;
        (f, df)
    }

    /// The largest tabulated deflection [m].
    pub fn last_point(&self) -> (f64, f64) {
        (self.x[self.x.len() - 1], self.y[self.y.len() - 1])
    }

    /// Number of points (with the (0, 0) origin).
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Never true (a curve has at least two points); for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The inverse: the deflection at which the curve gives `f` (bisection; the curve is
    /// monotone). Beyond the last point, the linear extension.
    pub fn inverse(&self, f: f64) -> f64 {
        if !(f > 0.0) {
            return 0.0;
        }
        let (xn, yn) = self.last_point();
        if f >= yn {
            let s = self.d[self.d.len() - 1];
            return if s > 0.0 { xn + (f - yn) / s } else { xn };
        }
        let (mut lo, mut hi) = (0.0, xn);
        for _ in 0..200 {
            let m = 0.5 * (lo + hi);
            if self.eval(m).0 < f {
                lo = m
            } else {
                hi = m
            }
            if hi - lo <= 1e-15 * xn {
                break;
            }
        }
        0.5 * (lo + hi)
    }
}

/// Fritsch–Carlson derivatives at the points (as scipy's PchipInterpolator: weighted
/// harmonic mean inside, the shape-preserving three-point formula at the ends).
fn pchip_slopes(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let h: Vec<f64> = (0..n - 1).map(|k| x[k + 1] - x[k]).collect();
    let m: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
    if n == 2 {
        return vec![m[0], m[0]];
    }
    let mut d = vec![0.0; n];
    for k in 1..n - 1 {
        if m[k - 1] * m[k] <= 0.0 {
            d[k] = 0.0;
        } else {
            let w1 = 2.0 * h[k] + h[k - 1];
            let w2 = h[k] + 2.0 * h[k - 1];
            d[k] = (w1 + w2) / (w1 / m[k - 1] + w2 / m[k]);
        }
    }
    let edge = |h0: f64, h1: f64, m0: f64, m1: f64| -> f64 {
        let d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1);
        if d.signum() != m0.signum() || m0 == 0.0 {
            0.0
        } else if m0.signum() != m1.signum() && d.abs() > 3.0 * m0.abs() {
            3.0 * m0
        } else {
            d
        }
    };
    d[0] = edge(h[0], h[1], m[0], m[1]);
    d[n - 1] = edge(h[n - 2], h[n - 3], m[n - 2], m[n - 3]);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(rows: &[[f64; 2]]) -> TirTable {
        TirTable {
            columns: vec!["pen".into(), "fz".into()],
            rows: rows.iter().map(|r| r.to_vec()).collect(),
            line: 10,
            has_header: true,
        }
    }

    #[test]
    fn linear_data_stay_linear_and_points_are_hit() {
        let c = LoadCurve::from_table(
            &table(&[[0.0, 0.0], [0.01, 2000.0], [0.02, 4000.0], [0.04, 8000.0]]),
            "DEFLECTION_LOAD_CURVE",
            "f.tir",
        )
        .unwrap();
        for x in [0.003, 0.01, 0.017, 0.03, 0.05] {
            let (f, s) = c.eval(x);
            assert!((f - 2e5 * x).abs() < 1e-9, "{x}: {f}");
            assert!((s - 2e5).abs() < 1e-6, "{x}: {s}");
        }
        assert!((c.inverse(5000.0) - 0.025).abs() < 1e-12);
    }

    #[test]
    fn bad_tables_name_the_line() {
        let e = LoadCurve::from_table(
            &table(&[[0.0, 0.0], [0.02, 2000.0], [0.01, 3000.0]]),
            "DEFLECTION_LOAD_CURVE",
            "f.tir",
        )
        .unwrap_err();
        assert_eq!(e.at.line, Some(13), "{e}");
        assert!(e.message.contains("increasing"), "{e}");
    }
}
