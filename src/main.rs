//! `heritage-lod`: parse the command line and run the chosen command. Errors print one line and exit 2.

use std::process::ExitCode;

use heritage_lod::cli::Cli;

/// Warnings and errors, less one that is not ours to act on: wgpu's GL backend logs an error for
/// every EGL platform it probes and skips (`eglInitialize … DRI2: failed to load driver` without a
/// display) before it opens the one that works. `RUST_LOG` replaces this.
const DEFAULT_LOG_FILTER: &str = "warn,wgpu_hal::gles::egl=off";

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
    let result = Cli::parse_checked().and_then(Cli::run);
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes on one line, leaving out a cause whose text the line already holds
/// (most of our errors print their source in their own message).
fn one_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}
