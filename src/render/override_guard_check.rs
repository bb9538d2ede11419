//! A check that code left out by an override constant is really behind it: every read of the
//! draped imagery (terrain.wgsl, `IMAGERY`) and of the billboard clouds' atlas (mesh.wgsl,
//! `BILLBOARD_CLOUDS`) sits inside an `if` on that override alone, so a pipeline built with it off
//! carries none of that code (a CPU rasteriser runs a branch whose lanes are all off anyway).
//! The guard must be the `if`'s whole condition: `IMAGERY && x` is lowered by naga to an `if` on a
//! local, which the driver's folding follows but this check does not.

use super::shaders::{ShaderSource, MESH, TERRAIN, TERRAIN_TILES};
use super::uniform_branch_check::parse;

/// A texture that only code under an override may read.
struct Guarded {
    texture: &'static str,
    guard: &'static str,
}

const IMAGERY: Guarded = Guarded {
    texture: "imagery",
    guard: "IMAGERY",
};

const ATLAS: Guarded = Guarded {
    texture: "atlas",
    guard: "BILLBOARD_CLOUDS",
};

/// Whether expression `h` of `f` reads the guarded texture.
fn reads_texture(
    m: &naga::Module,
    f: &naga::Function,
    h: naga::Handle<naga::Expression>,
    g: &Guarded,
) -> bool {
    use naga::Expression as E;
    let image = match &f.expressions[h] {
        E::ImageSample { image, .. } | E::ImageLoad { image, .. } | E::ImageQuery { image, .. } => {
            *image
        }
        _ => return false,
    };
    matches!(&f.expressions[image], E::GlobalVariable(v)
        if m.global_variables[*v].name.as_deref() == Some(g.texture))
}

/// Whether an `if` condition is the guard override itself.
fn is_guard(
    m: &naga::Module,
    f: &naga::Function,
    h: naga::Handle<naga::Expression>,
    g: &Guarded,
) -> bool {
    matches!(&f.expressions[h], naga::Expression::Override(o)
        if m.overrides[*o].name.as_deref() == Some(g.guard))
}

/// Whether `block` (not under the guard) reads the texture, directly or through a call to a
/// function that does so outside a guard of its own.
fn unguarded_read(m: &naga::Module, f: &naga::Function, block: &naga::Block, g: &Guarded) -> bool {
    use naga::Statement as S;
    block.iter().any(|statement| match statement {
        S::Emit(range) => range.clone().any(|h| reads_texture(m, f, h, g)),
        S::Call { function, .. } => {
            let callee = &m.functions[*function];
            unguarded_read(m, callee, &callee.body, g)
        }
        S::Block(inner) => unguarded_read(m, f, inner, g),
        S::If {
            condition,
            accept,
            reject,
        } => {
            (!is_guard(m, f, *condition, g) && unguarded_read(m, f, accept, g))
                || unguarded_read(m, f, reject, g)
        }
        S::Switch { cases, .. } => cases.iter().any(|c| unguarded_read(m, f, &c.body, g)),
        S::Loop {
            body, continuing, ..
        } => unguarded_read(m, f, body, g) || unguarded_read(m, f, continuing, g),
        _ => false,
    })
}

/// The entry points of `code` that read the texture outside its guard.
fn unguarded_entry_points(code: &str, g: &Guarded) -> Vec<String> {
    let m = parse(code);
    m.entry_points
        .iter()
        .filter(|e| unguarded_read(&m, &e.function, &e.function.body, g))
        .map(|e| e.name.clone())
        .collect()
}

#[test]
fn imagery_and_atlas_reads_are_all_behind_their_overrides() {
    let checks: [(ShaderSource, Guarded); 3] =
        [(TERRAIN, IMAGERY), (TERRAIN_TILES, IMAGERY), (MESH, ATLAS)];
    for (source, guarded) in checks {
        let found = unguarded_entry_points(source.code, &guarded);
        assert!(
            found.is_empty(),
            "{}: {} read outside `if ({})` in {found:?}",
            source.file_name,
            guarded.texture,
            guarded.guard
        );
        assert!(
            source
                .code
                .contains(&format!("override {}: bool", guarded.guard)),
            "{} declares no {}",
            source.file_name,
            guarded.guard
        );
    }
}

#[test]
fn a_read_outside_the_guard_is_found() {
    let source = |body: &str| {
        format!(
            "override IMAGERY: bool = true;\n\
             @group(0) @binding(0) var imagery: texture_2d<f32>;\n\
             @group(0) @binding(1) var other: texture_2d<f32>;\n\
             fn read(p: vec2<i32>) -> vec4<f32> {{ return textureLoad(imagery, p, 0); }}\n\
             @fragment fn fs(@builtin(position) q: vec4<f32>) -> @location(0) vec4<f32> {{\n\
             let p = vec2<i32>(q.xy);\nvar c = vec4<f32>(0.0);\n{body}\nreturn c;\n}}\n"
        )
    };
    let found = |body: &str| unguarded_entry_points(&source(body), &IMAGERY);
    assert_eq!(
        found("c = textureLoad(imagery, p, 0);"),
        vec!["fs".to_string()]
    );
    assert_eq!(found("c = read(p);"), vec!["fs".to_string()]);
    assert_eq!(
        found("if (q.x > 0.0) { c = read(p); }"),
        vec!["fs".to_string()]
    );
    assert_eq!(
        found("if (IMAGERY && q.x > 0.0) { c = read(p); }"),
        vec!["fs".to_string()]
    );
    assert_eq!(
        found("if (!IMAGERY) { } else { c = read(p); }"),
        vec!["fs".to_string()]
    );
    assert!(found("if (IMAGERY) { c = read(p); }").is_empty());
    assert!(
        found("if (IMAGERY) { if (q.x > 0.0) { c = textureLoad(imagery, p, 0); } }").is_empty()
    );
    assert!(found("c = textureLoad(other, p, 0);").is_empty());
}
