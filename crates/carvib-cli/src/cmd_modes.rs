use clap::Args;

#[derive(Args)]
pub struct ModesArgs {
    /// Scene or scenario file (TOML).
    pub scene: std::path::PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(_a: ModesArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
