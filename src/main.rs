//! `heritage-lod`: parse the command line and run the chosen command. Errors print one line and exit 2.

use std::process::ExitCode;

use clap::Parser;
use heritage_lod::cli::{Cli, Command, ViewArgs};

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::View(cli.view)) {
        Command::View(args) => run_view(&args),
        Command::Render(args) => heritage_lod::cli::run_render(&args),
        Command::Bench(args) => heritage_lod::bench::run_bench(&args),
        Command::Inspect(args) => heritage_lod::inspect::run_inspect(&args),
        Command::Tree(args) => heritage_lod::cli::run_tree(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run_view(args: &ViewArgs) -> anyhow::Result<()> {
    let scene = args.world.load()?;
    let camera = args.view.camera(&scene, (1280, 720))?;
    let options = args.view.render_options_for(&scene);
    heritage_lod::app::run_viewer(
        scene,
        camera,
        args.view.techniques()?,
        options,
        args.exit_after.map(std::time::Duration::from_secs_f64),
    )
}
