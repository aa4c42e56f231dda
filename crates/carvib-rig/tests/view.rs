//! The 3D view of a run: magnification chosen from the linear model (and what the recording
//! then shows), the world-aligned camera frame, the wall-clock time base, the Foxglove layout
//! written next to the recording — and, where Chromium and the Foxglove harness are
//! installed, fresh opens and seeks of the recording in Foxglove Studio 1.48 with that
//! layout, each screenshot checked for the car's pixels.
use carvib_record::TF_RESOLUTION;
use carvib_rig::{
    frame_parent, nice_factor, run_scenario, view_pose, RigOptions, RunOptions, LAYOUT_FILE,
    MAGNIFIED, STRONG, STRONG_FACTOR, TARGET_DISPLACEMENT_M, TARGET_ROTATION_DEG, VIEW_FRAME,
};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// 2026-12-17T09:33:20.5Z
const START_NS: u64 = 1_797_500_000_500_000_000;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/{name}.toml"))
}

fn run(name: &str, magnification: Option<f64>) -> (carvib_model::Scenario, PathBuf) {
    run_file(&data(name), name, magnification)
}

fn run_file(
    file: &Path,
    name: &str,
    magnification: Option<f64>,
) -> (carvib_model::Scenario, PathBuf) {
    let sc = carvib_model::load_scenario(file).unwrap();
    let out = std::env::temp_dir().join(format!(
        "carvib-view-{}-{name}-{}",
        std::process::id(),
        magnification.is_some()
    ));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        rig: RigOptions {
            threads: 2,
            ..Default::default()
        },
        start_time_ns: Some(START_NS),
        magnification,
        ..Default::default()
    };
    run_scenario(&sc, &out, &opts, &|_| {}).unwrap();
    (sc, out)
}

fn quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q[3], q[0], q[1], q[2]))
}

/// The transform tree of one `/tf` message: every body frame's parent is its kinematic
/// parent (the nearest massive body up its joints, `world` for the root; read from the
/// model here, not from the recording), listed before it; composing the true poses down
/// the tree gives each body's true pose in `world`, which the two drawn frame sets show
/// magnified about the design position: x_shown = cog + k (x − cog), r_shown = r^k with
/// k = m and STRONG_FACTOR·m (wheels on a standing rig do not spin: no twist split).
fn check_tree(sc: &carvib_model::Scenario, f: &carvib_record::FramesAt, m: f64) {
    let model = &sc.model;
    let find = |id: &str| f.poses.iter().position(|(n, _)| n == id);
    let mut world: Vec<Option<(Vector3<f64>, UnitQuaternion<f64>)>> =
        vec![None; model.bodies.len()];
    let mut checked = 0;
    for (i, (id, p)) in f.poses.iter().enumerate() {
        let Some(b) = model.body_index(id) else {
            continue;
        };
        let (x, q) = (Vector3::from(p.translation), quat(p.rotation));
        let pose = match frame_parent(model, b) {
            None => (x, q),
            Some(pb) => {
                let at = find(&model.bodies[pb].name).expect("parent frame recorded");
                assert!(at < i, "{id}: parent listed after the child");
                let (xp, qp) = world[pb].expect("parent composed first");
                (xp + qp * x, qp * q)
            }
        };
        world[b] = Some(pose);
        for (prefix, k) in [(MAGNIFIED, m), (STRONG, STRONG_FACTOR * m)] {
            // The strong set is on `/tf_slow`, in every 4th message only.
            let Some(at) = find(&format!("{prefix}{id}")) else {
                assert_eq!(
                    prefix, STRONG,
                    "{prefix}{id}: a drawn frame in every message"
                );
                continue;
            };
            let s = &f.poses[at].1;
            let cog = model.bodies[b].cog;
            let want = cog + k * (pose.0 - cog);
            let got = Vector3::from(s.translation);
            // Every pose is on the 2^-30 grid (half a step off): composed down a tree of
            // at most 4 levels with lever arms below 3 m, the true pose is within
            // ~30 steps, and magnified k times.
            let tol = 50.0 * TF_RESOLUTION * (1.0 + k);
            assert!((got - want).norm() < tol, "{prefix}{id}: {got} vs {want}");
            let r = UnitQuaternion::from_scaled_axis(pose.1.scaled_axis() * k);
            assert!(r.angle_to(&quat(s.rotation)) < tol, "{prefix}{id} rotation");
        }
        checked += 1;
    }
    let massive = model.bodies.iter().filter(|b| !b.massless).count();
    assert_eq!(checked, massive, "a true frame per massive body");
}

