//! `carvib`: the command-line tool.
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "carvib", version, about = "Full-vehicle vibration (NVH / ride) simulator")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Linear modal analysis of a model about its static equilibrium.
    Modes(cmd_modes::ModesArgs),
}

mod cmd_modes;

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Modes(a) => cmd_modes::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
