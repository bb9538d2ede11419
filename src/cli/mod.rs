//! The command line: the only code that knows clap. Each command's arguments are parsed and
//! checked here into the plain config struct the library takes (`RenderConfig`, `BenchConfig`, …),
//! so a bad value is refused before any work starts, naming the flag.

mod bench;
mod budget;
mod render;
mod stream;
mod tile;
mod tree;
mod values;
mod view;
mod world;

pub use bench::{AoErrorArgs, BenchArgs, SweepArgs};
pub use render::RenderArgs;
pub use tree::TreeArgs;
pub use values::{parse_camera_pose, parse_size};
pub use view::{ViewArgs, ViewOptions};
pub use world::WorldArgs;

use anyhow::Result;
use clap::{Args, CommandFactory, Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "heritage-lod",
    version,
    about = "Real-time LOD + occlusion renderer for heritage landscapes",
    args_conflicts_with_subcommands = true,
    after_help = crate::app::keys::help_text()
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// With no command: the viewer's arguments.
    #[command(flatten)]
    pub view: ViewArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Open the interactive viewer (the default).
    #[command(after_help = crate::app::keys::help_text())]
    View(ViewArgs),
    /// Render one frame headless to a PNG.
    Render(RenderArgs),
    /// The paper's comparisons: each scene's path under each technique configuration and size,
    /// into a results folder (JSON, CSV, report beside the paper's tables, plots).
    Bench(BenchArgs),
    /// Image error against run time: τ and impostor settings against a full-detail reference.
    Sweep(SweepArgs),
    /// AO error against a ray-marched reference, per quality setting, with its GPU time.
    AoError(AoErrorArgs),
    /// Report what a scene or a `.glb` model contains (triangles, LOD chains, load times, parts).
    Inspect(InspectArgs),
    /// Cut a DEM (optionally up-sampled far past memory) into a tiled pyramid on disk: every
    /// level as 257² float GeoTIFF tiles, the nodes' bounds and errors, an index.
    Tile(tile::TileArgs),
    /// Grow a procedural tree and write it as a `.glb`.
    Tree(TreeArgs),
    /// Image error of one render against another of the same view: FLIP, PSNR, visibly different
    /// pixels.
    Compare(CompareArgs),
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The reference image (PNG).
    pub reference: std::path::PathBuf,
    /// The image compared with it (PNG, same size).
    pub test: std::path::PathBuf,
    /// Also write the FLIP error map here (grey: black identical, white an error of 1).
    #[arg(long)]
    pub diff: Option<std::path::PathBuf>,
    /// Replace the --diff file if it exists.
    #[arg(long)]
    pub overwrite: bool,
}

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// Scene file or bundled scene name (default: `shennongjia`), a `.glb` model, a heightmap, or a
    /// tile set's folder (`heritage-lod tile`).
    pub file: Option<std::path::PathBuf>,
    /// List a model's named parts with their boxes.
    #[arg(long)]
    pub parts: bool,
}

impl Cli {
    /// Parses the process's arguments; a first word that is neither a command, a file nor a bundled
    /// scene but is near a command's name is refused with that name (`vew` → `view`), where clap
    /// would take it for the viewer's scene and blame the next word.
    pub fn parse_checked() -> Result<Self> {
        let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
        if let Some(first) = args.get(1).and_then(|a| a.to_str()) {
            check_first_word(first)?;
        }
        Ok(Self::parse_from(args))
    }

    /// Runs the command (the viewer when none is named).
    pub fn run(self) -> Result<()> {
        match self.command.unwrap_or(Command::View(self.view)) {
            Command::View(args) => view::run_view(&args),
            Command::Render(args) => crate::render_command::run_render(&args.config()?),
            Command::Bench(args) => crate::bench::run_bench(&args.config()?),
            Command::Sweep(args) => crate::bench::sweep::run_sweep(&args.config()?),
            Command::AoError(args) => crate::bench::ao_error::run_ao_error(&args.config()?),
            Command::Inspect(args) => crate::inspect::run_inspect(&crate::inspect::InspectConfig {
                file: args.file,
                parts: args.parts,
            }),
            Command::Tile(args) => tile::run_tile(&args),
            Command::Tree(args) => tree::run_tree(&args),
            Command::Compare(args) => {
                crate::bench::image_error::run_compare(&crate::bench::image_error::CompareConfig {
                    reference: args.reference,
                    test: args.test,
                    diff: args.diff,
                    overwrite: args.overwrite,
                })
            }
        }
    }
}

/// Refuses a mistyped command name (see [`Cli::parse_checked`]).
fn check_first_word(first: &str) -> Result<()> {
    let command = Cli::command();
    let names: Vec<&str> = command.get_subcommands().map(|c| c.get_name()).collect();
    let is_scene = std::path::Path::new(first).exists()
        || crate::scene::BUNDLED_SCENES.contains(&first)
        || first == "real-dem";
    if first.starts_with('-') || names.contains(&first) || first == "help" || is_scene {
        return Ok(());
    }
    match crate::suggest::nearest(first, &names) {
        Some(near) => anyhow::bail!(
            "`{first}` is not a command, a scene file or a bundled scene (did you mean `{near}`? \
             commands: {})",
            names.join(", ")
        ),
        None => Ok(()),
    }
}
