//! `heritage-lod tree`: a procedural tree to `.glb`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

use crate::mesh::tree_gen::{generate_tree, TreeKind, TreeParams};

#[derive(Debug, Args)]
pub struct TreeArgs {
    #[arg(long, value_enum, default_value = "broadleaf")]
    pub kind: TreeKind,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Triangle count to aim for (met within 2).
    #[arg(long, default_value_t = crate::mesh::tree_gen::PAPER_TREE_TRIANGLES, value_parser = super::values::tree_triangles)]
    pub triangles: u32,
    /// Height, metres.
    #[arg(long, default_value_t = 14.0, value_parser = super::values::tree_height, allow_hyphen_values = true)]
    pub height: f32,
    /// Output `.glb`.
    #[arg(long, default_value = "tree.glb")]
    pub out: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub overwrite: bool,
}

pub(super) fn run_tree(args: &TreeArgs) -> Result<()> {
    if args.out.exists() && !args.overwrite {
        bail!(
            "{}: already exists; pass --overwrite to replace it",
            args.out.display()
        );
    }
    let tree = generate_tree(&TreeParams {
        kind: args.kind,
        seed: args.seed,
        target_triangles: args.triangles,
        height_m: args.height,
    });
    crate::mesh::glb_write::write_glb(&tree, &args.out)
        .with_context(|| format!("{}: cannot write", args.out.display()))?;
    println!(
        "{}: {:?} tree, {} triangles, {} vertices",
        args.out.display(),
        args.kind,
        tree.triangle_count(),
        tree.vertices.len()
    );
    Ok(())
}
