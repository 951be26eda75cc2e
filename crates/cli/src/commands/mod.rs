//! One module per subcommand.

pub mod bake;
pub mod bench;
pub mod bench_cull;
pub mod bench_shexp;
pub mod common;
pub mod inspect;
pub mod merge;
pub mod render;
pub mod sh_report;
pub mod shade_vertices;
pub mod shexp;
pub mod shexp_out;
pub mod spheres;
