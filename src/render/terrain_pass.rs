//! Terrain pass: one instanced draw of a shared grid patch for all selected quadtree nodes (two
//! with the frame-depth test: the nodes seen last frame, then those it could not hide).
//!
//! Seams between nodes of different levels are closed by **stitching in the vertex shader**: a vertex on
//! an edge whose neighbour is `k` levels coarser moves onto the neighbour's vertices (collapse, when the
//! neighbour's cell fits within this node) or onto its edge line (when it is wider). Collapsing makes both
//! sides of a seam use identical vertices, so the seam is watertight, with no skirts (which would hang
//! below real data and at its null-padded border) and no restriction on level differences. Null samples
//! discard every triangle that touches them, so padding draws nothing.
//!
//! The patches are drawn depth-only and shaded afterwards, once per pixel of each pass, by
//! [`super::terrain_shade`]; the LOD-colour and wireframe views, and GL (see
//! [`Gpu::depth_is_precise`]), shade them as drawn.

use std::sync::Arc;

use glam::{DVec3, Vec3};
use wgpu::util::DeviceExt;

use super::gpu::Gpu;
use super::gpu_data::{NodeInstance, TerrainUniform};
use super::imagery_texture::{ImageryTexture, Tiling};
use super::instance_buffer::InstanceBuffer;
use super::layers::Layer;
use super::shaders;
use super::terrain_bindings::{heightmap_bind_group, tile_atlas_bind_group, tile_atlas_layout};
use super::terrain_late::LateNodes;
pub use super::terrain_pipeline::patch_indices;
use super::terrain_pipeline::{create_pipeline, Fragment, NodePass};
use super::terrain_program::TerrainProgram;
use super::terrain_shade::{Shading, TerrainShade};
use super::tile_atlas::TileAtlas;
use super::upload_version::UploadVersion;
use crate::camera::Camera;
use crate::terrain::select::Selection;
use crate::terrain::tiles::stream::StreamedTerrain;
use crate::terrain::Terrain;
use crate::visibility::frame_depth::{NodeBox, TerrainDeferral};

/// The heightmap does not fit this device.
#[derive(Debug, thiserror::Error)]
#[error("heightmap grid {side}x{side} exceeds this adapter's largest 2D texture (limit max_texture_dimension_2d = {max}); down-sample the heightmap or use a larger adapter")]
pub struct TextureTooLarge {
    pub side: u32,
    pub max: u32,
}

/// The LOD-levels view's colour per quadtree depth (repeating), as `lod_colour` in
/// `shaders/terrain.wgsl` has it (the overlay's legend; a test compares the two).
pub const LOD_PALETTE: [[f32; 3]; 10] = [
    [0.9, 0.2, 0.2],
    [0.9, 0.6, 0.1],
    [0.8, 0.9, 0.2],
    [0.2, 0.8, 0.3],
    [0.2, 0.6, 0.9],
    [0.6, 0.3, 0.9],
    [0.9, 0.9, 0.9],
    [0.1, 0.9, 0.9],
    [0.9, 0.3, 0.7],
    [0.5, 0.3, 0.1],
];

/// What the pass draws beyond plain shading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TerrainDebugView {
    #[default]
    Shaded,
    /// Colour by quadtree depth.
    LodLevels,
    /// The AO visibility V alone, as grey (linear), on every surface.
    AmbientOcclusion,
}

/// GPU state of the terrain: height and normal textures, the patch, the per-node instance buffer.
pub struct TerrainPass {
    /// The patches depth-only, for the deferred shading.
    depth_pipeline: wgpu::RenderPipeline,
    /// Shaded as drawn, made the first time the LOD-colour view is asked for (or on GL, whose
    /// depth is too coarse far away to rebuild points from).
    forward_pipeline: Option<wgpu::RenderPipeline>,
    /// The same drawing lines, made the first time the wireframe view is asked for.
    wireframe_pipeline: Option<wgpu::RenderPipeline>,
    wireframe: bool,
    /// This frame shades as drawn (LOD colours, wireframe, GL), not deferred.
    forward: bool,
    /// Points rebuilt from depth are precise on this device (see [`Gpu::depth_is_precise`]).
    depth_is_precise: bool,
    shade: TerrainShade,
    /// Group 1's layout and the imagery it binds (kept to make the group again when a streamed
    /// terrain's atlas grows).
    layout: wgpu::BindGroupLayout,
    imagery_view: wgpu::TextureView,
    pipeline_layout: wgpu::PipelineLayout,
    depth_format: wgpu::TextureFormat,
    /// Built with the object-shadow code (the scene has trees or buildings).
    object_shadows: bool,
    /// This frame's nodes and uniform.
    upload: UploadVersion,
    bind_group: wgpu::BindGroup,
    uniform: wgpu::Buffer,
    index_buffer: wgpu::Buffer,
    index_count: u32,
    /// The first pass's nodes.
    instances: InstanceBuffer<NodeInstance>,
    instance_count: u32,
    /// The second pass's.
    late: LateNodes,
    patch_cells: u32,
    side: u32,
    spacing_m: glam::DVec2,
    origin_m: DVec3,
    height_range_m: (f32, f32),
    /// The imagery's north-west corner (local metres) and 1 / its size; `None`: no imagery.
    imagery_placement: Option<(glam::DVec2, glam::DVec2)>,
    imagery_tiling: Tiling,
    /// The terrain program: heights held whole, or streamed; imagery or not.
    program: TerrainProgram,
    /// A streamed terrain's GPU tiles, and the stream they come from.
    tiles: Option<(TileAtlas, Arc<StreamedTerrain>)>,
}

