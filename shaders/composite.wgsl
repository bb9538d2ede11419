// Composite: the frame's final colour from the geometry pass's two targets and the blurred AO,
// colour + ambient · V (eq. 3), with V upsampled depth-aware to full resolution, and the sky
// (sky.wgsl, prepended) where nothing was drawn.

// Twin of `CompositeUniform` (src/render/gpu_data.rs).
struct CompositeUniform {
    // Camera-relative world direction from clip space (inverse of the frame's clip_from_world_rel).
    world_rel_from_clip: mat4x4<f32>,
    // Unit vector towards the sun.
    sun_dir: vec3<f32>,
    // 1 to draw the sky behind everything, 0 to keep the clear colour.
    draw_sky: u32,
    near_m: f32,
    pixels_per_ao_texel: f32,
    // 1 when AO is on.
    ao_on: u32,
    // 1 to show the AO visibility V alone.
    show_ao_alone: u32,
    // The eye's adaptation: multiplies the final colour (sky included); 1 in `render` and `bench`.
    eye_exposure: f32,
    // Size of the exposure meter's target (texels).
    meter_size: vec2<u32>,
};

@group(0) @binding(0) var<uniform> composite: CompositeUniform;
@group(0) @binding(1) var color_texture: texture_2d<f32>;
@group(0) @binding(2) var ambient_texture: texture_2d<f32>;
// A depth view bound as unfilterable float (GLSL cannot `textureLoad` a depth texture).
@group(0) @binding(3) var depth_texture: texture_2d<f32>;
// x = AO visibility V, y = view distance (m) of the surface it was computed for.
@group(0) @binding(4) var ao_texture: texture_2d<f32>;
@group(0) @binding(5) var sky_lut: texture_2d<f32>;
@group(0) @binding(6) var sky_sampler: sampler;

// Angular radius of the sun's disc (0.27°) as a cosine, and its radiance (clipped by the display).
const SUN_DISC_COS: f32 = 0.999989;
const SUN_DISC_RADIANCE: f32 = 20.0;

// The sky (interpolated from the vertices) with the sun's disc in unit direction `dir`.
fn sky_background(sky: vec3<f32>, dir: vec3<f32>) -> vec3<f32> {
    let disc = smoothstep(SUN_DISC_COS - 4.0e-6, SUN_DISC_COS, dot(dir, composite.sun_dir));
    return sky + vec3<f32>(disc * SUN_DISC_RADIANCE);
}

// The screen is drawn as the sky grid (sky.wgsl) so the sky table is read per vertex rather than
// per pixel; the view direction is interpolated exactly.

struct CompositeVs {
    @builtin(position) position: vec4<f32>,
    // The sky's colour at this vertex, and the camera-relative direction through it (not unit:
    // linear across the screen, normalised per pixel).
    @location(0) sky: vec3<f32>,
    @location(1) dir: vec3<f32>,
};

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> CompositeVs {
    let ndc = sky_grid_ndc(index);
    // A point on the near plane (reversed-Z: depth 1) gives the direction through this vertex.
    let p = composite.world_rel_from_clip * vec4<f32>(ndc, 1.0, 1.0);
    var out: CompositeVs;
    out.position = vec4<f32>(ndc, 0.0, 1.0);
    out.dir = p.xyz / p.w;
    let sun = composite.sun_dir;
    out.sky = textureSampleLevel(sky_lut, sky_sampler, sky_lut_uv(normalize(out.dir), sun), 0.0).rgb;
    return out;
}

// AO visibility at a full-resolution pixel at `distance` metres: the bilinear neighbours in the AO
// texture, each weighted by how close its surface's distance is to this pixel's, so AO does not
// bleed across silhouettes; the nearest in distance when none is close.
fn ambient_visibility(frag_xy: vec2<f32>, distance: f32) -> f32 {
    let size = vec2<f32>(textureDimensions(ao_texture));
    let q = frag_xy / composite.pixels_per_ao_texel - 0.5;
    let f = q - floor(q);
    // The 2×2 texels from floor(q), clamped at the edges, in two gathers (on a CPU rasteriser
    // each texel load costs what a gather of four does): x = (0, 1), y = (1, 1), z = (1, 0),
    // w = (0, 0) from the quad's top-left texel.
    let corner = (floor(q) + 1.0) / size;
    let gv = textureGather(0, ao_texture, sky_sampler, corner);
    let gd = textureGather(1, ao_texture, sky_sampler, corner);
    // In the order (0, 0), (1, 0), (0, 1), (1, 1): the nearest keeps the first of equals.
    let v = array<f32, 4>(gv.w, gv.z, gv.x, gv.y);
    let d = array<f32, 4>(gd.w, gd.z, gd.x, gd.y);
    var sum = 0.0;
    var total = 0.0;
    var nearest = 1.0;
    var nearest_gap = 1.0e30;
    for (var k = 0; k < 4; k++) {
        let i = k & 1;
        let j = k >> 1u;
        let bilinear = select(1.0 - f.x, f.x, i == 1) * select(1.0 - f.y, f.y, j == 1);
        let gap = abs(d[k] - distance);
        let w = bilinear * max(1.0 - gap / (0.05 * distance + 0.1), 0.0);
        sum += v[k] * w;
        total += w;
        if (gap < nearest_gap) {
            nearest_gap = gap;
            nearest = v[k];
        }
    }
    return select(nearest, sum / total, total > 1.0e-3);
}

