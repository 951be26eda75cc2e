//! `prt inspect FILE`: a summary of a bake archive on stdout (header, tensors, value
//! ranges), after the reader's checks (version, checksum, sizes).

use std::path::PathBuf;

use prt_io::TensorData;

/// Arguments of `prt inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// A bake archive (`prt bake ...`, `prt merge`).
    file: PathBuf,
}

/// Runs `prt inspect`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let a = prt_io::read_archive(&args.file, &prt_io::ArchiveExpect::default())?;
    let h = &a.header;
    println!("file: {}", args.file.display());
    println!("kind: {} ({})", h.kind.name(), h.kind.describe());
    println!("format version: {}", h.format_version);
    println!("checksum: ok");
    println!("tool: {}", h.tool_version);
    println!("bands: {}", h.n_bands);
    println!(
        "items: {}..{} of {} (shard {}/{})",
        h.first_item,
        h.first_item + h.n_items,
        h.n_items_total,
        h.shard_index,
        h.shard_count
    );
    println!("seed: {}", h.seed);
    println!("samples: {}", h.n_samples);
    println!("mesh hash: {:016x}", h.mesh_hash);
    for (k, v) in &h.params {
        println!("param {k}: {v}");
    }
    for t in &a.tensors {
        let (dtype, lo, hi, mean) = match &t.data {
            TensorData::F32(v) => {
                let lo = v.iter().copied().fold(f32::INFINITY, f32::min);
                let hi = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64;
                ("f32", f64::from(lo), f64::from(hi), mean)
            }
            TensorData::U32(v) => {
                let lo = v.iter().copied().min().unwrap_or(0);
                let hi = v.iter().copied().max().unwrap_or(0);
                let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64;
                ("u32", f64::from(lo), f64::from(hi), mean)
            }
        };
        println!(
            "tensor {}: {dtype} {:?}, min {lo:.6}, max {hi:.6}, mean {mean:.6}",
            t.name, t.shape
        );
    }
    Ok(())
}
