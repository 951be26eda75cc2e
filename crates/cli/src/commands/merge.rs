//! `prt merge SHARD... --out T`: join the shard archives of one bake into the archive a
//! single-process bake writes (byte for byte). Refuses, naming the file, missing, duplicate
//! and mismatched shards; nothing is written then.

use std::path::PathBuf;

/// Arguments of `prt merge`.
#[derive(clap::Args)]
pub struct Args {
    /// Shard archives of one bake (`prt bake ... --shard i/N`), in any order.
    #[arg(required = true, num_args = 1..=usize::from(u16::MAX))]
    shards: Vec<PathBuf>,
    /// Output archive.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `prt merge`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    if let Some(same) = args.shards.iter().find(|s| {
        std::fs::canonicalize(s).ok() == std::fs::canonicalize(&args.out).ok() && s.exists()
    }) {
        anyhow::bail!(
            "{}: the output is also one of the shards; write the merge elsewhere",
            same.display()
        );
    }
    let merged = prt_io::merge_archives(&args.shards, &prt_io::ArchiveExpect::default())?;
    prt_io::write_archive(&args.out, &merged)?;
    let h = &merged.header;
    println!(
        "merged {} shards: {} archive of {} items; wrote {}",
        args.shards.len(),
        h.kind.name(),
        h.n_items,
        args.out.display()
    );
    Ok(())
}