fn angle_deg(q: [f64; 4]) -> f64 {
    2.0 * q[3].abs().min(1.0).acos().to_degrees()
}

#[test]
fn nice_factors() {
    for (raw, want) in [
        (0.3, 1.0),
        (1.0, 1.0),
        (84.2, 80.0),
        (117.0, 100.0),
        (199.99, 100.0),
        (200.0, 200.0),
        (9.99e4, 9e4),
        (f64::INFINITY, 1.0),
        (f64::NAN, 1.0),
    ] {
        assert_eq!(nice_factor(raw), want, "{raw}");
    }
}

/// What one recording shows: the largest displayed rotation of a drawn body (wheels left
/// out: their spin about the axle does not show on a cylinder; frames without a shape, the
/// struts, are not drawn) and CoG displacement, the view frame, the time base.
fn check_recording(sc: &carvib_model::Scenario, out: &Path) -> (f64, f64, f64) {
    let rec = carvib_record::read_recording(&out.join("recording.mcap"), None).unwrap();
    let m: f64 = rec.metadata["carvib"]["magnification"].parse().unwrap();
    assert_eq!(rec.log_time_offset_ns(), START_NS);
    assert_eq!(
        rec.metadata["carvib.time"]["start_time"],
        "2026-12-17T09:33:20.500Z"
    );
    let frames = carvib_record::read_frames(&out.join("recording.mcap")).unwrap();
    let vp = view_pose(&sc.model);
    let dt_ns = (sc.model.simulation.dt * 1e9).round() as u64;
    assert_eq!(frames[0].log_time_ns, START_NS + dt_ns, "first pose at dt");
    let (mut rot, mut disp) = (0.0f64, 0.0f64);
    let mut views = 0;
    for f in &frames {
        // `view` stands still: on `/tf_slow`, last in every 4th message.
        if let Some((_, v)) = f.poses.iter().find(|(id, _)| id == VIEW_FRAME) {
            assert_eq!(f.poses.last().unwrap().0, VIEW_FRAME);
            assert_eq!(v.rotation, [0.0, 0.0, 0.0, 1.0], "the view frame is level");
            let still = vp.translation.map(carvib_record::tf_round);
            assert_eq!(v.translation, still, "the view frame stands still");
            views += 1;
        }
        check_tree(sc, f, m);
        // What is drawn: the magnified frames of the bodies with a shape.
        for (id, p) in &f.poses {
            let Some(b) = id
                .strip_prefix(MAGNIFIED)
                .and_then(|n| sc.model.body_index(n))
            else {
                continue;
            };
            let body = &sc.model.bodies[b];
            if body.name.starts_with("wheel") || body.shape.is_none() {
                continue;
            }
            rot = rot.max(angle_deg(p.rotation));
            let dd = (0..3)
                .map(|i| (p.translation[i] - body.cog[i]).powi(2))
                .sum::<f64>();
            disp = disp.max(dd.sqrt());
        }
    }
    assert_eq!(views, frames.len().div_ceil(4), "view at the slow rate");
    eprintln!("{}: ×{m}, shown {rot:.2}° and {disp:.3} m", sc.name);
    // The view frame is on the ground under the car.
    assert!(vp.translation[2].abs() < 0.05, "{:?}", vp.translation);
    (m, rot, disp)
}

