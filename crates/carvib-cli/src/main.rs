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
    /// FRFs from a recording, or (--linear) from the linearised model of a scenario.
    Frf(cmd_frf::FrfArgs),
    /// Tyre property file: key data, forces, plots.
    Tyre(cmd_tyre::TyreArgs),
    /// Export a recording (WAV).
    #[command(subcommand)]
    Export(cmd_export::ExportCmd),
}

mod analysis;
mod cmd_export;
mod cmd_frf;
mod cmd_modes;
mod cmd_tyre;
mod run;

fn main() {
    // Behave like a Unix tool when the output pipe closes (`carvib modes ... | head`).
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run::run(a),
        Command::Modes(a) => cmd_modes::run(a),
        Command::Frf(a) => cmd_frf::run(a),
        Command::Tyre(a) => cmd_tyre::run(a),
        Command::Export(c) => cmd_export::run(c),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
