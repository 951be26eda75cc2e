//! Generated code, checked in: written by `cargo run -p prt-xtask -- codegen` (the
//! generators live in `crates/xtask`, not in this crate), formatted with rustfmt, and
//! checked for staleness by `cargo nextest run -p prt-xtask`. Both files are generic
//! over [`crate::lanes::ShLane`]; the `f32` paths are their `f32` instantiations.
//!
//! - [`basis`]: the hard-coded basis for 1 to 8 bands (used by [`crate::eval_basis`]
//!   and [`crate::eval_basis_lanes`]).
//! - [`product`]: straight-line product and squaring kernels for
//!   [`crate::product::GENERATED_BANDS`] (used by [`crate::TripleProduct`]).

pub(crate) mod basis;
pub(crate) mod product;
