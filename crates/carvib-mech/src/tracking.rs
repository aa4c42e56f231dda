//! Mode tracking: which mode of a changed model is which mode of the reference model, by
//! the MAC of their shapes in the generalised coordinates (the DOF set of the two models
//! must be the same: same scene structure, same friction state), not by frequency order —
//! modes cross when a parameter changes.

use crate::linear::Mode;
use carvib_signal::modal::mac;

/// A reference mode's match among the current modes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// Index into the current modes.
    pub index: usize,
    pub mac: f64,
}

/// For each reference mode, the current mode with the highest MAC, one-to-one (the best
/// pairs are taken first), or `None` when no free current mode reaches `min_mac` — a mode
/// that cannot be tracked is reported, never matched to a neighbour.
pub fn track_modes(reference: &[Mode], current: &[Mode], min_mac: f64) -> Vec<Option<Track>> {
    let mut pairs: Vec<(usize, usize, f64)> = Vec::new();
    for (i, r) in reference.iter().enumerate() {
        for (j, c) in current.iter().enumerate() {
            let m = mac(&r.dof_shape, &c.dof_shape);
            if m >= min_mac {
                pairs.push((i, j, m));
            }
        }
    }
    // Highest MAC first; ties by the smaller frequency difference.
    pairs.sort_by(|a, b| {
        b.2.total_cmp(&a.2).then_with(|| {
            let da = (reference[a.0].frequency_hz - current[a.1].frequency_hz).abs();
            let db = (reference[b.0].frequency_hz - current[b.1].frequency_hz).abs();
            da.total_cmp(&db)
        })
    });
    let mut out = vec![None; reference.len()];
    let mut taken = vec![false; current.len()];
    for (i, j, m) in pairs {
        if out[i].is_none() && !taken[j] {
            out[i] = Some(Track { index: j, mac: m });
            taken[j] = true;
        }
    }
    out
}