@fragment
fn fs_composite(in: CompositeVs) -> @location(0) vec4<f32> {
    let frag = in.position;
    let pixel = vec2<i32>(floor(frag.xy));
    let color = textureLoad(color_texture, pixel, 0).rgb;
    let ambient = textureLoad(ambient_texture, pixel, 0).rgb;
    let depth = textureLoad(depth_texture, pixel, 0).r;
    if (depth <= 0.0 && composite.draw_sky == 1u) {
        return vec4<f32>(sky_background(in.sky, normalize(in.dir)) * composite.eye_exposure, 1.0);
    }
    var v = 1.0;
    if (opaque(composite.ao_on, frag.w) == 1u && depth > 0.0) {
        // Reversed-Z infinite far: depth = near / distance.
        v = ambient_visibility(frag.xy, composite.near_m / depth);
    }
    if (opaque(composite.show_ao_alone, frag.w) == 1u) {
        return vec4<f32>(select(vec3<f32>(v), color, depth <= 0.0), 1.0);
    }
    return vec4<f32>((color + ambient * v) * composite.eye_exposure, 1.0);
}

// Exposure metering (src/render/exposure_meter.rs): each texel of a small target is the mean log2
// luminance of 2 × 2 pixels spread over its block of the screen, as the composite would show them
// before the eye's adaptation (AO read at the nearest texel, sky from its table without the sun's
// disc, which a real eye does not average in either).
const METER_SAMPLES: i32 = 2;

// One triangle over the meter's small target (no sky grid: the meter reads the sky per sample).
@vertex
fn vs_meter(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_meter(@builtin(position) position: vec4<f32>) -> @location(0) vec4<f32> {
    let screen = vec2<f32>(textureDimensions(color_texture));
    let meter_size = vec2<f32>(composite.meter_size);
    let block = screen / meter_size;
    var sum = 0.0;
    for (var j = 0; j < METER_SAMPLES; j++) {
        for (var i = 0; i < METER_SAMPLES; i++) {
            let offset = (vec2<f32>(f32(i), f32(j)) + 0.5) / f32(METER_SAMPLES);
            let xy = (floor(position.xy) + offset) * block;
            let pixel = vec2<i32>(xy);
            let depth = textureLoad(depth_texture, pixel, 0).r;
            var c = vec3<f32>(0.0);
            if (depth <= 0.0) {
                let ndc = vec2<f32>(xy.x / screen.x * 2.0 - 1.0, 1.0 - xy.y / screen.y * 2.0);
                let p = composite.world_rel_from_clip * vec4<f32>(ndc, 1.0, 1.0);
                let uv = sky_lut_uv(normalize(p.xyz / p.w), composite.sun_dir);
                c = textureSampleLevel(sky_lut, sky_sampler, uv, 0.0).rgb;
            } else {
                let ao_size = vec2<i32>(textureDimensions(ao_texture));
                let t = min(vec2<i32>(xy / composite.pixels_per_ao_texel), ao_size - 1);
                let v = select(1.0, textureLoad(ao_texture, t, 0).x, composite.ao_on == 1u);
                c = textureLoad(color_texture, pixel, 0).rgb
                    + textureLoad(ambient_texture, pixel, 0).rgb * v;
            }
            sum += log2(max(dot(c, vec3<f32>(0.2126, 0.7152, 0.0722)), 1.0e-4));
        }
    }
    // Stored in 8 bits as (L − LOG2_MIN) / LOG2_SPAN (src/render/exposure_meter.rs).
    let mean = sum / f32(METER_SAMPLES * METER_SAMPLES);
    return vec4<f32>(clamp((mean + 16.0) / 20.0, 0.0, 1.0), 0.0, 0.0, 1.0);
}
