//! PNG plots of benchmark and sweep results (plotters, drawn into memory and written with `image`):
//! bar charts per scene and configuration, and the sweep's error-against-time scatter.

use std::error::Error;
use std::path::Path;
use std::sync::Once;

use anyhow::{anyhow, Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::results::run_of;
use super::results::ResultsFile;
use crate::render::timing::Pass;

const SIZE: (u32, u32) = (1200, 700);
const FONT: &str = "sans-serif";

/// plotters draws text only with fonts registered by name: egui's bundled Ubuntu Light serves.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid font shipped with egui; a failure would only lose the labels.
        let _ = plotters::style::register_font(
            FONT,
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// Bars per group (a scene), one per series (a configuration or pass), side by side or stacked.
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    pub groups: Vec<String>,
    /// Series name and its value per group (`None`: absent).
    pub series: Vec<(String, Vec<Option<f64>>)>,
    /// Log-10 y axis (fps and triangles span decades).
    pub log_y: bool,
    pub stacked: bool,
}

/// One scatter series: points (x, y, label) joined in order; each labelled point gets a dot.
pub struct ScatterSeries {
    pub name: String,
    pub points: Vec<(f64, f64, String)>,
    /// Indices of points to ring (e.g. the default setting).
    pub marked: Vec<usize>,
}

/// Renders a chart into an RGB buffer and writes it as PNG at `path`.
fn write_png(
    path: &Path,
    draw: impl FnOnce(
        DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    ) -> Result<(), Box<dyn Error>>,
) -> Result<()> {
    register_font();
    let mut buffer = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area();
        draw(root).map_err(|e| anyhow!("{}: cannot plot: {e}", path.display()))?;
    }
    let image = image::RgbImage::from_raw(SIZE.0, SIZE.1, buffer)
        .ok_or_else(|| anyhow!("{}: plot buffer has the wrong size", path.display()))?;
    image
        .save(path)
        .with_context(|| format!("{}: cannot write", path.display()))
}

/// Three significant figures at most, no exponent: 0.0123, 1.23, 123, 12300.
fn short_number(v: f64) -> String {
    let digits = if v.abs() >= 100.0 || v == 0.0 {
        0
    } else {
        (2.0 - v.abs().log10().floor()).clamp(0.0, 6.0) as usize
    };
    format!("{v:.digits$}")
}

fn colour(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    COLOURS[i % COLOURS.len()]
}

/// The series names, top right on a light box.
fn draw_legend<'a>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<(), Box<dyn Error>> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 16))
        .draw()?;
    Ok(())
}

/// Writes a bar chart as PNG.
pub fn bar_chart(path: &Path, chart: &BarChart) -> Result<()> {
    write_png(path, |root| draw_bars(root, chart))
}