/// The layout names only recorded topics, follows the view frame and puts units in labels.
fn check_layout(out: &Path, rec_topics: &[String], must: &[&str]) {
    let text = std::fs::read_to_string(out.join(LAYOUT_FILE)).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cfg = v["configById"].as_object().unwrap();
    let three = &cfg["3D!carvib"];
    assert_eq!(three["followTf"], VIEW_FRAME);
    assert_eq!(three["topics"]["/vehicle/scene"]["visible"], true);
    let mut named = Vec::new();
    for (id, p) in cfg {
        if !id.starts_with("Plot!") {
            continue;
        }
        assert_ne!(
            p["legendDisplay"], "floating",
            "{id}: legend over the traces"
        );
        let title = p["foxglovePanelTitle"].as_str().unwrap();
        assert!(title.contains('['), "{id}: title without unit: {title}");
        for s in p["paths"].as_array().unwrap() {
            let path = s["value"].as_str().unwrap();
            // Grouped channels: `/accel/x` is plotted as `/accel.x`, its envelope as
            // `/accel/envelope.x_min` and `…_max`.
            let topic = rec_topics
                .iter()
                .find(|t| {
                    carvib_record::plot_path(t) == path
                        || carvib_record::envelope_paths(t).contains(&path.to_string())
                })
                .unwrap_or_else(|| panic!("{id}: {path} is not a recorded channel"));
            assert!(
                s["label"].as_str().unwrap().contains('['),
                "{path}: no unit"
            );
            named.push(topic.to_string());
        }
    }
    for m in must {
        assert!(named.iter().any(|t| t == m), "layout lacks {m}");
    }
}

#[test]
fn shaker_view_magnification_camera_frame_layout() {
    let (sc, out) = run("shaker_short", None);
    let (m, rot, disp) = check_recording(&sc, &out);
    // Chosen from the linear prediction: the displayed motion is readable (the larger of
    // rotation / target and displacement / target between 0.4 and 1.6: the rounding of the
    // factor down to one digit makes it smaller than 1, friction and the other
    // nonlinearities of the run larger — up to 1.45 on the short hydropuls run).
    let fill = (rot / TARGET_ROTATION_DEG).max(disp / TARGET_DISPLACEMENT_M);
    assert!((0.4..1.6).contains(&fill), "×{m}: {rot}°, {disp} m");
    assert!(m > 10.0 && m < 20000.0, "×{m}");
    let rec = carvib_record::read_recording(&out.join("recording.mcap"), None).unwrap();
    let topics: Vec<String> = rec.channels.iter().map(|c| c.topic.clone()).collect();
    check_layout(
        &out,
        &topics,
        &["/accel/body_front_right", "/excitation/shaker_force"],
    );
    check_force_arrow(&sc, &out, &rec);
    foxglove_check_with(&out, "shaker", 300, 2, "0.7,0.2,0.95");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn hydropuls_view_and_given_magnification() {
    let (sc, out) = run("hydropuls_short", None);
    let (m, rot, disp) = check_recording(&sc, &out);
    let fill = (rot / TARGET_ROTATION_DEG).max(disp / TARGET_DISPLACEMENT_M);
    assert!((0.4..1.6).contains(&fill), "×{m}: {rot}°, {disp} m");
    let rec = carvib_record::read_recording(&out.join("recording.mcap"), None).unwrap();
    let topics: Vec<String> = rec.channels.iter().map(|c| c.topic.clone()).collect();
    let posts: Vec<&str> = topics
        .iter()
        .filter(|t| t.ends_with("_displacement"))
        .map(|t| t.as_str())
        .collect();
    assert!(!posts.is_empty());
    check_layout(&out, &topics, &posts);
    check_posts(&sc, &out, &rec, m);
    foxglove_check(&out, "hydropuls", true);
    // The stronger view selected (its scene ticked, the main one not): car and posts drawn.
    let layout = out.join(LAYOUT_FILE);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&layout).unwrap()).unwrap();
    let topics = &mut v["configById"]["3D!carvib"]["topics"];
    assert_eq!(topics[carvib_rig::STRONG_SCENE_TOPIC]["visible"], false);
    topics[carvib_rig::STRONG_SCENE_TOPIC]["visible"] = true.into();
    topics["/vehicle/scene"]["visible"] = false.into();
    std::fs::write(&layout, v.to_string()).unwrap();
    foxglove_check_with(&out, "hydropuls_strong", 300, 1, "0.5");
    // --magnification overrides; the poses scale with it.
    let (_, out2) = run("hydropuls_short", Some(2.0 * m));
    let (m2, rot2, _) = check_recording(&sc, &out2);
    assert_eq!(m2, 2.0 * m);
    assert!((rot2 / rot - 2.0).abs() < 0.02, "{rot} -> {rot2}");
    for d in [out, out2] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// The four-post road rig: the posts drawn and moving in every open and seek.
