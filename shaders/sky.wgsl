// Where the sky table (src/render/sky.rs, tabulated on the CPU from Preetham's clear-sky model) holds
// a direction: u = azimuth away from the sun's (0..π; the sky is symmetric about it), v = square root
// of the elevation over π/2 (rows crowd towards the horizon). Directions below the horizon read the
// horizon row. Self-contained; prepended by the shader registry.

const SKY_LUT_SIZE: vec2<f32> = vec2<f32>(128.0, 64.0);
const SKY_PI: f32 = 3.14159265;

fn sky_lut_uv(dir: vec3<f32>, sun: vec3<f32>) -> vec2<f32> {
    let elevation = asin(clamp(dir.y, 0.0, 1.0));
    let v = sqrt(elevation / (0.5 * SKY_PI));
    let a = atan2(dir.z, dir.x) - atan2(sun.z, sun.x);
    let u = abs(a - 2.0 * SKY_PI * round(a / (2.0 * SKY_PI))) / SKY_PI;
    // Texel centres sit at 0 and 1 of the tabulated range.
    return (vec2<f32>(u, v) * (SKY_LUT_SIZE - 1.0) + 0.5) / SKY_LUT_SIZE;
}

// Passes that read the sky per vertex draw the screen as a grid of quads (the sky's colour varies
// slowly across the screen): 32 × 18 quads, six vertices each.
const SKY_GRID: vec2<u32> = vec2<u32>(32u, 18u);

// Normalised device coordinates of vertex `index` of the sky grid.
fn sky_grid_ndc(index: u32) -> vec2<f32> {
    var corners = array<vec2<u32>, 6>(
        vec2<u32>(0u, 0u), vec2<u32>(1u, 0u), vec2<u32>(1u, 1u),
        vec2<u32>(0u, 0u), vec2<u32>(1u, 1u), vec2<u32>(0u, 1u),
    );
    let cell = index / 6u;
    let grid = vec2<u32>(cell % SKY_GRID.x, cell / SKY_GRID.x) + corners[index % 6u];
    let uv = vec2<f32>(grid) / vec2<f32>(SKY_GRID);
    return vec2<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0);
}
