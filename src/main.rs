//! `heritage-lod`: parse the command line and run the chosen command. Errors print one line and exit 2.

use std::process::ExitCode;

use clap::Parser;
use heritage_lod::cli::{Cli, Command, ViewArgs};

/// Warnings and errors, less two that are not ours to act on: wgpu's GL backend logs an error for
/// every EGL platform it probes and skips (`eglInitialize … DRI2: failed to load driver` without a
/// display) before it opens the one that works, and egui-wgpu warns when it draws into an sRGB view
/// (what the overlay must do where the device has no view formats). `RUST_LOG` replaces this.
const DEFAULT_LOG_FILTER: &str = "warn,wgpu_hal::gles::egl=off,egui_wgpu::renderer=error";

/// libwayland (loaded by Mesa's Vulkan drivers even headless) prints "error: XDG_RUNTIME_DIR is
/// invalid or not set" on every device it opens when that variable is unset (an ssh shell, a test
/// harness). Give it a private empty one, as a login session would: it then finds no compositor,
/// silently.
fn ensure_runtime_dir() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let dir = std::env::temp_dir().join("heritage-lod-xdg-runtime");
    let private = std::fs::create_dir_all(&dir).is_ok() && {
        #[cfg(unix)]
        {
            // Fails on another user's folder of the same name: then leave the variable unset.
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
        }
        #[cfg(not(unix))]
        true
    };
    if private {
        // Single-threaded here, before anything reads the environment.
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

fn main() -> ExitCode {
    ensure_runtime_dir();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(DEFAULT_LOG_FILTER))
        .init();
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::View(cli.view)) {
        Command::View(args) => run_view(&args),
        Command::Render(args) => heritage_lod::cli::run_render(&args),
        Command::Bench(args) => heritage_lod::bench::run_bench(&args),
        Command::Sweep(args) => heritage_lod::bench::sweep::run_sweep(&args),
        Command::AoError(args) => heritage_lod::bench::ao_error::run_ao_error(&args),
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
    if !(args.target_fps.is_finite() && args.target_fps >= 0.0) {
        anyhow::bail!(
            "--target-fps {} must be a number of frames per second ≥ 0 (0 turns the budget off)",
            args.target_fps
        );
    }
    let scene = args.world.load()?;
    let camera = args.view.camera(&scene, (1280, 720))?;
    let options = args.view.render_options_for(&scene);
    if let Some(out) = &args.screenshot {
        if out.exists() && !args.overwrite {
            anyhow::bail!(
                "{}: already exists; pass --overwrite to replace it",
                out.display()
            );
        }
    }
    if let Some(t) = args.exit_after {
        if !(t.is_finite() && t >= 0.0) {
            anyhow::bail!("--exit-after {t} must be a number of seconds ≥ 0");
        }
    }
    let path = match &args.path {
        Some(p) => Some(heritage_lod::scene::camera_path::CameraPath::load(
            p,
            &scene.terrain.heightmap,
        )?),
        None => None,
    };
    let config = heritage_lod::app::ViewerConfig {
        exit_after: args.exit_after.map(std::time::Duration::from_secs_f64),
        path,
        screenshot_at_exit: args.screenshot.clone(),
        vsync: !args.no_vsync,
        overlay: !args.no_overlay,
        exercise_window: args.exercise_window,
        target_fps: args.target_fps,
    };
    heritage_lod::app::run_viewer(scene, camera, args.view.techniques()?, options, config)
}
