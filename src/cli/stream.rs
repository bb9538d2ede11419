//! `StreamArgs`: the budgets a streamed tile set is drawn under (`render`, `view`).

use anyhow::{bail, Result};
use clap::Args;

use crate::terrain::tiles::stream::{
    StreamBudget, DEFAULT_GPU_TILE_BUDGET_BYTES, DEFAULT_LOADERS, DEFAULT_TILE_BUDGET_BYTES,
};

const MIB: u64 = 1 << 20;

/// Budgets for a tile set (`--heightmap DIR|URL`, or a scene's `[terrain] tiles`).
#[derive(Debug, Args, Clone)]
pub struct StreamArgs {
    /// RAM for a streamed tile set's tiles, MiB (the least recently used tile is evicted first).
    #[arg(long, default_value_t = DEFAULT_TILE_BUDGET_BYTES / MIB)]
    pub tile_budget_mib: u64,
    /// GPU memory for its tile atlas, MiB (a 257² tile's slot is 528 KiB; the smaller budget, in
    /// tiles, binds both).
    #[arg(long, default_value_t = DEFAULT_GPU_TILE_BUDGET_BYTES / MIB)]
    pub gpu_tile_budget_mib: u64,
    /// Threads reading tiles (from disk or over HTTP).
    #[arg(long, default_value_t = DEFAULT_LOADERS)]
    pub tile_loaders: usize,
}

impl StreamArgs {
    pub fn budget(&self) -> Result<StreamBudget> {
        if self.tile_budget_mib == 0 || self.gpu_tile_budget_mib == 0 {
            bail!("--tile-budget-mib and --gpu-tile-budget-mib must be at least 1 (MiB)");
        }
        if !(1..=64).contains(&self.tile_loaders) {
            bail!("--tile-loaders {} must be 1 to 64", self.tile_loaders);
        }
        let bytes = |mib: u64| mib.saturating_mul(MIB);
        Ok(StreamBudget {
            ram_bytes: bytes(self.tile_budget_mib),
            gpu_bytes: bytes(self.gpu_tile_budget_mib),
            loaders: self.tile_loaders,
        })
    }
}
