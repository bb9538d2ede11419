//! The overlay's small pieces that are not text lines: the frame-time graph, the LOD-levels legend,
//! the key list and the on-screen notices.

use super::terrain_pass::LOD_PALETTE;

/// The smallest of 1, 2, 5 × 10^k that is at least `ms` (the graph's scale, so its numbers are
/// round and it does not jump with every frame).
pub fn graph_scale_ms(ms: f32) -> f32 {
    let ms = if ms.is_finite() { ms.max(1.0) } else { 1.0 };
    let decade = 10f32.powf(ms.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|&s| s >= ms * 0.9999)
        .unwrap_or(10.0 * decade)
}

/// A frame-time graph over the recent presents: its label on a row of its own above the plot, the
/// plot scaled to a round number with a line at half of it.
pub fn frame_graph(ui: &mut egui::Ui, history_ms: &[f32]) {
    let max = history_ms.iter().copied().fold(0.0f32, f32::max);
    let scale = graph_scale_ms(max);
    let now = history_ms.last().copied().unwrap_or(0.0);
    ui.label(
        egui::RichText::new(format!(
            "time between presented frames, last {} frames: now {now:.0} ms, max {max:.0} ms (graph 0–{scale:.0} ms, line at {:.0})",
            history_ms.len(),
            scale / 2.0
        ))
        .small(),
    );
    let (rect, _) = ui.allocate_exact_size(egui::vec2(320.0, 48.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_black_alpha(96));
    let y_of = |ms: f32| rect.bottom() - rect.height() * (ms / scale).clamp(0.0, 1.0);
    painter.hline(
        rect.x_range(),
        y_of(scale / 2.0),
        egui::Stroke::new(1.0, egui::Color32::from_white_alpha(40)),
    );
    let n = history_ms.len().max(2) as f32 - 1.0;
    let points: Vec<egui::Pos2> = history_ms
        .iter()
        .enumerate()
        .map(|(i, &ms)| egui::pos2(rect.left() + rect.width() * i as f32 / n, y_of(ms)))
        .collect();
    if points.len() >= 2 {
        painter.add(egui::Shape::line(
            points,
            egui::Stroke::new(1.5, egui::Color32::LIGHT_GREEN),
        ));
    }
}

/// What colour the LOD-levels view gives quadtree level `depth` (the shader's palette, darkened as
/// it darkens it, before lighting).
pub fn lod_level_colour(depth: u32) -> egui::Color32 {
    let [r, g, b] = LOD_PALETTE[depth as usize % LOD_PALETTE.len()];
    let byte = |c: f32| (c * 0.6 * 255.0).round() as u8;
    egui::Color32::from_rgb(byte(r), byte(g), byte(b))
}

/// The LOD-levels view's legend: one swatch per quadtree level, 0 the root (coarsest).
pub fn lod_legend(ui: &mut egui::Ui, deepest: u32) {
    ui.label(format!(
        "LOD levels: quadtree depth 0 (root, coarsest) to {deepest} (finest); colours repeat every {}",
        LOD_PALETTE.len()
    ));
    ui.horizontal_wrapped(|ui| {
        for depth in 0..=deepest {
            let (rect, _) = ui.allocate_exact_size(egui::vec2(12.0, 12.0), egui::Sense::hover());
            ui.painter().rect_filled(rect, 1.0, lod_level_colour(depth));
            ui.label(depth.to_string());
        }
    });
}

/// The key list, two columns.
pub fn key_list(ui: &mut egui::Ui, keys: &[(&str, &str)]) {
    egui::Grid::new("keys").num_columns(2).show(ui, |ui| {
        for (key, what) in keys {
            ui.label(egui::RichText::new(*key).strong());
            ui.label(*what);
            ui.end_row();
        }
    });
}

/// The notices, centred at the bottom of the window, over everything.
pub fn notices(ctx: &egui::Context, notices: &[String]) {
    if notices.is_empty() {
        return;
    }
    egui::Area::new(egui::Id::unique("notices"))
        .anchor(egui::Align2::CENTER_BOTTOM, egui::vec2(0.0, -24.0))
        .order(egui::Order::Foreground)
        .show(ctx, |ui| {
            egui::Frame::popup(ui.style()).show(ui, |ui| {
                for notice in notices {
                    ui.label(notice);
                }
            });
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_graph_scale_is_round_and_holds_the_largest_frame() {
        for (ms, scale) in [
            (0.0, 1.0),
            (0.5, 1.0),
            (1.0, 1.0),
            (1.2, 2.0),
            (33.3, 50.0),
            (50.0, 50.0),
            (51.0, 100.0),
            (1066.0, 2000.0),
            (f32::NAN, 1.0),
        ] {
            assert_eq!(graph_scale_ms(ms), scale, "{ms} ms");
        }
    }

    #[test]
    fn the_legend_uses_the_shaders_palette() {
        let shader = include_str!("../../shaders/terrain.wgsl");
        let start = shader
            .find("fn lod_colour")
            .expect("terrain.wgsl has lod_colour");
        let body = &shader[start..start + shader[start..].find("return").unwrap()];
        let numbers: Vec<f32> = body
            .split("vec3<f32>(")
            .skip(1) // what comes before the first colour
            .flat_map(|c| {
                c.split(')')
                    .next()
                    .unwrap()
                    .split(',')
                    .map(|v| v.trim().parse::<f32>().unwrap())
            })
            .collect();
        let palette: Vec<f32> = LOD_PALETTE.iter().flatten().copied().collect();
        assert_eq!(numbers, palette);
    }
}
