//! What `bench` prints while it runs: each configuration's frame times, pass times and ratios, and
//! the closing table of every scene and size.

use super::{results, Plan, RunSummary};
use crate::render::gpu::Gpu;
use crate::render::overlay::pass_times_line;
use crate::render::timing::PassTimes;

/// Each configuration against the first (usually `none`), measured in the same run.
pub(super) fn print_ratios(runs: &[RunSummary], size: (u32, u32)) {
    let Some(base) = runs.first() else { return };
    let base_result = results::RunResult::from_summary(base);
    for r in &runs[1..] {
        let a = results::RunResult::from_summary(r).against(&base_result);
        println!(
            "{} vs {}: {:.2}% of the triangles, {:.2}x the frame rate ({}x{}, over the {} frames both measured)",
            r.name,
            base.name,
            100.0 * a.triangle_share,
            a.speed_up,
            size.0,
            size.1,
            a.shared_frames.unwrap_or(0)
        );
    }
}

pub(super) fn print_runs(runs: &[RunSummary]) {
    println!(
        "{:<14} {:>9} {:>7} {:>10} {:>10} {:>8} {:>10} {:>12} {:>7} {:>10}",
        "config",
        "size",
        "frames",
        "frame ms",
        "p95 ms",
        "fps",
        "select ms",
        "triangles",
        "draws",
        "max err px"
    );
    for r in runs {
        println!(
            "{:<14} {:>9} {:>7} {:>10.2} {:>10.2} {:>8.2} {:>10.3} {:>12.0} {:>7.1} {:>10.3}",
            r.name,
            format!("{}x{}", r.size.0, r.size.1),
            r.frames,
            r.frame_ms.mean,
            r.frame_ms.p95,
            1e3 / r.frame_ms.mean,
            r.select_ms_mean,
            r.triangles_mean,
            r.draw_calls_mean,
            r.max_error_px
        );
    }
    for r in runs {
        let times = PassTimes {
            source: r.timing,
            ms: r.pass_ms_mean,
            frame_wait_ms: r.frame_wait_ms_mean,
        };
        println!("{:<14} {}", r.name, pass_times_line(&times));
    }
}

/// One line per scene and size: frame ms (M triangles) of each configuration.
pub(super) fn print_summary(plan: &Plan, tau: f32, gpu: &Gpu, results: &[results::SceneResult]) {
    println!("\nτ = {tau} px, adapter {}", gpu.describe());
    let configs: Vec<String> = results
        .first()
        .map(|r| {
            let mut c: Vec<String> = Vec::new();
            for run in &r.runs {
                if !c.contains(&run.config) {
                    c.push(run.config.clone());
                }
            }
            c
        })
        .unwrap_or_default();
    let header: String = configs
        .iter()
        .map(|c| format!(" {c} ms (M tris) |"))
        .collect();
    println!("| scene | size | full-detail triangles | load s | memory MiB (peak) |{header}");
    println!("|---|---|---|---|---|{}", "---|".repeat(configs.len()));
    for r in results {
        for size in &plan.sizes {
            let cells: String = configs
                .iter()
                .map(|c| {
                    super::results::run_of(r, c, [size.0, size.1]).map_or(" – |".into(), |run| {
                        format!(
                            " {:.0} ({:.2}) |",
                            run.frame_ms.mean,
                            run.triangles_mean / 1e6
                        )
                    })
                })
                .collect();
            println!(
                "| {} | {}x{} | {:.2} M | {:.2} | {} ({}) |{cells}",
                r.name,
                size.0,
                size.1,
                r.full_detail_triangles as f64 / 1e6,
                r.load_s,
                r.memory_mib.map_or("?".to_string(), |m| format!("{m:.0}")),
                r.peak_memory_mib
                    .map_or("?".to_string(), |m| format!("{m:.0}")),
            );
        }
    }
}
