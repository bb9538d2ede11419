//! `report.md` and `results.csv` of a benchmark run: our numbers per scene, size and configuration,
//! with the paper's beside them.

use super::results::{percentile, run_of, ResultsFile, RunResult, SceneResult};

/// The paper's forest comparison (its Fig. 8 and §3.2, 1000 trees of 49,207 triangles): fps and
/// rendered triangles (millions). Its text gives LOD 16.78 M and occlusion 3.64 M ("LOD reduces
/// 70 %, occlusion 95 %"); the abstract lists them in the same order.
pub const PAPER_FOREST: [(&str, f64, f64); 4] = [
    ("none", 5.32, 55.65),
    ("lod", 18.02, 16.78),
    ("occlusion", 79.88, 3.64),
    ("lod+occlusion", 132.65, 1.05),
];

/// The paper's Table 1: machine, size, fps without optimisation, fps with LOD + occlusion, and the
/// improvement its text states for that cell (%). Its stated percentages do not follow from its
/// own fps (98 / 11 is +791 %); both are quoted as printed.
const PAPER_TABLE1: [(&str, [u32; 2], f64, f64, f64); 4] = [
    ("fast", [1280, 720], 11.0, 98.0, 587.0),
    ("fast", [1920, 1080], 10.0, 88.0, 1061.0),
    ("slow", [1280, 720], 8.0, 45.0, 653.0),
    ("slow", [1920, 1080], 6.0, 38.0, 770.0),
];

/// The paper's Table 2 over its seven scenes: (min, max) of shadow-map and of screen time, ms, with
/// its algorithm and without.
const PAPER_TABLE2: [(&str, [f64; 2], [f64; 2]); 2] = [
    ("with the paper's algorithm", [3.22, 4.66], [10.16, 11.68]),
    ("without", [5.21, 6.34], [13.06, 14.42]),
];

/// The runs of one scene at one size, in the order they ran.
pub fn runs_at(scene: &SceneResult, size: [u32; 2]) -> Vec<&RunResult> {
    scene.runs.iter().filter(|r| r.size == size).collect()
}

/// "3" when compared over 3 shared frames, "means" when an older file has no per-frame record.
fn frames_compared(a: &super::results::Against) -> String {
    a.shared_frames
        .map_or_else(|| "means".to_string(), |n| n.to_string())
}

/// A run's triangles a frame, millions: mean / median (nearest rank) / largest view. A path's mean
/// can be a few views': dense-forest's five views over the canopy draw half of `occlusion`'s.
/// The mean alone where the frames were not recorded (results written before they were).
fn triangle_spread(r: &RunResult) -> String {
    let mut views: Vec<f64> = r
        .triangles_in_order
        .iter()
        .map(|&t| t as f64 / 1e6)
        .collect();
    views.sort_by(f64::total_cmp);
    let mean = r.triangles_mean / 1e6;
    match views.last() {
        Some(max) => format!("{mean:.2} / {:.2} / {max:.2}", percentile(&views, 0.5)),
        None => format!("{mean:.2}"),
    }
}

fn size_name(size: [u32; 2]) -> String {
    format!("{}×{}", size[0], size[1])
}

/// `report.md`: the headline comparison (lod+occlusion vs none) per scene and size beside the
/// paper's Table 1, the forest beside its Fig. 8, pass times beside its Table 2, then every run.
pub fn report_markdown(results: &ResultsFile) -> String {
    let sizes = &results.settings.sizes;
    let mut md = format!(
        "# heritage-lod benchmark\n\nRevision `{}`, adapter {}, {} CPUs ({}), sizes {}, τ = {} px (fade band {} of τ), AO {}, shadows {}, depth pre-pass {}, {} measured frames per run after {} warm-up (at most {} s each, but at least {} frames).\n",
        results.git_revision,
        results.adapter,
        results.machine.cpus,
        results.machine.os,
        sizes.iter().map(|s| size_name(*s)).collect::<Vec<_>>().join(", "),
        results.settings.tau_px,
        results.settings.fade_band,
        results.settings.ao,
        if results.settings.shadows { "on" } else { "off" },
        if results.settings.depth_prepass { "on" } else { "off" },
        results.settings.frames,
        results.settings.warmup,
        results.settings.max_seconds,
        results.settings.min_frames,
    );
    if !results.settings.left_out.is_empty() {
        md += &format!(
            "\n**Left out of every frame, to price them: {}.** The images are incomplete; compare \
             frame times only with a run that left nothing out.\n",
            results.settings.left_out
        );
    }
    md += &headline(results);
    md += &forest_table(results);
    md += &pass_time_table(results);
    for scene in &results.scenes {
        md += &scene_section(scene, sizes);
    }
    md
}

