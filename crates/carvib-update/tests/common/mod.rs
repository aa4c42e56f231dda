//! Shared by the update tests.

fn sel(s: &[&str]) -> Vec<String> {
    s.iter().map(|s| s.to_string()).collect()
}

/// The six vehicle parameters of issue 13 (tied groups by lists and wildcards).
#[allow(dead_code)]
pub fn vehicle_params() -> Vec<Vec<String>> {
    vec![
        sel(&["joints.top_mount_*.dofs[0].stiffness"]),
        sel(&[
            "joints.engine_mount_right.dofs[0].stiffness",
            "springs.engine_mount_left_z.stiffness",
        ]),
        sel(&[
            "joints.engine_mount_right.dofs[2].stiffness",
            "springs.engine_mount_left_rot_y.stiffness",
        ]),
        sel(&["joints.D.dofs[0].stiffness", "joints.E.dofs[0].stiffness"]),
        sel(&["joints.F.dofs[1].stiffness"]),
        sel(&["springs.anti_roll_bar_*.stiffness"]),
    ]
}

/// Their factors in the synthetic truth.
#[allow(dead_code)]
pub const VEHICLE_TRUTH: [f64; 6] = [1.2, 0.85, 1.15, 0.8, 1.2, 0.8];