fn draw_bars(
    root: DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    c: &BarChart,
) -> Result<(), Box<dyn Error>> {
    root.fill(&WHITE)?;
    let to_y = |v: f64| if c.log_y { v.log10() } else { v };
    let groups = c.groups.len().max(1);
    // Bar tops (stacked: running sums) decide the axis.
    let mut tops = vec![0.0f64; groups];
    let mut values = Vec::new();
    for (_, vals) in &c.series {
        for (g, v) in vals.iter().enumerate().take(groups) {
            if let Some(v) = v.filter(|v| v.is_finite() && (*v > 0.0 || !c.log_y)) {
                values.push(v);
                tops[g] = if c.stacked {
                    tops[g] + v
                } else {
                    tops[g].max(v)
                };
            }
        }
    }
    let max = tops.iter().copied().fold(0.0, f64::max);
    let (y_lo, y_hi) = if c.log_y {
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let lo = if lo.is_finite() {
            lo.log10().floor()
        } else {
            0.0
        };
        (lo, (max.max(1e-9).log10() + 0.3).max(lo + 1.0))
    } else {
        (0.0, (max * 1.1).max(1e-9))
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(&c.title, (FONT, 26))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(90)
        .build_cartesian_2d(-0.5f64..groups as f64 - 0.5, y_lo..y_hi)?;
    let names = &c.groups;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups * 4 + 1)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(c.y_label.as_str())
        .y_label_formatter(&|v| short_number(if c.log_y { 10f64.powf(*v) } else { *v }))
        .label_style((FONT, 16))
        .draw()?;
    let n = c.series.len().max(1) as f64;
    let width = 0.8;
    let mut base = vec![0.0f64; groups];
    for (s, (name, vals)) in c.series.iter().enumerate() {
        let style = colour(s).filled();
        let mut bars = Vec::new();
        for (g, v) in vals.iter().enumerate().take(groups) {
            let Some(v) = v.filter(|v| v.is_finite() && (*v > 0.0 || !c.log_y)) else {
                continue;
            };
            let centre = g as f64;
            let (x0, x1, lo, hi) = if c.stacked {
                let lo = base[g];
                base[g] += v;
                (centre - width / 2.0, centre + width / 2.0, lo, base[g])
            } else {
                let x0 = centre - width / 2.0 + width * s as f64 / n;
                (x0, x0 + width / n, 0.0, v)
            };
            let bottom = if c.log_y && lo <= 0.0 { y_lo } else { to_y(lo) };
            bars.push(Rectangle::new([(x0, bottom), (x1, to_y(hi))], style));
        }
        chart
            .draw_series(bars)?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], style));
    }
    draw_legend(&mut chart)?;
    root.present()?;
    Ok(())
}

/// Writes a scatter plot (each series a joined line of labelled points) as PNG.
pub fn scatter_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[ScatterSeries],
) -> Result<()> {
    write_png(path, |root| {
        draw_scatter(root, title, x_label, y_label, series)
    })
}

fn draw_scatter(
    root: DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[ScatterSeries],
) -> Result<(), Box<dyn Error>> {
    root.fill(&WHITE)?;
    let points = || {
        series
            .iter()
            .flat_map(|s| &s.points)
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    let x_hi = points().map(|p| p.0).fold(0.0, f64::max).max(1e-9) * 1.1;
    let y_hi = points().map(|p| p.1).fold(0.0, f64::max).max(1e-9) * 1.15;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 26))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x_hi, 0.0..y_hi)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FONT, 16))
        .draw()?;
    for (i, s) in series.iter().enumerate() {
        let style = colour(i);
        let finite: Vec<&(f64, f64, String)> = s
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(
                finite.iter().map(|p| (p.0, p.1)),
                style.stroke_width(2),
            ))?
            .label(s.name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], style.filled()));
        // An unlabelled point only shapes the line (e.g. a level line's ends): no dot.
        chart.draw_series(finite.iter().filter(|p| !p.2.is_empty()).map(|p| {
            EmptyElement::at((p.0, p.1))
                + Circle::new((0, 0), 4, style.filled())
                + Text::new(p.2.clone(), (6, -16), (FONT, 14))
        }))?;
        chart.draw_series(
            s.marked
                .iter()
                .filter_map(|&k| s.points.get(k))
                .map(|p| Circle::new((p.0, p.1), 10, BLACK.stroke_width(2))),
        )?;
    }
    draw_legend(&mut chart)?;
    root.present()?;
    Ok(())
}

