//! Scene errors are variants a caller can match, with the data in fields and the place as a
//! `Location`; the printed message is the one the command line shows.

use carvib_model::{load_model, Located, Location, ModelError};
use std::path::PathBuf;

const SCENE: &str = r#"
[bodies.a]
mass = 10.0
inertia = [1.0, 1.0, 1.0]
cog = [0.0, 0.0, 0.5]

[joints.j1]
parent = "ground"
child = "a"
at = [0.0, 0.0, 0.5]
dofs = [{ trans = "z", stiffness = 1.0e4, damping = 10.0 }]
"#;

/// The error of `SCENE` with `from` replaced by `to`, and the file it was written to.
fn error_of(dir: &std::path::Path, name: &str, from: &str, to: &str) -> (ModelError, PathBuf) {
    assert!(SCENE.contains(from), "{from}");
    let p = dir.join(name);
    std::fs::write(&p, SCENE.replace(from, to)).unwrap();
    (load_model(&p).expect_err("must fail"), p)
}

#[test]
fn scene_errors_are_typed_and_located() {
    let dir = std::env::temp_dir().join(format!("carvib-typed-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    // A mass beyond the plausible range: the range and the value in fields.
    let (e, p) = error_of(&dir, "heavy.toml", "mass = 10.0", "mass = 1e9");
    match &e {
        ModelError::OutOfRange {
            at,
            value,
            min,
            max,
            ..
        } => {
            assert_eq!(at, &Location::file(&p).at_line(3).at_key("bodies.a.mass"));
            assert_eq!(*value, 1e9);
            assert!(*min > 0.0 && *max < 1e9, "{min} {max}");
        }
        other => panic!("expected OutOfRange, found {other:?}"),
    }
    assert_eq!(
        e.to_string(),
        format!("{}:3: `bodies.a.mass`: {}", p.display(), e.message())
    );
    assert!(e.message().contains("is not a plausible mass [kg]"), "{e}");

    // An axis name that is none: what was found.
    let (e, _) = error_of(&dir, "axis.toml", "trans = \"z\"", "trans = \"up\"");
    match &e {
        ModelError::BadAxis { at, found } => {
            assert_eq!(found, "up");
            assert_eq!(at.key.as_deref(), Some("joints.j1.dofs[0].trans"));
            assert_eq!(e.line(), Some(11));
        }
        other => panic!("expected BadAxis, found {other:?}"),
    }

    // A key the format does not have: serde's message, no key of ours.
    let (e, p) = error_of(&dir, "typo.toml", "mass = 10.0", "mas = 10.0");
    assert!(
        matches!(&e, ModelError::Syntax { why, .. } if why.contains("mas")),
        "{e:?}"
    );
    assert_eq!((e.file(), e.key()), (Some(p.as_path()), ""));

    // A one-off rule of the format: the rule's sentence at its key.
    let (e, _) = error_of(&dir, "self.toml", "parent = \"ground\"", "parent = \"a\"");
    assert!(
        matches!(&e, ModelError::Rule { rule, .. } if rule == "parent and child are the same body"),
        "{e:?}"
    );
    assert_eq!(e.key(), "joints.j1");

    // A missing file.
    let e = load_model(&dir.join("absent.toml")).expect_err("must fail");
    assert!(matches!(e, ModelError::Read { .. }), "{e:?}");

    std::fs::remove_dir_all(&dir).unwrap();
}