#[test]
fn four_post_road_view_shows_the_posts() {
    let (sc, out) = run("four_post_road_short", None);
    let (m, rot, disp) = check_recording(&sc, &out);
    eprintln!("four-post road: ×{m}, shown {rot:.2}° and {disp:.3} m");
    foxglove_check_with(&out, "four_post_road", 300, 1, "0.5,0.9");
    let _ = std::fs::remove_dir_all(&out);
}

/// The drive over the 20 mm cleat: the road is a few meshes (the scene message a few kB,
/// not 88 kB of tiles), the obstacle's part in the rig colour, at the cleat's place (16 m
/// ahead of the front axle's start) and as high as the magnified effective road there;
/// in Foxglove the car is there on every open and seek, and the obstacle is seen when the
/// car is at it.
#[test]
fn drive_view_draws_the_road_and_the_cleat() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/drive_cleat.toml");
    let (sc, out) = run_file(&file, "drive_cleat", None);
    let path = out.join("recording.mcap");
    let rec = carvib_record::read_recording(&path, None).unwrap();
    let m: f64 = rec.metadata["carvib"]["magnification"].parse().unwrap();
    let scenes = json_messages(&path, "/vehicle/scene");
    let size = serde_json::to_vec(&scenes[0].1).unwrap().len();
    eprintln!("drive scene message: {size} bytes, ×{m}");
    assert!(size < 20_000, "{size} bytes");
    let orange = |c: &serde_json::Value| c["r"] == 0.85 && c["g"] == 0.55;
    let world = scenes[0].1["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["frame_id"] == "world")
        .expect("the road in world");
    let obstacle: Vec<&serde_json::Value> = world["triangles"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| orange(&t["color"]))
        .collect();
    assert_eq!(obstacle.len(), 2, "the obstacle on both tracks");
    let x_front = sc.model.bodies[sc.model.body_index("wheel_fl").unwrap()]
        .cog
        .x;
    let ground = view_pose(&sc.model).translation[2];
    // The effective (footprint-averaged) cleat: 20 mm over about 0.15 m, 2.6 mm high.
    let road = rec.channel("/tyre/fl/road_height").unwrap();
    let peak = road.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for t in &obstacle {
        let pts = t["points"].as_array().unwrap();
        let xs: Vec<f64> = pts.iter().map(|p| p["x"].as_f64().unwrap()).collect();
        let top = pts
            .iter()
            .map(|p| p["z"].as_f64().unwrap())
            .fold(f64::MIN, f64::max);
        let mid = 0.5
            * (xs.iter().cloned().fold(f64::MAX, f64::min)
                + xs.iter().cloned().fold(f64::MIN, f64::max));
        assert!(
            (mid - (x_front - 16.01)).abs() < 0.15,
            "obstacle at x = {mid}"
        );
        assert!(
            (top - ground - m * peak).abs() < 0.05 * m * peak + 2e-3,
            "obstacle top {} m above ground, recorded effective peak {peak} ×{m}",
            top - ground
        );
    }
    let shots = foxglove_check_with(&out, "drive_cleat", 0, 1, "0.47,0.5,0.9");
    if !shots.is_empty() {
        // At the cleat (front axle there at 2.9 s of 6 s) the orange obstacle is seen.
        let at: Vec<u64> = shots[1..3]
            .iter()
            .map(|r| r["rig_px"].as_u64().unwrap())
            .collect();
        assert!(
            at.iter().any(|&p| p >= 30),
            "no obstacle seen at the cleat: {at:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// Fresh opens and seeks in Foxglove Studio 1.48 (headless Chromium): the car is drawn in
/// every screenshot. Runs where `/usr/bin/chromium` and the harness of
/// shared/tools/foxglove-render/ (`/tmp/fxharness`, installed by its render.sh) exist;
/// otherwise says so and returns.
fn foxglove_check(out: &Path, name: &str, with_posts: bool) {
    foxglove_check_with(
        out,
        name,
        if with_posts { 300 } else { 0 },
        2,
        "0.7,0.2,0.95",
    );
}

/// [`foxglove_check`] with `opens` fresh opens (the first followed by the `seeks`) and
/// at least `rig_px` pixels of the rig's orange (posts, shaker, a drive's obstacle) in
/// each screenshot. `CARVIB_FOXGLOVE_SHOTS=<dir>` keeps the screenshots there.
fn foxglove_check_with(
    out: &Path,
    name: &str,
    rig_px: u64,
    opens: usize,
    seeks: &str,
) -> Vec<serde_json::Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/view/foxglove_check.sh");
    // FOXGLOVE_RENDER names the tool elsewhere (a worktree not beside `shared/`).
    let tool = std::env::var_os("FOXGLOVE_RENDER")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/tools/foxglove-render")
        });
    let needs = [
        PathBuf::from("/usr/bin/chromium"),
        PathBuf::from("/tmp/fxharness/studio-base/assets/index.js"),
        PathBuf::from("/tmp/fxharness/node_modules/puppeteer-core"),
        tool.join("index.html"),
    ];
    if let Some(missing) = needs.iter().find(|p| !p.exists()) {
        eprintln!(
            "foxglove check of {name} skipped: {} missing (run shared/tools/foxglove-render/render.sh once)",
            missing.display()
        );
        return Vec::new();
    }
    let shots = out.join("foxglove");
    // Two fresh opens (the first with three seeks) and one open at a time (a deep link).
    let at = carvib_record::format_rfc3339(START_NS + 1_500_000_000);
    let o = std::process::Command::new("bash")
        .arg(&script)
        .arg(out.join("recording.mcap"))
        .arg(out.join(LAYOUT_FILE))
        .arg(&shots)
        .arg(opens.to_string())
        .arg(seeks)
        .arg(&at)
        .env("FOXGLOVE_RENDER", &tool)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    eprintln!("{text}{}", String::from_utf8_lossy(&o.stderr));
    let results: Vec<serde_json::Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let want = opens + seeks.split(',').count() + 1;
    assert_eq!(results.len(), want, "{name}: expected {want} screenshots");
    for r in &results {
        assert_eq!(r["car"], true, "{name}: no car in {r}");
        // The rig (orange: posts, shaker, obstacle) is drawn too.
        assert!(
            r["rig_px"].as_u64().unwrap() >= rig_px,
            "{name}: no rig in {r}"
        );
    }
    if let Some(keep) = std::env::var_os("CARVIB_FOXGLOVE_SHOTS") {
        let keep = PathBuf::from(keep).join(name);
        std::fs::create_dir_all(&keep).unwrap();
        for e in std::fs::read_dir(&shots).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), keep.join(e.file_name())).unwrap();
        }
    }
    results
}

