//! A check of every shader for branches on uniforms alone (shaders/uniform_branch.wgsl says why
//! lavapipe makes them costly): a walk over each entry point's and function's naga IR.

use super::shaders::{ALL, UNIFORM_BRANCH};

/// The naga module of a WGSL source (a parse error panics with naga's report).
pub(super) fn parse(code: &str) -> naga::Module {
    naga::front::wgsl::parse_str(code).unwrap_or_else(|e| panic!("{}", e.emit_to_string(code)))
}

/// What an expression's value can vary with, from least to most.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
enum Varies {
    /// Literals, constants and overrides: fixed when the pipeline is made.
    Never,
    /// Also uniform buffers: what lavapipe would inline (shaders/uniform_branch.wgsl).
    PerDraw,
    /// Arguments, locals, builtins, texture queries, call results (counted so even where the
    /// value happens to be uniform: the check errs towards passing).
    PerInvocation,
}

fn varies(module: &naga::Module, f: &naga::Function, h: naga::Handle<naga::Expression>) -> Varies {
    use naga::Expression as E;
    let most = |hs: &[naga::Handle<naga::Expression>]| {
        hs.iter()
            .map(|&e| varies(module, f, e))
            .max()
            .unwrap_or(Varies::Never)
    };
    match &f.expressions[h] {
        E::Literal(_) | E::Constant(_) | E::Override(_) | E::ZeroValue(_) => Varies::Never,
        E::GlobalVariable(g)
            if module.global_variables[*g].space == naga::AddressSpace::Uniform =>
        {
            Varies::PerDraw
        }
        E::Load { pointer } => most(&[*pointer]),
        E::AccessIndex { base, .. } => most(&[*base]),
        E::Access { base, index } => most(&[*base, *index]),
        E::Splat { value, .. } => most(&[*value]),
        E::Swizzle { vector, .. } => most(&[*vector]),
        E::Compose { components, .. } => most(components),
        E::Unary { expr, .. } | E::As { expr, .. } => most(&[*expr]),
        E::Relational { argument, .. } => most(&[*argument]),
        E::Binary { left, right, .. } => most(&[*left, *right]),
        E::Select {
            condition,
            accept,
            reject,
        } => most(&[*condition, *accept, *reject]),
        E::Math {
            arg,
            arg1,
            arg2,
            arg3,
            ..
        } => {
            let rest: Vec<_> = [arg1, arg2, arg3].into_iter().flatten().copied().collect();
            most(&[*arg]).max(most(&rest))
        }
        _ => Varies::PerInvocation,
    }
}

/// The `if` statements of `block` (and the blocks inside it) whose condition varies per draw
/// at most and with a uniform (naga lowers `&&` and `||` to such `if`s too).
fn uniform_branches(
    module: &naga::Module,
    f: &naga::Function,
    block: &naga::Block,
    out: &mut usize,
) {
    use naga::Statement as S;
    for statement in block.iter() {
        match statement {
            S::Block(inner) => uniform_branches(module, f, inner, out),
            S::If {
                condition,
                accept,
                reject,
            } => {
                *out += usize::from(varies(module, f, *condition) == Varies::PerDraw);
                uniform_branches(module, f, accept, out);
                uniform_branches(module, f, reject, out);
            }
            S::Switch { cases, .. } => {
                for case in cases {
                    uniform_branches(module, f, &case.body, out);
                }
            }
            S::Loop {
                body, continuing, ..
            } => {
                *out += usize::from(bound_varies_per_draw(module, f, body));
                uniform_branches(module, f, body, out);
                uniform_branches(module, f, continuing, out);
            }
            _ => {}
        }
    }
}

/// Whether a loop's terminator (naga lowers `for` and `while` to a leading `if … { } else {
/// break; }`) compares the counter with a value that varies per draw at most and with a
/// uniform: lavapipe's inlining takes loop bounds too.
fn bound_varies_per_draw(module: &naga::Module, f: &naga::Function, body: &naga::Block) -> bool {
    let breaks = |b: &naga::Block| b.iter().any(|s| matches!(s, naga::Statement::Break));
    let terminator = body.iter().find_map(|s| match s {
        naga::Statement::Emit(_) => None,
        naga::Statement::If {
            condition,
            accept,
            reject,
        } if breaks(accept) || breaks(reject) => Some(Some(*condition)),
        _ => Some(None),
    });
    let Some(Some(condition)) = terminator else {
        return false;
    };
    let condition = match &f.expressions[condition] {
        naga::Expression::Unary { expr, .. } => *expr,
        _ => condition,
    };
    match &f.expressions[condition] {
        naga::Expression::Binary { left, right, .. } => [left, right]
            .iter()
            .any(|&&side| varies(module, f, side) == Varies::PerDraw),
        _ => false,
    }
}

/// Per function (and entry point) of `module`, how many `if`s and loop bounds test uniforms
/// alone.
fn uniform_branch_counts(module: &naga::Module) -> Vec<(String, usize)> {
    let functions = module.functions.iter().map(|(_, f)| f);
    let entries = module.entry_points.iter().map(|e| &e.function);
    functions
        .chain(entries)
        .map(|f| {
            let mut n = 0;
            uniform_branches(module, f, &f.body, &mut n);
            (f.name.clone().unwrap_or_default(), n)
        })
        .filter(|(_, n)| *n > 0)
        .collect()
}

#[test]
fn no_branch_tests_a_uniform_alone() {
    // lavapipe compiles such a shader again at every bind that changes what it would fold
    // (shaders/uniform_branch.wgsl); `opaque(flag, x)` is the form to use.
    let found: Vec<String> = ALL
        .iter()
        .map(|s| (s.file_name, parse(s.code)))
        .flat_map(|(file, m)| {
            uniform_branch_counts(&m)
                .into_iter()
                .map(move |(f, n)| format!("{file}: {f}: {n} branch(es) on a uniform alone"))
        })
        .collect();
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn a_branch_on_a_uniform_alone_is_found_and_opaque_passes() {
    let source = |condition: &str| {
        format!(
            "{}\nstruct U {{ flag: u32, limits: vec2<f32> }}\n@group(0) @binding(0) var<uniform> u: U;\n\
             @fragment fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {{\n\
             var c = vec4<f32>(0.0);\nif ({condition}) {{ c = vec4<f32>(1.0); }}\nreturn c;\n}}\n",
            UNIFORM_BRANCH.code
        )
    };
    let counts = |condition: &str| {
        let code = source(condition);
        uniform_branch_counts(&parse(&code))
    };
    assert_eq!(counts("u.flag == 1u"), vec![("fs".to_string(), 1)]);
    assert_eq!(
        counts("u.limits.x > u.limits.y * 2.0"),
        vec![("fs".to_string(), 1)]
    );
    assert!(counts("opaque(u.flag, p.w) == 1u").is_empty());
    assert!(counts("p.x > u.limits.x").is_empty());
    // naga lowers `&&` to an `if` on its left side.
    assert_eq!(
        counts("u.flag == 1u && p.x > 0.0"),
        vec![("fs".to_string(), 1)]
    );
    assert!(counts("p.x > 0.0 && u.flag == 1u").is_empty());
    // A loop bounded by a uniform (the statement goes where the condition would).
    let looped = |bound: &str| {
        counts(&format!(
            "true) {{}} for (var i = 0u; i < {bound}; i++) {{ c.x += 1.0; }} if (false"
        ))
    };
    assert_eq!(looped("u.flag"), vec![("fs".to_string(), 1)]);
    assert!(looped("opaque(u.flag, p.w)").is_empty());
    assert!(looped("4u").is_empty());
}
