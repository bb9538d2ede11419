//! What the viewer, `render` and the benchmark are asked to show, as plain values (the command line
//! fills them): the camera, the techniques, and the shading, and how they combine with a scene's
//! own settings (the command line wins over the scene, the scene over the defaults).

use glam::{DVec2, DVec3};

use crate::camera::Camera;
use crate::render::gpu::Gpu;
use crate::render::terrain_pass::TerrainDebugView;
use crate::render::{LeftOut, RenderOptions};
use crate::scene::Scene;
use crate::settings::{AoQuality, AoSettings, PatchCells, UpscaleFilter};
use crate::terrain::Terrain;
use crate::visibility::Techniques;

/// A camera pose: position (m), yaw and pitch (degrees; yaw 0 looks north, 90 east).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    pub position_m: DVec3,
    pub yaw_deg: f32,
    pub pitch_deg: f32,
}

/// The view options shared by the viewer and `render`.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewSettings {
    /// `None`: the scene's start camera, else a view framing the whole terrain.
    pub camera: Option<CameraPose>,
    pub techniques: Techniques,
    /// Vertical field of view, degrees (0 < fov < 180).
    pub fov_deg: f32,
    pub debug_view: TerrainDebugView,
    /// `None`: the scene's `[shading] ao`, else the default.
    pub ao: Option<AoQuality>,
    /// `None`: the scene's `[shading] ao_radius_m`, else the default.
    pub ao_radius_m: Option<f32>,
    pub ao_animated_noise: bool,
    /// Indoors, bound the AO by the sky light baked through the cells' portals.
    pub sky_light: bool,
    /// `None`: the scene's `[shading] shadows`, else on.
    pub shadows: Option<bool>,
    pub wireframe: bool,
    pub depth_prepass: bool,
    /// Draws left out of the view, to price them (`--leave-out`).
    pub left_out: LeftOut,
    pub upscale: UpscaleFilter,
    /// Towards the sun, in place of the scene's; `None`: the scene's.
    pub sun: Option<glam::Vec3>,
    /// The terrain's patch size (`Auto`: the adapter's).
    pub patch_cells: PatchCells,
}

impl Default for ViewSettings {
    fn default() -> Self {
        Self {
            camera: None,
            techniques: Techniques::default(),
            fov_deg: crate::camera::DEFAULT_FOV_Y_DEG,
            debug_view: TerrainDebugView::Shaded,
            ao: None,
            ao_radius_m: None,
            ao_animated_noise: false,
            sky_light: true,
            shadows: None,
            wireframe: false,
            depth_prepass: true,
            left_out: LeftOut::NONE,
            upscale: UpscaleFilter::Auto,
            sun: None,
            patch_cells: PatchCells::Auto,
        }
    }
}

impl ViewSettings {
    /// Puts what these settings say of the world itself (the sun) into `scene`, and a warning when
    /// draws are left out of the view.
    pub fn apply_to_scene(&self, scene: &mut Scene) {
        if let Some(sun) = self.sun {
            scene.sun_direction = Some(sun);
        }
        if !self.left_out.is_empty() {
            let w = format!(
                "--leave-out {}: those draws are left out of the view to price them; the image is \
                 incomplete",
                self.left_out.describe()
            );
            eprintln!("warning: {w}");
            scene.warnings.push(w);
        }
        // The indoor sky light is baked for one AO radius: bake it again for another.
        let light = &scene.objects.sky_light;
        if let Some(radius) = self.ao_radius_m.map(f64::from) {
            if self.sky_light && !light.volumes.is_empty() && radius != light.radius_m {
                let objects = &scene.objects;
                let baked =
                    crate::scene::sky_light_bake::bake(objects, &scene.terrain.heightmap, radius);
                scene.objects.sky_light = baked;
            }
        }
    }

    /// Render options: the scene's `[shading]`, then whatever these settings name.
    pub fn render_options_for(&self, scene: &Scene) -> RenderOptions {
        let mut options = scene_render_options(scene, self.ao, self.ao_radius_m);
        options.debug_view = self.debug_view;
        options.wireframe = self.wireframe;
        options.depth_prepass = self.depth_prepass;
        options.left_out = self.left_out;
        options.upscale = self.upscale;
        options.ao.deterministic = !self.ao_animated_noise;
        options.ao.portal_sky = self.sky_light;
        options.shadows = self.shadows.unwrap_or(options.shadows);
        options
    }