/// The posts in the 3D view: a frame `post_<tyre>` under each moving tyre, its top at the
/// ground plus the magnified recorded post displacement at the same time.
fn check_posts(sc: &carvib_model::Scenario, out: &Path, rec: &carvib_record::Recording, m: f64) {
    let frames = carvib_record::read_frames(&out.join("recording.mcap")).unwrap();
    let ground = view_pose(&sc.model).translation[2];
    let t0 = frames[0].log_time_ns;
    let mut checked = 0;
    for tyre in ["rl", "rr"] {
        let c = rec
            .channel(&format!("/excitation/post_{tyre}_displacement"))
            .unwrap();
        let wheel = sc
            .model
            .tyres
            .iter()
            .find(|t| t.name == tyre)
            .unwrap()
            .wheel;
        let cog = sc.model.bodies[wheel].cog;
        let peak = c.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for f in frames.iter().step_by(7) {
            let t = (f.log_time_ns - t0) as f64 * 1e-9;
            let i = c.times.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
            // True on `post_<tyre>`, magnified on the drawn frames.
            for (prefix, k) in [("", 1.0), (MAGNIFIED, m), (STRONG, STRONG_FACTOR * m)] {
                let post = f
                    .poses
                    .iter()
                    .find(|(id, _)| *id == format!("{prefix}post_{tyre}"));
                let Some((_, p)) = post else {
                    // The strong set is in every 4th message only (`/tf_slow`).
                    assert_eq!(prefix, STRONG, "no post frame {prefix}post_{tyre}");
                    continue;
                };
                let xy = [cog.x, cog.y].map(carvib_record::tf_round);
                assert_eq!([p.translation[0], p.translation[1]], xy);
                let want = ground + k * c.values[i];
                // On the 2^-30 grid: within half a step.
                assert!(
                    (p.translation[2] - want).abs() <= 0.5 * TF_RESOLUTION * (1.0 + 1e-9),
                    "post {prefix}{tyre} at {t} s: {} against {want}",
                    p.translation[2]
                );
            }
            checked += 1;
        }
        // Drawn moving: the magnified stroke is visible.
        assert!(m * peak > 5e-3, "post {tyre}: ±{} m on screen", m * peak);
    }
    assert!(checked > 100);
}