/// lod+occlusion against none per scene and size, and the paper's Table 1.
fn headline(results: &ResultsFile) -> String {
    let mut md = String::from(
        "\n## LOD + occlusion against no optimisation\n\nThe fps columns are each run's own frames; speed-up and triangles are over the frames both measured (a run cut short by `--max-seconds` measured a prefix of the same views in the same order).\n\n| scene | size | none fps | lod+occlusion fps | speed-up | improvement | triangles of none's | frames compared |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut rows = 0;
    for scene in &results.scenes {
        for &size in &results.settings.sizes {
            let (Some(none), Some(both)) = (
                run_of(scene, "none", size),
                run_of(scene, "lod+occlusion", size),
            ) else {
                continue;
            };
            rows += 1;
            let a = both.against(none);
            md += &format!(
                "| {} | {} | {:.2} | {:.2} | {:.2}× | {:+.0} % | {:.2} % | {} |\n",
                scene.name,
                size_name(size),
                none.fps_mean,
                both.fps_mean,
                a.speed_up,
                100.0 * (a.speed_up - 1.0),
                100.0 * a.triangle_share,
                frames_compared(&a)
            );
        }
    }
    if rows == 0 {
        md += "| (this run had no `none` and `lod+occlusion` pair) | | | | | | | |\n";
    }
    md += "\nThe paper's Table 1 (its Shennongjia scene, fps):\n\n| machine | size | none fps | LOD + occlusion fps | improvement stated |\n|---|---|---|---|---|\n";
    for (machine, size, none, both, stated) in PAPER_TABLE1 {
        md += &format!(
            "| {machine} | {} | {none} | {both} | +{stated} % |\n",
            size_name(size)
        );
    }
    md
}

/// The paper's 1000-tree forest beside our `forest` scene, per size.
fn forest_table(results: &ResultsFile) -> String {
    let Some(forest) = results.scenes.iter().find(|s| s.name == "forest") else {
        return String::new();
    };
    let mut md = String::from("\n## The forest beside the paper's (its Fig. 8)\n");
    for &size in &results.settings.sizes {
        let none = run_of(forest, "none", size);
        md += &format!(
            "\n{}:\n\n| config | paper fps | paper M triangles | paper speed-up | our fps | our M triangles | our speed-up | our triangles of none's |\n|---|---|---|---|---|---|---|---|\n",
            size_name(size)
        );
        for (config, fps, tris) in PAPER_FOREST {
            let ours = run_of(forest, config, size);
            let cell = |f: &dyn Fn(&RunResult) -> String| ours.map_or("–".to_string(), f);
            md += &format!(
                "| {config} | {fps} | {tris} | {:.1}× | {} | {} | {} | {} |\n",
                fps / PAPER_FOREST[0].1,
                cell(&|r| format!("{:.2}", r.fps_mean)),
                cell(&|r| format!("{:.2}", r.triangles_mean / 1e6)),
                cell(&|r| none.map_or("–".into(), |n| format!("{:.2}×", r.against(n).speed_up))),
                cell(&|r| none.map_or("–".into(), |n| format!(
                    "{:.2} %",
                    100.0 * r.against(n).triangle_share
                ))),
            );
        }
    }
    md
}

/// GPU time per pass of each scene's lod+occlusion run at the first size, beside the paper's
/// Table 2 (its shadow map and screen times).
fn pass_time_table(results: &ResultsFile) -> String {
    let Some(&size) = results.settings.sizes.first() else {
        return String::new();
    };
    let passes = crate::render::timing::Pass::ALL.map(|p| p.name());
    let mut md = format!(
        "\n## GPU time per pass, lod+occlusion at {} (the paper's Table 2)\n\n| scene | {} | total GPU ms | frame ms |\n|---|{}---|---|\n",
        size_name(size),
        passes.join(" | "),
        "---|".repeat(passes.len())
    );
    for scene in &results.scenes {
        let Some(r) = run_of(scene, "lod+occlusion", size) else {
            continue;
        };
        let cells: Vec<String> = passes
            .iter()
            .map(|p| {
                r.pass_ms
                    .get(*p)
                    .map_or("–".into(), |ms| format!("{ms:.1}"))
            })
            .collect();
        let total: f64 = r.pass_ms.values().sum();
        md += &format!(
            "| {} | {} | {} | {:.1} |\n",
            scene.name,
            cells.join(" | "),
            if r.pass_ms.is_empty() {
                r.frame_wait_ms
                    .map_or("–".into(), |ms| format!("{ms:.1} (no timestamps)"))
            } else {
                format!("{total:.1}")
            },
            r.frame_ms.mean
        );
    }
    md += "\nThe paper's Table 2, over its seven scenes (ms, least–most): ";
    let parts: Vec<String> = PAPER_TABLE2
        .iter()
        .map(|(which, shadow, screen)| {
            format!(
                "{which}: shadow map {}–{}, screen {}–{}",
                shadow[0], shadow[1], screen[0], screen[1]
            )
        })
        .collect();
    md += &parts.join("; ");
    md += ". Its shadow map is our `shadow map` pass; its screen time is the rest of our frame.\n";
    md
}

/// One scene: every run per size against the size's first run.
fn scene_section(scene: &SceneResult, sizes: &[[u32; 2]]) -> String {
    let mut md = format!(
        "\n## {} — {}\n\n{:.2} M triangles at full detail, loaded in {:.2} s; resident memory {} MiB before, +{} MiB while loading, peak {} MiB while it ran; files hash `{}`.\n",
        scene.name,
        scene.label,
        scene.full_detail_triangles as f64 / 1e6,
        scene.load_s,
        scene.start_memory_mib.map_or("?".into(), |m| format!("{m:.0}")),
        scene.memory_mib.map_or("?".into(), |m| format!("{m:.0}")),
        scene.peak_memory_mib.map_or("?".into(), |m| format!("{m:.0}")),
        scene.hash,
    );
    for &size in sizes {
        let runs = runs_at(scene, size);
        let Some(first) = runs.first() else { continue };
        md += &format!(
            "\n{}:\n\n| config | frames | fps | frame ms mean / p50 / p95 / p99 | M triangles mean / p50 / max | of them terrain | draw calls | culled frustum / portal / occlusion | visibility CPU ms | speed-up | triangles vs first | frames compared |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
            size_name(size)
        );
        for r in &runs {
            let a = r.against(first);
            md += &format!(
                "| {} | {} | {:.2} | {:.1} / {:.1} / {:.1} / {:.1} | {} | {:.2} | {:.1} | {:.0} / {:.0} / {:.0} | {:.2} | {:.2}× | {:.1} % | {} |\n",
                r.config,
                r.frames,
                r.fps_mean,
                r.frame_ms.mean,
                r.frame_ms.p50,
                r.frame_ms.p95,
                r.frame_ms.p99,
                triangle_spread(r),
                r.terrain_triangles_mean / 1e6,
                r.draw_calls_mean,
                r.culled.frustum,
                r.culled.portal,
                r.culled.occlusion,
                r.visibility_cpu_ms_mean,
                a.speed_up,
                100.0 * a.triangle_share,
                frames_compared(&a)
            );
        }
    }
    md
}

/// `results.csv`: one row per (scene, size, configuration).
pub fn results_csv(results: &ResultsFile) -> String {
    let mut csv = String::from(
        "scene,width,height,config,frames,fps_mean,frame_ms_mean,frame_ms_p50,frame_ms_p95,frame_ms_p99,triangles_mean,draw_calls_mean,culled_frustum,culled_portal,culled_occlusion,visibility_cpu_ms_mean,max_error_px,gpu_ms_total,terrain_triangles_mean\n",
    );
    for s in &results.scenes {
        for r in &s.runs {
            csv += &format!(
                "{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.1},{:.2},{:.1},{:.1},{:.1},{:.4},{:.4},{:.4},{:.1}\n",
                s.name,
                r.size[0],
                r.size[1],
                r.config,
                r.frames,
                r.fps_mean,
                r.frame_ms.mean,
                r.frame_ms.p50,
                r.frame_ms.p95,
                r.frame_ms.p99,
                r.triangles_mean,
                r.draw_calls_mean,
                r.culled.frustum,
                r.culled.portal,
                r.culled.occlusion,
                r.visibility_cpu_ms_mean,
                r.max_error_px,
                r.pass_ms.values().sum::<f64>(),
                r.terrain_triangles_mean,
            );
        }
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::results::tests::sample;

    #[test]
    fn the_report_sets_each_size_against_the_paper() {
        let mut results = sample();
        // A second size, half as fast.
        let more: Vec<RunResult> = results.scenes[0]
            .runs
            .iter()
            .map(|r| RunResult {
                size: [1280, 720],
                fps_mean: r.fps_mean / 2.0,
                frame_ms: crate::bench::results::FrameStats {
                    mean: r.frame_ms.mean * 2.0,
                    ..r.frame_ms.clone()
                },
                ..r.clone()
            })
            .collect();
        results.scenes[0].runs.extend(more);
        results.settings.sizes.push([1280, 720]);
        let md = report_markdown(&results);
        // none 400 ms, lod+occlusion 100 ms at both sizes: 4×, +300 %, 2 % of the triangles.
        for row in [
            "| forest | 640×360 | 2.50 | 10.00 | 4.00× | +300 % | 2.00 % | 3 |",
            "| forest | 1280×720 | 1.25 | 5.00 | 4.00× | +300 % | 2.00 % | 3 |",
            "| fast | 1920×1080 | 10 | 88 | +1061 % |",
            "| lod+occlusion | 132.65 | 1.05 | 24.9× | 10.00 | 1.00 | 4.00× | 2.00 % |",
            "| lod | 18.02 | 16.78 | 3.4× | – |",
        ] {
            assert!(md.contains(row), "{row} not in:\n{md}");
        }
        assert_eq!(
            md.matches("\n1280×720:\n").count(),
            2,
            "forest table and scene section"
        );
        let csv = results_csv(&results);
        assert_eq!(csv.lines().count(), 1 + 4);
        assert!(csv.contains("forest,1280,720,lod+occlusion,"), "{csv}");
        // Each row ends with the terrain's triangles (a tenth of the sample's 5e7 for `none`).
        let row = csv.lines().find(|l| l.starts_with("forest,640,360,none,"));
        assert!(row.is_some_and(|r| r.ends_with(",5000000.0")), "{csv}");
    }

    #[test]
    fn the_scene_table_shows_the_views_behind_a_mean() {
        let mut run = sample().scenes[0].runs[0].clone();
        // Three small views and one large: the mean is the large view's.
        run.triangles_in_order = vec![1_000_000, 5_000_000, 2_000_000, 30_000_000];
        run.triangles_mean = 9_500_000.0;
        assert_eq!(triangle_spread(&run), "9.50 / 2.00 / 30.00");
        run.triangles_in_order.clear();
        assert_eq!(triangle_spread(&run), "9.50");
    }
}
