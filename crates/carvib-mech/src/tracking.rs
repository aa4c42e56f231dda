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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mechanism;
    use carvib_model::FrictionMode;

    #[test]
    fn tracks_modes_through_a_stiffness_change_that_reorders_them() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/biw.toml");
        let sp = carvib_model::SceneParams::open(&path).unwrap();
        let nominal = Mechanism::new(&sp.model_with(&[]).unwrap()).unwrap();
        let m0 = nominal.modes(&nominal.linearize(FrictionMode::Stuck));
        // BiW: first bending (A/B rot y) below first torsion (A/B rot x); 0.4 x the
        // torsion stiffness of A and B moves torsion below bending.
        let e = sp.select("joints.Q.dofs[0].stiffness").unwrap_err();
        assert!(e.message.contains("joints.A.dofs[0].stiffness"), "{e}");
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
}