/// JSON messages of `topic`: (log time − start [ns], message).
fn json_messages(path: &Path, topic: &str) -> Vec<(u64, serde_json::Value)> {
    let data = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&data)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| {
            (
                m.log_time - START_NS,
                serde_json::from_slice(&m.data).unwrap(),
            )
        })
        .collect()
}

/// The shaker's force arrow: one per `/tf` message, on the drawn front body, below the
/// force point (head there when pushing up, tail there when pulling down), its length
/// 1 cm/N (the shaker's 49 N RMS drawn 0.5 m: 10.2 mm/N, rounded down to 1-2-5) ×
/// |recorded force| at the same time, pointing up (the shaker's axis) when the force is
/// positive, down when negative.
fn check_force_arrow(sc: &carvib_model::Scenario, out: &Path, rec: &carvib_record::Recording) {
    let cog = sc.model.bodies[sc.model.body_index("front_body").unwrap()].cog;
    let path = out.join("recording.mcap");
    let arrows = json_messages(&path, carvib_rig::FORCE_ARROW_TOPIC);
    // `/tf` is protobuf: its messages' times, sizes and transform counts.
    let data = std::fs::read(&path).unwrap();
    let tf: Vec<(u64, usize, usize)> = mcap::MessageStream::new(&data)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/tf")
        .map(|m| {
            let n = carvib_record::proto::decode_frame_transforms(&m.data)
                .unwrap()
                .len();
            (m.log_time - START_NS, m.data.len(), n)
        })
        .collect();
    assert_eq!(arrows.len(), tf.len(), "an arrow with every /tf message");
    let bytes = |v: &serde_json::Value| serde_json::to_vec(v).unwrap().len();
    let scene = json_messages(&path, "/vehicle/scene");
    eprintln!(
        "shaker: /tf {} B ({} transforms, protobuf), scene {} B, arrow {} B a message (JSON)",
        tf[0].1,
        tf[0].2,
        bytes(&scene[0].1),
        bytes(&arrows[0].1)
    );
    let force = rec.channel("/excitation/shaker_force").unwrap();
    let (mut checked, mut longest) = (0, 0.0f64);
    // Channel times count from the first sample, at the first `/tf` message.
    let t0 = tf[0].0;
    for (t, v) in &arrows {
        let e = &v["entities"][0];
        assert_eq!(e["frame_id"], format!("{MAGNIFIED}front_body"));
        let i = force
            .times
            .iter()
            .position(|&x| (x - (*t - t0) as f64 * 1e-9).abs() < 1e-9)
            .expect("a force sample at the arrow's time");
        let f = force.values[i];
        let Some(a) = e["arrows"].as_array().unwrap().first() else {
            assert_eq!(f, 0.0);
            continue;
        };
        let len = a["shaft_length"].as_f64().unwrap() + a["head_length"].as_f64().unwrap();
        assert!(
            (len - 1e-2 * f.abs()).abs() < 1e-12,
            "at {t}: {len} m for {f} N"
        );
        // The pose turns +x onto the arrow's direction.
        let o = &a["pose"]["orientation"];
        let q = quat(["x", "y", "z", "w"].map(|k| o[k].as_f64().unwrap()));
        let dir = q * Vector3::x();
        let want = Vector3::z() * f.signum();
        assert!((dir - want).norm() < 1e-12, "at {t}: {dir} for {f} N");
        // Tail at the force point (front-right corner) in the front body's frame.
        let p = &a["pose"]["position"];
        let at = ["x", "y", "z"].map(|k| p[k].as_f64().unwrap());
        // Below the point (the shaker's side): the head there when pushing up.
        let below = if f > 0.0 { len } else { 0.0 };
        let want = [-0.823 - cog.x, 0.8905 - cog.y, 0.52 - cog.z - below];
        assert!((0..3).all(|i| (at[i] - want[i]).abs() < 1e-12), "{at:?}");
        longest = longest.max(len);
        checked += 1;
    }
    assert!(
        checked > 100 && longest > 0.5,
        "{checked} arrows, longest {longest} m"
    );
}
