//! The update file's errors are variants a caller can match, with the place (file, line,
//! key) as data, and read as `file:line: `key`: …` (issue 25).
use carvib_model::Located;
use carvib_update::{Error, UpdateSpec};
use std::path::Path;

const BASE: &str = "scene = \"shaker.toml\"\n\
[[parameter]]\n\
select = \"joints.D.dofs[0].stiffness\"\n\
bounds = [1.0e5, 4.0e6]\n\
[[modes.target]]\n\
frequency = 12.0\n";

fn parse(edit: (&str, &str)) -> Error {
    assert!(BASE.contains(edit.0), "the test's edit applies: {}", edit.0);
    let text = BASE.replacen(edit.0, edit.1, 1);
    UpdateSpec::parse(Path::new("u.toml"), &text).expect_err(&text)
}

#[test]
fn the_base_file_parses() {
    let s = UpdateSpec::parse(Path::new("u.toml"), BASE).unwrap();
    assert_eq!(s.parameters[0].bounds, Some((1.0e5, 4.0e6)));
}

#[test]
fn a_value_out_of_range_names_line_key_value_and_rule() {
    let e = parse(("[[parameter]]", "min_mac = 1.5\n[[parameter]]"));
    let Error::Expected {
        at,
        found,
        expected,
    } = &e
    else {
        panic!("{e:?}")
    };
    assert_eq!((at.line, at.key.as_deref()), (Some(2), Some("min_mac")));
    assert_eq!(
        (found.as_str(), expected.as_str()),
        ("1.5", "0 ≤ min_mac < 1")
    );
    assert_eq!(e.location(), Some(at));
    assert_eq!(
        e.to_string(),
        "u.toml:2: `min_mac`: 1.5: expected 0 ≤ min_mac < 1"
    );
}

#[test]
fn a_list_of_three_bounds_is_a_count_error_at_the_bounds_line() {
    let e = parse(("bounds = [1.0e5, 4.0e6]", "bounds = [1.0e5, 4.0e6, 5.0e6]"));
    assert!(
        matches!(&e, Error::Count { at, count: 3, .. }
            if at.line == Some(4) && at.key.as_deref() == Some("parameter[0].bounds")),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .ends_with("3 values, expected two: [low, high]"),
        "{e}"
    );
}

#[test]
fn a_prior_outside_the_bounds_carries_the_numbers() {
    let e = parse((
        "bounds = [1.0e5, 4.0e6]",
        "bounds = [1.0e5, 4.0e6]\nprior = 5.0e6",
    ));
    let Error::OutsideBounds {
        at, value, lo, hi, ..
    } = &e
    else {
        panic!("{e:?}")
    };
    assert_eq!((*value, *lo, *hi), (5.0e6, 1.0e5, 4.0e6));
    assert_eq!(at.line, Some(5));
}

#[test]
fn a_shape_of_zeros_and_a_non_number_are_told_apart() {
    let e = parse(("frequency = 12.0", "frequency = 12.0\nshape = { a = 0.0 }"));
    assert!(
        matches!(&e, Error::UnusableShape { why, .. } if why.contains("zero")),
        "{e:?}"
    );
    let e = parse(("frequency = 12.0", "frequency = 12.0\nshape = { a = true }"));
    assert!(
        matches!(&e, Error::NotANumber { at, found }
            if found == "true" && at.key.as_deref() == Some("modes.target[0].shape.a")),
        "{e:?}"
    );
}

#[test]
fn no_parameter_is_missing_not_a_string() {
    let text = "scene = \"s.toml\"\n[[modes.target]]\nfrequency = 12.0\n";
    let e = UpdateSpec::parse(Path::new("u.toml"), text).unwrap_err();
    assert!(
        matches!(&e, Error::Missing { at, .. } if at.key.as_deref() == Some("parameter")),
        "{e:?}"
    );
}
