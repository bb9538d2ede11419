//! A model on the GPU: its levels' buffers, its texture array, its atlas (billboard clouds, then
//! the impostor's views, captured here from level 0 when the model has them) and its bind group.

use wgpu::util::DeviceExt;

use super::gpu::Gpu;
use super::gpu_data::ModelUniform;
use super::impostor_capture::{impostor_views, CaptureInputs, ImpostorError};
use super::mesh_data::{model_uniform, upload_levels, LevelRange};
use super::texture_array::{array_layer_count, atlas_mip_chain, mip_chain, upload_array};
use crate::mesh::impostor_views::COLOUR_LAYERS;
use crate::mesh::{alpha_mode, AlphaMode};
use crate::scene::model::{Model, ModelRole};

pub(super) struct GpuModel {
    pub vertices: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub levels: Vec<LevelRange>,
    pub bind_group: wgpu::BindGroup,
    /// Radius of the model's bounding sphere, model units.
    pub radius: f32,
    /// Whether any material is alpha-tested (leaf cards; see `MeshPass::takes_prepass`).
    pub has_cards: bool,
    /// A tree (its levels 2+ are the far ones `--leave-out far-trees` names).
    pub is_tree: bool,
}

impl GpuModel {
    /// The model's buffers and bind group, with its impostor's views captured into its atlas when
    /// it has them (`capture`: the capture pipeline and its frame layout). An impostor that cannot
    /// be made is an error, not a warning: the selection would still draw the model's cards.
    pub fn upload(
        gpu: &Gpu,
        model: &Model,
        model_layout: &wgpu::BindGroupLayout,
        sampler: &wgpu::Sampler,
        capture: Option<&(wgpu::RenderPipeline, &wgpu::BindGroupLayout)>,
    ) -> Result<Self, ImpostorError> {
        let (vertices, indices, levels) = upload_levels(gpu, model);
        let chains: Vec<Vec<image::RgbaImage>> =
            model.chain.textures.iter().map(mip_chain).collect();
        let textures = upload_array(gpu, "MeshPass::textures", &chains);
        let mut atlas_chains: Vec<Vec<image::RgbaImage>> =
            model.chain.atlas.iter().map(atlas_mip_chain).collect();
        let mut atlas = upload_array(gpu, "MeshPass::atlas", &atlas_chains);
        let mut uniform = model_uniform(model);
        if let (Some(cards), Some((pipeline, frame_layout))) = (model.impostor_cards(), capture) {
            check_atlas_layers(gpu, model, atlas_chains.len() as u32)?;
            let model_bind =
                model_bind_group(gpu, model_layout, sampler, (&textures, &atlas), &uniform);
            let inputs = CaptureInputs {
                pipeline,
                frame_layout,
                model_bind: &model_bind,
                vertices: &vertices,
                indices: &indices,
                level: &levels[0],
            };
            let views =
                impostor_views(gpu, &inputs, model, cards).map_err(|message| ImpostorError {
                    model: model.name.clone(),
                    message,
                })?;
            uniform.impostor_layer = atlas_chains.len() as u32;
            atlas_chains.extend(views.iter().map(atlas_mip_chain));
            atlas = upload_array(gpu, "MeshPass::atlas", &atlas_chains);
        }
        let bind_group =
            model_bind_group(gpu, model_layout, sampler, (&textures, &atlas), &uniform);
        Ok(Self {
            vertices,
            indices,
            levels,
            bind_group,
            radius: model.bounding_radius(),
            has_cards: model.chain.levels.iter().any(|l| {
                l.mesh
                    .vertices
                    .iter()
                    .any(|v| alpha_mode(v.material) == AlphaMode::Mask)
            }),
            is_tree: model.role == ModelRole::Tree,
        })
    }

    /// Mesh level `level`, the coarsest standing in for a level the model lacks.
    pub fn level(&self, level: u32) -> Option<&LevelRange> {
        self.levels
            .get(level as usize)
            .or_else(|| self.levels.last())
    }

    /// Whether mesh level `level` (as [`GpuModel::level`] picks it) reads the atlas.
    pub fn level_reads_atlas(&self, level: u32) -> bool {
        self.level(level).is_some_and(|l| l.reads_atlas)
    }
}

/// Refuses an atlas the adapter cannot hold: the clouds' layers and the impostor's colour and
/// normal layers in one array.
fn check_atlas_layers(gpu: &Gpu, model: &Model, cloud_layers: u32) -> Result<(), ImpostorError> {
    let needed = array_layer_count(cloud_layers + 2 * COLOUR_LAYERS);
    let limit = gpu.device.limits().max_texture_array_layers;
    if needed > limit {
        return Err(ImpostorError {
            model: model.name.clone(),
            message: format!(
                "its atlas needs {needed} texture array layers ({cloud_layers} for billboard clouds, {} for the impostor's views); the adapter allows {limit}",
                2 * COLOUR_LAYERS
            ),
        });
    }
    Ok(())
}

fn model_bind_group(
    gpu: &Gpu,
    layout: &wgpu::BindGroupLayout,
    sampler: &wgpu::Sampler,
    (textures, atlas): (&wgpu::TextureView, &wgpu::TextureView),
    uniform: &ModelUniform,
) -> wgpu::BindGroup {
    let buffer = gpu
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("MeshPass::model_uniform"),
            contents: bytemuck::bytes_of(uniform),
            usage: wgpu::BufferUsages::UNIFORM,
        });
    gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("MeshPass::model_bind_group"),
        layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: buffer.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::TextureView(textures),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: wgpu::BindingResource::Sampler(sampler),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: wgpu::BindingResource::TextureView(atlas),
            },
        ],
    })
}
