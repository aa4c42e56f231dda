//! `carvib`: the command-line tool.
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "carvib",
    version,
    about = "Full-vehicle vibration (NVH / ride) simulator"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario end to end: simulate, record (MCAP), FRFs, resonances, report.
    Run(run::RunArgs),
    /// Linear modal analysis of a model about its static equilibrium.
    Modes(cmd_modes::ModesArgs),
    Check(cmd_check::CheckArgs),
    /// FRFs from a recording, or (--linear) from the linearised model of a scenario.
    Frf(cmd_frf::FrfArgs),
    /// Tyre property file: key data, forces, plots.
    Tyre(cmd_tyre::TyreArgs),
    /// Export a recording (WAV).
    #[command(subcommand)]
    Export(cmd_export::ExportCmd),
    /// Test–model correlation: measured FRFs (UFF 58/58b, CSV) against the model; mode pairs, MAC, tables, overlays.
    Compare(cmd_compare::CompareArgs),
    /// Sensitivities of every mode's frequency and damping to the scene's parameters.
    Sensitivity(cmd_sensitivity::SensitivityArgs),
    /// Model updating: fit scene parameters to measured modes or FRFs (update.toml).
    Update(cmd_update::UpdateArgs),
    /// Parameter study (DOE / Monte Carlo) over a scene's keys; `study collect` merges shards.
    Study(cmd_study::StudyArgs),
}

mod cmd_check;
mod cmd_compare;
mod cmd_export;
mod cmd_frf;
mod cmd_hbm;
mod cmd_modes;
mod cmd_sensitivity;
mod cmd_study;
mod cmd_tyre;
mod cmd_update;
mod ranges;
mod run;

fn main() {
    carvib_record::interrupt::default_sigpipe();
    let cli = Cli::parse();
    // Ctrl-C or SIGTERM: the command stops at its next check and leaves the output folder
    // as it was (outputs are staged and renamed into place at the end,
    // carvib_record::output: the staged files, the `.partial` recording among them, go with
    // the staging folder, and a folder the command created goes too) and says so; a second
    // signal kills at once, except while the renames run.
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    carvib_record::interrupt::install(cancel.clone());
    let result = match cli.command {
        Command::Run(a) => run::run(a, cancel),
        Command::Modes(a) => cmd_modes::run(a),
        Command::Check(a) => cmd_check::run(a),
        Command::Frf(a) => cmd_frf::run(a),
        Command::Tyre(a) => cmd_tyre::run(a),
        Command::Export(c) => cmd_export::run(c),
        Command::Compare(a) => cmd_compare::run(a),
        Command::Sensitivity(a) => cmd_sensitivity::run(a),
        Command::Update(a) => cmd_update::run(a),
        Command::Study(a) => cmd_study::run(a, cancel),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
