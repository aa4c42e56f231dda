//! The analysis crate's errors are variants a caller can match, with the data in fields
//! (not a formatted string), and their messages are the ones the command line printed before.
use carvib_analysis::{check_writable, Error};

#[test]
fn an_existing_output_is_refused_with_its_path() {
    let p = std::env::temp_dir().join(format!(
        "carvib-analysis-exists-{}.json",
        std::process::id()
    ));
    std::fs::write(&p, b"{}").unwrap();
    let r = check_writable(std::slice::from_ref(&p), false);
    let allowed = check_writable(std::slice::from_ref(&p), true);
    std::fs::remove_file(&p).unwrap();
    match r {
        Err(Error::Exists { path }) => assert_eq!(path, p),
        other => panic!("expected Error::Exists, got {other:?}"),
    }
    let msg = check_writable(std::slice::from_ref(&p), false);
    assert!(msg.is_ok(), "a missing file is writable: {msg:?}");
    assert!(allowed.is_ok(), "--overwrite allows it: {allowed:?}");
    assert_eq!(
        Error::Exists { path: p.clone() }.to_string(),
        format!("{} exists; pass --overwrite to replace it", p.display())
    );
}
