//! `surfgrasp model build TARGET -o target.model`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use surfgrasp::model::TargetModel;

use surfgrasp_cli::args::SurfArgs;
use surfgrasp_cli::locator_args::parse_size;

#[derive(Subcommand)]
pub enum ModelCommand {
    /// Build a target model from an image and save it
    Build(BuildArgs),
}

#[derive(Args)]
pub struct BuildArgs {
    /// Target image
    pub target: PathBuf,
    /// Output model file
    #[arg(short, long)]
    pub output: PathBuf,
    /// Physical size of the target face, WIDTHxHEIGHT in metres (for pose estimation)
    #[arg(long, value_name = "WxH")]
    pub target_size: Option<String>,
    /// The target's name in `locate`'s outputs (default there: the model file's stem)
    #[arg(long)]
    pub name: Option<String>,
    #[command(flatten)]
    pub surf: SurfArgs,
}

pub fn run(c: ModelCommand) -> Result<()> {
    match c {
        ModelCommand::Build(a) => {
            let img = surfgrasp::image_io::load_gray(&a.target)?;
            let mut m =
                TargetModel::build(&img, &a.surf.params(), &a.target.display().to_string())?;
            if let Some(s) = &a.target_size {
                m.target_size_m = Some(parse_size(s)?);
            }
            if let Some(name) = &a.name {
                surfgrasp::model::check_name(name)
                    .map_err(|why| anyhow::anyhow!("--name {name:?}: {why}"))?;
                m.name = Some(name.clone());
            }
            m.save(&a.output)?;
            println!(
                "{}: {} features of a {}x{} target",
                a.output.display(),
                m.features.len(),
                m.width,
                m.height
            );
            Ok(())
        }
    }
}