/// The benchmark's plots, per size: fps and triangles per configuration and scene (the paper's
/// Fig. 8/9), and GPU time per pass of each scene's lod+occlusion run (its Table 2).
pub fn write_bench_plots(dir: &Path, results: &ResultsFile) -> Result<()> {
    let scenes: Vec<String> = results.scenes.iter().map(|s| s.name.clone()).collect();
    let mut configs: Vec<String> = Vec::new();
    for r in results.scenes.iter().flat_map(|s| &s.runs) {
        if !configs.contains(&r.config) {
            configs.push(r.config.clone());
        }
    }
    for &size in &results.settings.sizes {
        let tag = format!("{}x{}", size[0], size[1]);
        let per_config = |value: &dyn Fn(&super::results::RunResult) -> f64| {
            configs
                .iter()
                .map(|c| {
                    let vals = results
                        .scenes
                        .iter()
                        .map(|s| run_of(s, c, size).map(value))
                        .collect();
                    (c.clone(), vals)
                })
                .collect::<Vec<_>>()
        };
        bar_chart(
            &dir.join(format!("fps-{tag}.png")),
            &BarChart {
                title: format!(
                    "Frame rate per configuration, {tag}, {}",
                    results.adapter.split(" (").next().unwrap_or_default()
                ),
                y_label: "fps (log scale)".into(),
                groups: scenes.clone(),
                series: per_config(&|r| r.fps_mean),
                log_y: true,
                stacked: false,
            },
        )?;
        bar_chart(
            &dir.join(format!("triangles-{tag}.png")),
            &BarChart {
                title: format!("Triangles drawn per frame, {tag}"),
                y_label: "million triangles (log scale)".into(),
                groups: scenes.clone(),
                series: per_config(&|r| r.triangles_mean / 1e6),
                log_y: true,
                stacked: false,
            },
        )?;
        let passes = Pass::ALL
            .iter()
            .map(|p| {
                let vals = results
                    .scenes
                    .iter()
                    .map(|s| {
                        run_of(s, "lod+occlusion", size)
                            .and_then(|r| r.pass_ms.get(p.name()).copied())
                    })
                    .collect();
                (p.name().to_string(), vals)
            })
            .filter(|(_, vals): &(String, Vec<Option<f64>>)| vals.iter().any(Option::is_some))
            .collect();
        bar_chart(
            &dir.join(format!("pass-times-{tag}.png")),
            &BarChart {
                title: format!("GPU time per pass, lod+occlusion, {tag}"),
                y_label: "ms".into(),
                groups: scenes.clone(),
                series: passes,
                log_y: false,
                stacked: true,
            },
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The image at `path` decodes as a PNG of the plot size with some pixels of `rgb`.
    fn pixels_of(path: &Path, rgb: RGBColor) -> usize {
        let image = image::open(path).expect("a valid PNG").into_rgb8();
        assert_eq!(image.dimensions(), SIZE);
        image
            .pixels()
            .filter(|p| p.0 == [rgb.0, rgb.1, rgb.2])
            .count()
    }

    #[test]
    fn short_numbers_keep_three_significant_figures() {
        assert_eq!(short_number(12345.6), "12346");
        assert_eq!(short_number(123.4), "123");
        assert_eq!(short_number(12.34), "12.3");
        assert_eq!(short_number(1.0), "1.00");
        assert_eq!(short_number(0.01234), "0.0123");
        assert_eq!(short_number(0.0), "0");
    }

    #[test]
    fn bar_charts_draw_each_series_in_its_colour() {
        let dir = tempfile::tempdir().unwrap();
        for (log_y, stacked) in [(true, false), (false, true)] {
            let path = dir.path().join(format!("bars-{log_y}-{stacked}.png"));
            bar_chart(
                &path,
                &BarChart {
                    title: "test".into(),
                    y_label: "fps".into(),
                    groups: vec!["a".into(), "b".into()],
                    series: vec![
                        ("one".into(), vec![Some(5.0), Some(300.0)]),
                        ("two".into(), vec![None, Some(0.5)]),
                    ],
                    log_y,
                    stacked,
                },
            )
            .unwrap();
            // Bars are hundreds of pixels; the legend swatch alone is 15 × 13.
            assert!(pixels_of(&path, colour(0)) > 2_000, "{log_y} {stacked}");
            assert!(pixels_of(&path, colour(1)) > 195, "{log_y} {stacked}");
        }
    }

    #[test]
    fn scatter_charts_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scatter.png");
        let series = ScatterSeries {
            name: "τ".into(),
            points: vec![(10.0, 0.02, "τ 4".into()), (30.0, 0.005, "τ 1".into())],
            marked: vec![1],
        };
        scatter_chart(&path, "error", "ms", "FLIP", &[series]).unwrap();
        assert!(pixels_of(&path, colour(0)) > 300);
    }
}
