// Branches (and loop bounds) that test a uniform alone go through `opaque`: lavapipe (Mesa 22.3,
// Vulkan on the CPU) inlines the uniforms such a branch tests into a copy of the shader and
// compiles that copy at binds that mark the uniforms dirty, for as long as the first fold removed
// half the shader — for the terrain's shading and the trees' fragment shader that was a new LLVM
// compile every frame (a third of the viewer's CPU time on the default scene). Tying the
// value to a per-invocation one that is never below -3e38 (a position, a distance) leaves it
// unchanged but makes the branch per-invocation to the driver, at the cost of one compare.
// A unit test (`no_branch_tests_a_uniform_alone`, src/render/uniform_branch_check.rs) finds any `if` on uniforms
// alone, `&&` and `||` included (naga lowers them to `if`s); `tests/cli.rs` checks that a flight on
// lavapipe does not compile new shader variants frame after frame. Prepended by the registry to
// the files that use it.
fn opaque(uniform_value: u32, per_invocation: f32) -> u32 {
    return uniform_value + u32(per_invocation < -3.0e38);
}