    /// The camera named, else the scene's start camera, else a framing view; with this field of
    /// view.
    pub fn camera(&self, scene: &Scene, viewport_px: (u32, u32)) -> Camera {
        let mut camera = match (&self.camera, &scene.start_camera) {
            (Some(c), _) => Camera::new(c.position_m, c.yaw_deg, c.pitch_deg, viewport_px),
            (None, Some(c)) => Camera::new(c.position_m, c.yaw_deg, c.pitch_deg, viewport_px),
            (None, None) => framing_camera(&scene.terrain, viewport_px),
        };
        camera.fov_y_rad = self.fov_deg.to_radians();
        camera
    }
}

/// Draws the scene's terrain in the patches `choice` names (`Auto`: the adapter's), rebuilding an
/// in-memory pyramid if needed, and returns the line that says which and why.
pub fn fit_terrain_patches(scene: &mut Scene, choice: PatchCells, gpu: &Gpu) -> String {
    let (asked, why) = match choice {
        PatchCells::Cells(n) => (n, "--patch-cells"),
        PatchCells::Auto
            if gpu.terrain_patch_cells() < crate::terrain::pyramid::DEFAULT_PATCH_CELLS =>
        {
            (
                gpu.terrain_patch_cells(),
                "a CPU rasteriser pays per triangle; --patch-cells N to choose",
            )
        }
        PatchCells::Auto => (
            gpu.terrain_patch_cells(),
            "the adapter's; --patch-cells N to choose",
        ),
    };
    let (before, start) = (
        scene.terrain.pyramid.patch_cells(),
        std::time::Instant::now(),
    );
    let drawn = scene.terrain.use_patch_cells(asked);
    // Built at the library's default while loading, rebuilt here: say what that cost.
    let rebuilt = if scene.terrain.stream.is_none() && drawn != before {
        format!(
            ", pyramid rebuilt in {:.2} s",
            start.elapsed().as_secs_f64()
        )
    } else {
        String::new()
    };
    if scene.terrain.stream.is_some() {
        let ignored = match choice {
            PatchCells::Cells(n) if n != drawn => {
                format!("; --patch-cells {n} applies to terrains held in memory only")
            }
            _ => String::new(),
        };
        format!(
            "terrain patches: {drawn} cells (the tile set's; it was written with them{ignored})"
        )
    } else {
        format!("terrain patches: {drawn} cells ({why}{rebuilt})")
    }
}

/// The scene's `[shading]` (AO, its radius, shadows), with `ao` and `ao_radius_m`, where given, in
/// place of the scene's.
pub fn scene_render_options(
    scene: &Scene,
    ao: Option<AoQuality>,
    ao_radius_m: Option<f32>,
) -> RenderOptions {
    let mut options = RenderOptions::default();
    let shading = &scene.shading;
    options.ao = AoSettings {
        quality: ao.or(shading.ao).unwrap_or_default(),
        radius_m: ao_radius_m
            .or(shading.ao_radius_m)
            .unwrap_or(options.ao.radius_m),
        ..options.ao
    };
    options.shadows = shading.shadows.unwrap_or(options.shadows);
    options
}

/// A camera south of the terrain, high enough to see all of it, looking north and down.
pub fn framing_camera(terrain: &Terrain, viewport_px: (u32, u32)) -> Camera {
    let hm = &terrain.heightmap;
    let extent = hm.data_extent_m();
    let (lo, hi) = hm.height_range_m();
    let size = extent.x.max(extent.y).max(1.0);
    let centre =
        hm.origin_m() + DVec3::new(extent.x * 0.5, f64::from(lo + hi) * 0.5, extent.y * 0.5);
    let eye = centre + DVec3::new(0.0, f64::from(hi - lo) * 0.5 + 0.45 * size, 0.95 * size);
    let to_centre = centre - eye;
    let pitch = (to_centre.y / DVec2::new(to_centre.x, to_centre.z).length()).atan();
    Camera::new(eye, 0.0, pitch.to_degrees() as f32, viewport_px)
}
