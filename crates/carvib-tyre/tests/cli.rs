//! Compiles and exercises crates/carvib-cli/src/cmd_tyre.rs (the `carvib tyre` subcommand)
//! from here until it is wired into the CLI binary.
#[path = "../../carvib-cli/src/cmd_tyre.rs"]
#[allow(dead_code)]
mod cmd_tyre;

use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    a: cmd_tyre::TyreArgs,
}

fn ours() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tyres/205_55R16.tir"
    )
    .to_string()
}

#[test]
fn args_parse_and_run() {
    let cli = Cli::parse_from([
        "tyre",
        &ours(),
        "--fz",
        "3500",
        "--kappa",
        "-0.05",
        "--alpha",
        "-2",
        "--degrees",
    ]);
    assert_eq!(cli.a.kappa, -0.05);
    assert_eq!(cli.a.alpha, -2.0);
    cmd_tyre::run(cli.a.clone()).unwrap();
    let mut j = cli.a;
    j.json = true;
    cmd_tyre::run(j).unwrap();
}

#[test]
fn plots_written() {
    // CARVIB_TYRE_PLOT_DIR=... keeps the plots for a look
    let keep = std::env::var_os("CARVIB_TYRE_PLOT_DIR");
    let dir = match &keep {
        Some(d) => std::path::PathBuf::from(d),
        None => std::env::temp_dir().join(format!("carvib-tyre-plot-{}", std::process::id())),
    };
    let (t, _) = carvib_tyre::TyreModel::from_tir_file(ours()).unwrap();
    let files = cmd_tyre::write_plots(&t, &dir).unwrap();
    assert_eq!(files.len(), 6);
    for f in &files {
        let len = std::fs::metadata(f).unwrap().len();
        assert!(len > 1000, "{} is {len} bytes", f.display());
    }
    let svg = std::fs::read_to_string(dir.join("fy_alpha.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Fz = 4000 N"));
    let png = std::fs::read(dir.join("fy_alpha.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    if keep.is_none() {
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[test]
fn bad_file_is_an_error() {
    let cli = Cli::parse_from(["tyre", "/nonexistent.tir"]);
    let e = cmd_tyre::run(cli.a).unwrap_err();
    assert!(format!("{e:#}").contains("/nonexistent.tir"));
}