/// Where a drawn terrain's samples lie: its grid's size, spacing, origin and height range.
struct DrawnGrid {
    side: u32,
    spacing_m: glam::DVec2,
    origin_m: DVec3,
    height_range_m: (f32, f32),
}

impl DrawnGrid {
    fn of(terrain: &Terrain) -> Self {
        match &terrain.stream {
            Some(s) => {
                let p = &s.set.index.params;
                let [lo, hi] = s.set.index.height_range_m;
                Self {
                    side: p.side,
                    spacing_m: glam::DVec2::from(p.spacing_m),
                    origin_m: DVec3::from(p.origin_m),
                    height_range_m: (lo, hi),
                }
            }
            None => {
                let h = &terrain.heightmap;
                Self {
                    side: h.side(),
                    spacing_m: h.spacing_m(),
                    origin_m: h.origin_m(),
                    height_range_m: h.height_range_m(),
                }
            }
        }
    }
}

impl TerrainPass {
    pub fn new(
        gpu: &Gpu,
        frame_layout: &wgpu::BindGroupLayout,
        shadow_layout: &wgpu::BindGroupLayout,
        terrain: &Terrain,
        depth_format: wgpu::TextureFormat,
        object_shadows: bool,
    ) -> Result<Self, TextureTooLarge> {
        let device = &gpu.device;
        let grid = DrawnGrid::of(terrain);
        let max = device.limits().max_texture_dimension_2d;
        if terrain.stream.is_none() && grid.side > max {
            return Err(TextureTooLarge {
                side: grid.side,
                max,
            });
        }
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("TerrainPass::uniform"),
            size: std::mem::size_of::<TerrainUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let imagery = ImageryTexture::new(gpu, terrain.imagery.as_deref());
        let (source, tiles, (layout, bind_group)) = match &terrain.stream {
            Some(stream) => {
                let atlas = TileAtlas::new(gpu, stream, &terrain.heightmap);
                let layout = tile_atlas_layout(gpu);
                let group = tile_atlas_bind_group(gpu, &layout, &atlas, &uniform, &imagery.view);
                let tiles = Some((atlas, stream.clone()));
                (shaders::TERRAIN_TILES, tiles, (layout, group))
            }
            None => (
                shaders::TERRAIN,
                None,
                heightmap_bind_group(gpu, &terrain.heightmap, &uniform, &imagery.view),
            ),
        };
        let program = TerrainProgram::new(source, imagery.placement.is_some());
        let patch_cells = terrain.drawn_pyramid().patch_cells();
        let indices = patch_indices(patch_cells);
        let index_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("TerrainPass::patch_indices"),
            contents: bytemuck::cast_slice(&indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("TerrainPass::pipeline_layout"),
            bind_group_layouts: &[Some(frame_layout), Some(&layout), Some(shadow_layout)],
            immediate_size: 0,
        });
        let depth_pipeline = create_pipeline(
            gpu,
            &pipeline_layout,
            depth_format,
            NodePass::First,
            wgpu::PolygonMode::Fill,
            Fragment::DepthOnly,
            program,
        );
        let shade = TerrainShade::new(
            gpu,
            frame_layout,
            &layout,
            shadow_layout,
            object_shadows,
            program,
        );
        Ok(Self {
            depth_pipeline,
            forward_pipeline: None,
            wireframe_pipeline: None,
            wireframe: false,
            forward: false,
            depth_is_precise: gpu.depth_is_precise(),
            shade,
            layout,
            imagery_view: imagery.view.clone(),
            pipeline_layout,
            depth_format,
            object_shadows,
            upload: UploadVersion::default(),
            bind_group,
            uniform,
            index_buffer,
            index_count: indices.len() as u32,
            instances: InstanceBuffer::new(gpu, "TerrainPass::instances", 256),
            instance_count: 0,
            late: LateNodes::new(gpu),
            patch_cells,
            side: grid.side,
            spacing_m: grid.spacing_m,
            origin_m: grid.origin_m,
            height_range_m: grid.height_range_m,
            imagery_placement: imagery.placement,
            imagery_tiling: imagery.tiling,
            program,
            tiles,
        })
    }

    /// Uploads this frame's nodes and the camera-relative anchor: the first pass's, all but
    /// those `deferral` has waiting for the frame-depth test ([`TerrainPass::prepare_late`]).
    pub fn prepare(
        &mut self,
        gpu: &Gpu,
        camera: &Camera,
        selection: &Selection,
        deferral: &TerrainDeferral,
        terrain: &Terrain,
        options: &super::RenderOptions,
    ) {
        let pyramid = terrain.drawn_pyramid();
        if let Some((atlas, stream)) = &mut self.tiles {
            let generation = atlas.generation();
            atlas.sync(gpu, stream, selection);
            if atlas.generation() != generation {
                self.bind_group = tile_atlas_bind_group(
                    gpu,
                    &self.layout,
                    atlas,
                    &self.uniform,
                    &self.imagery_view,
                );
            }
        }
        let max_snap = if options.stitch_seams {
            1u32 << pyramid.leaf_depth()
        } else {
            1
        };
        let instances: Vec<NodeInstance> = selection
            .nodes
            .iter()
            .map(|n| {
                let (x, z) = pyramid.origin_sample(n.id);
                NodeInstance {
                    origin_sample: [x as i32, z as i32],
                    stride_depth: [pyramid.stride(n.id.depth), n.id.depth],
                    snap: n
                        .neighbour_coarser_by
                        .map(|k| (1u32 << k.min(31)).min(max_snap)),
                    fallback_height_m: if n.min_height_m.is_finite() {
                        n.min_height_m
                    } else {
                        0.0
                    },
                    _pad: [0.0; 3],
                }
            })
            .collect();
        // What the layer holds does not depend on which pass drew each node.
        let mut snapshot: Vec<u8> = bytemuck::cast_slice(&instances).to_vec();
        let first = self.late.split(instances, deferral);
        self.instances.write(gpu, &first);
        self.instance_count = first.len() as u32;
        self.shade.prepare(gpu, options.shadows);
        self.wireframe = options.wireframe && gpu.supports_wireframe();
        self.forward = self.wireframe
            || options.debug_view == TerrainDebugView::LodLevels
            || !self.depth_is_precise;
        let shaded = Fragment::Shaded {
            object_shadows: self.object_shadows,
        };
        if self.wireframe && self.wireframe_pipeline.is_none() {
            self.wireframe_pipeline = Some(create_pipeline(
                gpu,
                &self.pipeline_layout,
                self.depth_format,
                NodePass::First,
                wgpu::PolygonMode::Line,
                shaded,
                self.program,
            ));
        }
        if self.forward && self.forward_pipeline.is_none() {
            self.forward_pipeline = Some(create_pipeline(
                gpu,
                &self.pipeline_layout,
                self.depth_format,
                NodePass::First,
                wgpu::PolygonMode::Fill,
                shaded,
                self.program,
            ));
        }
        let uniform = self.uniform_for(camera, options.debug_view);
        gpu.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&uniform));
        snapshot.extend_from_slice(bytemuck::bytes_of(&uniform));
        if let Some((atlas, _)) = &self.tiles {
            snapshot.extend_from_slice(&atlas.version().to_le_bytes());
        }
        self.upload.record(snapshot);
    }

    /// The version of this frame's nodes and uniform: equal to an earlier frame's exactly when it
    /// uploaded the same.
    pub fn upload_version(&self) -> u64 {
        self.upload.current()
    }

    /// The anchor is the grid sample nearest the camera: positions are `(g − anchor)·spacing + offset`,
    /// with the small offset computed in f64.
    fn uniform_for(&self, camera: &Camera, debug_view: TerrainDebugView) -> TerrainUniform {
        let local = camera.position_m - self.origin_m;
        let last = f64::from(self.side - 1);
        let ax = (local.x / self.spacing_m.x).round().clamp(0.0, last);
        let az = (local.z / self.spacing_m.y).round().clamp(0.0, last);
        let anchor_world =
            self.origin_m + DVec3::new(ax * self.spacing_m.x, 0.0, az * self.spacing_m.y);
        let offset: Vec3 = (anchor_world - camera.position_m).as_vec3();
        let tiles = self
            .tiles
            .as_ref()
            .map_or(Default::default(), |(atlas, _)| atlas.params);
        TerrainUniform {
            world_rel_from_clip: camera.clip_from_world_rel().inverse().to_cols_array_2d(),
            anchor_offset_m: offset.to_array(),
            inv_side: match &self.tiles {
                Some((atlas, _)) => 1.0 / atlas.params.proxy_side as f32,
                None => 1.0 / self.side as f32,
            },
            anchor_sample: [ax as i32, az as i32],
            spacing_m: [self.spacing_m.x as f32, self.spacing_m.y as f32],
            patch_cells: self.patch_cells,
            debug_view: match debug_view {
                TerrainDebugView::Shaded | TerrainDebugView::AmbientOcclusion => 0,
                TerrainDebugView::LodLevels => 1,
            },
            side: self.side,
            imagery_on: u32::from(self.imagery_placement.is_some()),
            height_range_m: [self.height_range_m.0, self.height_range_m.1],
            imagery_min_m: self
                .imagery_placement
                .map_or([0.0; 2], |(min, _)| min.as_vec2().to_array()),
            imagery_inv_size_m: self
                .imagery_placement
                .map_or([0.0; 2], |(_, inv)| inv.as_vec2().to_array()),
            imagery_texels: pair(self.imagery_tiling.image),
            imagery_tile_texels: pair(self.imagery_tiling.tile),
            imagery_content_texels: pair(self.imagery_tiling.content),
            imagery_border_texels: self.imagery_tiling.border as f32,
            imagery_tiles_x: self.imagery_tiling.tiles.0,
            imagery_tiles_y: self.imagery_tiling.tiles.1,
            tile_cells_log2: tiles.tile_cells_log2,
            finest_level: tiles.finest_level,
            page_side: tiles.page_side,
            proxy_stride_log2: tiles.proxy_stride_log2,
            _pad_end: 0,
        }
    }

    /// Records the first pass's instanced draw: depth only, or shaded as drawn in the LOD-colour
    /// and wireframe views (and on GL).
    pub fn record(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        frame_bind_group: &wgpu::BindGroup,
        shadow_bind_group: &wgpu::BindGroup,
    ) {
        let pipeline = self.shaded_pipeline().unwrap_or(&self.depth_pipeline);
        let instances = (self.instances.slice(), self.instance_count);
        self.draw(
            pass,
            pipeline,
            instances,
            [frame_bind_group, shadow_bind_group],
        );
    }

    /// Uploads the nodes the frame-depth test left of those that waited (`survivors`, which
    /// cover `pixels` of a `size` screen; empty: anywhere), for [`TerrainPass::record_late`];
    /// makes what drawing them needs the first time.
    pub fn prepare_late(
        &mut self,
        gpu: &Gpu,
        survivors: &[NodeBox],
        pixels: &[[u32; 4]],
        size: (u32, u32),
    ) {
        self.late.prepare(gpu, survivors, pixels, size);
        if self.late.count() == 0 || self.wireframe {
            return;
        }
        let object_shadows = self.object_shadows;
        let shaded = self.forward.then_some(Fragment::Shaded { object_shadows });
        let parts = (&self.pipeline_layout, self.depth_format, self.program);
        self.late
            .make_pipeline(gpu, parts, shaded.unwrap_or(Fragment::DepthMarked));
        if !self.forward {
            self.shade.prepare_marked(gpu);
        }
    }

    /// Whether the second pass draws terrain nodes.
    pub fn has_late_nodes(&self) -> bool {
        self.late.count() > 0
    }

    /// Whether the second pass's nodes are drawn depth and mark, into the pass of
    /// [`TerrainPass::mark_view`], and shaded by [`TerrainPass::record_late_shading`] (else they
    /// go shaded, as the first pass's, into the second pass's layer pass).
    pub fn late_shades_deferred(&self) -> bool {
        self.has_late_nodes() && !self.forward
    }

    /// The second pass's nodes, winning depth ties (`NodePass::Second`): shaded as drawn where
    /// the first pass shades so (GL, the LOD-colour view), else depth and mark; a wireframe is
    /// drawn with the first pass's pipeline.
    pub fn record_late(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        frame_bind_group: &wgpu::BindGroup,
        shadow_bind_group: &wgpu::BindGroup,
    ) {
        let pipeline = match self.wireframe {
            true => self.wireframe_pipeline.as_ref(),
            false => self.late.pipeline(self.forward),
        };
        let Some(pipeline) = pipeline else {
            return;
        };
        let instances = (self.late.slice(), self.late.count());
        self.draw(
            pass,
            pipeline,
            instances,
            [frame_bind_group, shadow_bind_group],
        );
    }

    /// Where the second pass's nodes mark the pixels they win (once the layers are made).
    pub fn mark_view(&self) -> Option<&wgpu::TextureView> {
        self.shade.mark_view()
    }

    /// Shades the pixels the second pass's nodes marked, over the first pass's colour.
    pub fn record_late_shading(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        layer: &Layer,
        frame_bind_group: &wgpu::BindGroup,
        shadow_bind_group: &wgpu::BindGroup,
    ) {
        if self.late_shades_deferred() {
            let groups = [frame_bind_group, &self.bind_group, shadow_bind_group];
            let cells = Shading::Marked(&self.late.cells);
            self.shade.record(encoder, layer, groups, cells);
        }
    }

    /// The pipeline that shades as drawn this frame (wireframe, LOD colours, GL); `None` when the
    /// shading is deferred.
    fn shaded_pipeline(&self) -> Option<&wgpu::RenderPipeline> {
        match (&self.wireframe_pipeline, &self.forward_pipeline) {
            (Some(line), _) if self.wireframe => Some(line),
            (_, Some(forward)) if self.forward => Some(forward),
            _ => None,
        }
    }

    fn draw(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        pipeline: &wgpu::RenderPipeline,
        (instances, count): (wgpu::BufferSlice<'_>, u32),
        [frame_bind_group, shadow_bind_group]: [&wgpu::BindGroup; 2],
    ) {
        if count == 0 {
            return;
        }
        pass.push_debug_group("TerrainPass");
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, frame_bind_group, &[]);
        pass.set_bind_group(2, shadow_bind_group, &[]);
        pass.set_bind_group(1, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, instances);
        pass.set_index_buffer(self.index_buffer.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.index_count, 0, 0..count);
        pass.pop_debug_group();
    }

    /// Whether this frame draws the patches depth-only and shades them afterwards: then
    /// [`TerrainPass::record`] goes into a depth-only pass and [`TerrainPass::record_shading`]
    /// after it; otherwise (nothing to draw, or the views that shade as drawn) into a layer pass.
    pub fn shades_deferred(&self) -> bool {
        self.instance_count > 0 && !self.forward
    }

    /// Shades what [`TerrainPass::record`] drew depth-only into `layer` (its own render pass, after
    /// that one ended), clearing the rest of its colour to `clear`; only when
    /// [`TerrainPass::shades_deferred`].
    pub fn record_shading(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        layer: &Layer,
        frame_bind_group: &wgpu::BindGroup,
        shadow_bind_group: &wgpu::BindGroup,
        clear: wgpu::Color,
    ) {
        if !self.shades_deferred() {
            return;
        }
        let groups = [frame_bind_group, &self.bind_group, shadow_bind_group];
        self.shade
            .record(encoder, layer, groups, Shading::Every(clear));
    }

    /// Reads the static layer's depth `view` (`size` pixels) in the deferred shading (call when
    /// the layers are made).
    pub fn bind_depth(&mut self, gpu: &Gpu, view: &wgpu::TextureView, size: (u32, u32)) {
        self.shade.bind_depth(gpu, view, size);
    }

    /// A streamed terrain's GPU tiles.
    pub fn tile_atlas_stats(&self) -> Option<super::tile_atlas::AtlasStats> {
        self.tiles.as_ref().map(|(atlas, _)| atlas.stats())
    }

    /// Draw calls this pass issues this frame (each pass's patches, and the deferred shading's
    /// grid after them: whole in the first, a draw per run of cells in the second).
    pub fn draw_calls(&self) -> u32 {
        let shading = u32::from(!self.forward);
        let first = if self.instance_count == 0 {
            0
        } else {
            1 + shading
        };
        let late = if self.late.count() == 0 {
            0
        } else {
            1 + shading * self.late.cells.len() as u32
        };
        first + late
    }
}

/// A texel size as the shader's vec2<f32>.
fn pair((a, b): (u32, u32)) -> [f32; 2] {
    [a as f32, b as f32]
}