/// Minimum-cost assignment of rows to columns: `cost[i][j]` the cost of giving row `i`
/// column `j`, `None` where that pair is not allowed. Each row gets at most one column and
/// each column at most one row; first as many rows as possible are assigned, then the total
/// cost is minimal (Hungarian algorithm with potentials, O(n²(n + m))). Unlike a greedy
/// best-pairs-first pass the result does not depend on the order of the rows (up to exact
/// ties of the total).
pub fn assign(cost: &[Vec<Option<f64>>]) -> Vec<Option<usize>> {
    let n = cost.len();
    let m = cost.iter().map(Vec::len).max().unwrap_or(0);
    if n == 0 {
        return Vec::new();
    }
    let maxc = cost
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |a, &c| a.max(c.abs()));
    // Leaving a row unassigned costs more than any set of allowed pairs; a forbidden pair
    // more than leaving every row unassigned. Column m + i is row i's "unassigned".
    let unassigned = (maxc + 1.0) * (n as f64 + 1.0);
    let forbidden = unassigned * (n as f64 + 1.0) * 2.0;
    let cols = m + n;
    let a = |i: usize, j: usize| -> f64 {
        if j < m {
            cost[i].get(j).copied().flatten().unwrap_or(forbidden)
        } else if j - m == i {
            unassigned
        } else {
            forbidden
        }
    };
    // 1-based potentials and matching (p[j]: the row holding column j, 0 = none).
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; cols + 1];
    let mut p = vec![0usize; cols + 1];
    let mut way = vec![0usize; cols + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; cols + 1];
        let mut used = vec![false; cols + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=cols {
                if !used[j] {
                    let cur = a(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=cols {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![None; n];
    for j in 1..=m {
        let i = p[j];
        if i != 0 && cost[i - 1].get(j - 1).copied().flatten().is_some() {
            out[i - 1] = Some(j - 1);
        }
    }
    out
}

/// As [`track_modes`], but the pairs maximise the total MAC over all reference modes at
/// once ([`assign`]) instead of taking the best pair first: a mode is never given to one
/// reference mode when that leaves another without its only match.
pub fn track_modes_global(
    reference: &[Mode],
    current: &[Mode],
    min_mac: f64,
) -> Vec<Option<Track>> {
    let macs: Vec<Vec<f64>> = reference
        .iter()
        .map(|r| {
            current
                .iter()
                .map(|c| mac(&r.dof_shape, &c.dof_shape))
                .collect()
        })
        .collect();
    let cost: Vec<Vec<Option<f64>>> = reference
        .iter()
        .zip(&macs)
        .map(|(r, row)| {
            current
                .iter()
                .zip(row)
                .map(|(c, &m)| {
                    // Ties (equal MAC) by the smaller relative frequency difference.
                    let df = ((c.frequency_hz - r.frequency_hz).abs()
                        / r.frequency_hz.abs().max(1e-9))
                    .min(1.0);
                    (m >= min_mac).then_some(1.0 - m + 1e-9 * df)
                })
                .collect()
        })
        .collect();
    assign(&cost)
        .into_iter()
        .enumerate()
        .map(|(i, j)| {
            j.map(|j| Track {
                index: j,
                mac: macs[i][j],
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mechanism;
    use carvib_model::{FrictionMode, Located};

    #[test]
    fn tracks_modes_through_a_stiffness_change_that_reorders_them() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/biw.toml");
        let sp = carvib_model::SceneParams::open(&path).unwrap();
        let nominal = Mechanism::new(&sp.model_with(&[]).unwrap()).unwrap();
        let m0 = nominal.modes(&nominal.linearize(FrictionMode::Stuck));
        // BiW: first bending (A/B rot y) below first torsion (A/B rot x); 0.4 x the
        // torsion stiffness of A and B moves torsion below bending.
        let e = sp.select("joints.Q.dofs[0].stiffness").unwrap_err();
        assert!(e.message().contains("joints.A.dofs[0].stiffness"), "{e}");
        let d = sp.select("joints.A.dofs[0].stiffness").unwrap();
        let e = sp.select("joints.B.dofs[0].stiffness").unwrap();
        let changed = Mechanism::new(
            &sp.model_with(&[(&d, d.nominal * 0.4), (&e, e.nominal * 0.4)])
                .unwrap(),
        )
        .unwrap();
        let m1 = changed.modes(&changed.linearize(FrictionMode::Stuck));
        let t = track_modes(&m0, &m1, 0.8);
        // The first body mode whose largest strain energy is in A or B about `axis`.
        let idx = |modes: &[Mode], axis: &str| {
            modes
                .iter()
                .position(|m| {
                    let e = &m.strain_energy[0].element;
                    (e.starts_with("A ") || e.starts_with("B ")) && e.ends_with(axis)
                })
                .unwrap()
        };
        let (tor0, ben0) = (idx(&m0, "rot x"), idx(&m0, "rot y"));
        assert!(m0[tor0].frequency_hz > m0[ben0].frequency_hz);
        let tor1 = t[tor0].expect("torsion tracked").index;
        let ben1 = t[ben0].expect("bending tracked").index;
        assert!(
            m1[tor1].frequency_hz < m1[ben1].frequency_hz,
            "order swapped"
        );
        assert!(m1[tor1].strain_energy[0].element.contains("rot x"));
        assert!(m1[ben1].strain_energy[0].element.contains("rot y"));
    }

    #[test]
    fn assignment_is_global_and_independent_of_row_order() {
        // Greedy best-first takes (0,0) = 0.1 and leaves row 1 with column 1 at 0.9;
        // the optimum gives row 0 column 1 and row 1 column 0: 0.2 + 0.2.
        let c = vec![vec![Some(0.1), Some(0.2)], vec![Some(0.2), Some(0.9)]];
        assert_eq!(assign(&c), vec![Some(1), Some(0)]);
        let r: Vec<_> = c.iter().rev().cloned().collect();
        assert_eq!(assign(&r), vec![Some(0), Some(1)]);
        // Forbidden pairs are never taken; as many rows as possible are assigned.
        let c = vec![
            vec![Some(0.0), None, None],
            vec![Some(0.5), Some(0.9), None],
            vec![None, None, None],
        ];
        assert_eq!(assign(&c), vec![Some(0), Some(1), None]);
        // Brute force on random 4 x 5 matrices with holes.
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let c: Vec<Vec<Option<f64>>> = (0..4)
                .map(|_| {
                    (0..5)
                        .map(|_| {
                            let v = rnd();
                            (v > 0.2).then_some(v)
                        })
                        .collect()
                })
                .collect();
            let a = assign(&c);
            let score = |a: &[Option<usize>]| {
                let k = a.iter().flatten().count();
                let s: f64 = a
                    .iter()
                    .enumerate()
                    .filter_map(|(i, j)| j.map(|j| c[i][j].unwrap()))
                    .sum();
                (k, s)
            };
            let (k, s) = score(&a);
            // every injective partial assignment
            let mut best = (0usize, f64::INFINITY);
            fn all(
                i: usize,
                cur: &mut Vec<Option<usize>>,
                c: &[Vec<Option<f64>>],
                best: &mut (usize, f64),
            ) {
                if i == c.len() {
                    let k = cur.iter().flatten().count();
                    let s: f64 = cur
                        .iter()
                        .enumerate()
                        .filter_map(|(i, j)| j.map(|j| c[i][j].unwrap()))
                        .sum();
                    if k > best.0 || (k == best.0 && s < best.1) {
                        *best = (k, s);
                    }
                    return;
                }
                cur.push(None);
                all(i + 1, cur, c, best);
                cur.pop();
                for j in 0..c[i].len() {
                    if c[i][j].is_some() && !cur.contains(&Some(j)) {
                        cur.push(Some(j));
                        all(i + 1, cur, c, best);
                        cur.pop();
                    }
                }
            }
            all(0, &mut Vec::new(), &c, &mut best);
            assert_eq!(k, best.0, "{c:?}");
            assert!((s - best.1).abs() < 1e-12, "{c:?}: {s} vs {}", best.1);
        }
    }
}
