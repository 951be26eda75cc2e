//! One module per subcommand.

pub mod allfreq;
pub mod bake;
pub mod bench;
pub mod bench_allfreq;
pub mod bench_biscale;
pub mod bench_cull;
pub mod bench_gpu;
pub mod bench_ifield;
pub mod bench_overlap;
pub mod bench_shexp;
pub mod biscale;
pub mod btf;
pub mod common;
pub mod ifield;
pub mod ifield_gi;
pub mod inspect;
pub mod merge;
pub mod render;
pub mod sh_report;
pub mod shade_vertices;
pub mod shexp;
pub mod shexp_out;
pub mod spheres;
#[cfg(feature = "viewer")]
pub mod view;
