//! The per-receiver bake driver: one loop that every per-vertex (per-receiver) bake runs on.
//!
//! A bake is a function of one receiver — its position, normal, ray origin and its own
//! random stream — that fills a fixed-width record (or returns a value). The driver owns
//! everything around that function:
//!
//! - **Receivers** ([`Receivers`]): positions and normals, borrowed.
//! - **Settings** ([`BakeSettings`]): samples per receiver, seed, ray offset along the
//!   normal, and the [`Shard`] to compute.
//! - **Shards** ([`Shard`], `"i/N"`): shard `i` of `N` covers the contiguous receiver range
//!   `[⌊n·i/N⌋, ⌊n·(i+1)/N⌋)` ([`Shard::range`]), so concatenating the shards `0..N` in order
//!   gives every receiver exactly once, in order.
//! - **Streams**: receiver `g` (its *global* index, not its index in the shard) draws from
//!   `Rng::for_item(seed, g)`. Together with receivers that never share state, this makes
//!   a bake bit-identical at any thread count and for any shard split.
//! - **Progress**: `progress(done, total)` over the shard's receivers, called from worker
//!   threads about every 1 % and once at the end.
//!
//! Entry points: [`bake_records`] (a `stride`-wide record per receiver in one flat
//! `Vec<T>`, the shape of transfer vectors and SH logs) and [`bake_items`] (any value per
//! receiver). Both use rayon inside.
//!
//! What this crate does not do: no IO (archives are `prt-io`'s), no ray casting of its own
//! (closures capture a `&dyn prt_accel::Occluder` or a BVH), no cross-receiver passes
//! (interreflection bounces gather from other receivers, so they run over the whole set).

use std::fmt;
use std::ops::Range;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use prt_geom::Rng;
use prt_scene::TriangleMesh;
use rayon::prelude::*;

/// Most shards a bake may be split into: far above any cluster's array size, low enough that
/// a typo (`1/4000000000`) is caught.
pub const MAX_SHARDS: u32 = 1 << 16;

/// Receivers per rayon task in [`bake_records`]: at 256 rays per receiver a task casts
/// ≥ 16k rays, enough to amortise scheduling.
const CHUNK: usize = 64;

/// One part `index` of `count` equal contiguous parts of a bake (`"i/N"`, `0 ≤ i < N`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Shard {
    /// Which part, `0..count`.
    pub index: u32,
    /// How many parts, `1..=MAX_SHARDS`.
    pub count: u32,
}

/// Why a shard was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// Not of the form `i/N` with two unsigned integers.
    #[error("shard {0:?} is not of the form i/N (for example 0/4)")]
    Syntax(String),
    /// `N` is 0 or above [`MAX_SHARDS`].
    #[error("shard count {0} must be between 1 and {MAX_SHARDS}")]
    Count(u32),
    /// `i ≥ N`.
    #[error("shard index {index} must be below the shard count {count} (shards are 0/{count} to {last}/{count})", last = count - 1)]
    Index {
        /// The index given.
        index: u32,
        /// The count given.
        count: u32,
    },
}

impl Shard {
    /// The whole bake as one shard, `0/1`.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`, checked (`1 ≤ count ≤ MAX_SHARDS`, `index < count`).
    pub fn new(index: u32, count: u32) -> Result<Self, ShardError> {
        if count == 0 || count > MAX_SHARDS {
            return Err(ShardError::Count(count));
        }
        if index >= count {
            return Err(ShardError::Index { index, count });
        }
        Ok(Shard { index, count })
    }

    /// Parses `"i/N"` (surrounding spaces allowed).
    pub fn parse(text: &str) -> Result<Self, ShardError> {
        let syntax = || ShardError::Syntax(text.to_owned());
        let (i, n) = text.trim().split_once('/').ok_or_else(syntax)?;
        let parse = |s: &str| {
            let s = s.trim();
            if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
                return Err(syntax());
            }
            s.parse::<u32>().map_err(|_| syntax())
        };
        Shard::new(parse(i)?, parse(n)?)
    }

    /// Whether this is the whole bake (`count == 1`).
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }

    /// The receivers of this shard among `n_items`: `[⌊n·i/N⌋, ⌊n·(i+1)/N⌋)`. Shards of
    /// one count tile `0..n_items` in order; sizes differ by at most one.
    pub fn range(&self, n_items: usize) -> Range<usize> {
        let at = |k: u32| ((n_items as u128 * u128::from(k)) / u128::from(self.count)) as usize;
        at(self.index)..at(self.index + 1)
    }
}

impl Default for Shard {
    fn default() -> Self {
        Shard::WHOLE
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = ShardError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Shard::parse(s)
    }
}

/// The receivers of a bake: one position and one normal each (unit normals expected;
/// the driver uses them as given).
#[derive(Clone, Copy, Debug)]
pub struct Receivers<'a> {
    /// Positions.
    pub positions: &'a [Vec3],
    /// Normals, one per position.
    pub normals: &'a [Vec3],
}

impl<'a> Receivers<'a> {
    /// Receivers from parallel slices.
    ///
    /// # Panics
    /// If the slices differ in length (a programming error, not bad input).
    pub fn new(positions: &'a [Vec3], normals: &'a [Vec3]) -> Self {
        assert_eq!(
            positions.len(),
            normals.len(),
            "receivers need one normal per position"
        );
        Receivers { positions, normals }
    }

    /// Every vertex of `mesh`.
    pub fn from_mesh(mesh: &'a TriangleMesh) -> Self {
        Receivers::new(&mesh.positions, &mesh.normals)
    }

    /// Number of receivers.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// The settings every per-receiver bake shares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BakeSettings {
    /// Samples (rays) per receiver; the closure decides how to use them.
    pub n_samples: u32,
    /// Seed of the per-receiver streams.
    pub seed: u64,
    /// Distance ray origins are moved along the normal ([`Receiver::origin`]).
    pub ray_offset: f32,
    /// Which part of the receivers to compute.
    pub shard: Shard,
}

impl Default for BakeSettings {
    fn default() -> Self {
        BakeSettings {
            n_samples: 256,
            seed: 0,
            ray_offset: prt_scene::RAY_OFFSET_MIN,
            shard: Shard::WHOLE,
        }
    }
}

/// What a bake closure sees of one receiver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Receiver {
    /// Global index among all receivers (not within the shard).
    pub index: usize,
    /// Position.
    pub position: Vec3,
    /// Normal, as given.
    pub normal: Vec3,
    /// `position + ray_offset · normal`: where rays leave.
    pub origin: Vec3,
    /// Samples per receiver ([`BakeSettings::n_samples`]).
    pub n_samples: u32,
}

/// A progress callback, `(done, total)` receivers of the shard; called from worker threads.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// A progress callback that does nothing.
pub fn no_progress(_: usize, _: usize) {}

/// Thread-safe counter reporting roughly every 1 % of `total`.
struct Counter<'a> {
    done: AtomicUsize,
    total: usize,
    step: usize,
    callback: Progress<'a>,
}

impl<'a> Counter<'a> {
    fn new(total: usize, callback: Progress<'a>) -> Self {
        Counter {
            done: AtomicUsize::new(0),
            total,
            step: (total / 100).max(1),
            callback,
        }
    }

    fn add(&self, n: usize) {
        let before = self.done.fetch_add(n, Ordering::Relaxed);
        let after = before + n;
        if after / self.step != before / self.step || after == self.total {
            (self.callback)(after.min(self.total), self.total);
        }
    }
}

fn receiver(receivers: &Receivers<'_>, settings: &BakeSettings, index: usize) -> Receiver {
    let (position, normal) = (receivers.positions[index], receivers.normals[index]);
    Receiver {
        index,
        position,
        normal,
        origin: position + normal * settings.ray_offset,
        n_samples: settings.n_samples,
    }
}

/// Runs `bake(receiver, rng, record)` for every receiver of `settings.shard`, each writing
/// its `stride` values into its own record (initialised to `T::default()`); returns the
/// records of the shard in receiver order (`range.len() × stride` values).
///
/// `rng` is `Rng::for_item(settings.seed, receiver.index)`: the result does not depend on
/// the thread count or on how the receivers were split into shards.
pub fn bake_records<T, F>(
    receivers: &Receivers<'_>,
    settings: &BakeSettings,
    stride: usize,
    progress: Progress<'_>,
    bake: F,
) -> Vec<T>
where
    T: Clone + Default + Send,
    F: Fn(&Receiver, &mut Rng, &mut [T]) + Sync,
{
    let range = settings.shard.range(receivers.len());
    let (start, n) = (range.start, range.len());
    let counter = Counter::new(n, progress);
    let mut out = vec![T::default(); n * stride];
    if stride == 0 {
        // Nothing to store, but the closure may still have effects the caller wants.
        range.into_par_iter().for_each(|g| {
            let r = receiver(receivers, settings, g);
            bake(&r, &mut Rng::for_item(settings.seed, g as u64), &mut []);
            counter.add(1);
        });
        return out;
    }
    out.par_chunks_mut(stride * CHUNK)
        .enumerate()
        .for_each(|(c, block)| {
            let n_here = block.len() / stride;
            for (k, record) in block.chunks_mut(stride).enumerate() {
                let g = start + c * CHUNK + k;
                let r = receiver(receivers, settings, g);
                bake(&r, &mut Rng::for_item(settings.seed, g as u64), record);
            }
            counter.add(n_here);
        });
    out
}

/// Runs `bake(receiver, rng)` for every receiver of `settings.shard` and returns the values
/// in receiver order; streams as in [`bake_records`].
pub fn bake_items<R, F>(
    receivers: &Receivers<'_>,
    settings: &BakeSettings,
    progress: Progress<'_>,
    bake: F,
) -> Vec<R>
where
    R: Send,
    F: Fn(&Receiver, &mut Rng) -> R + Sync,
{
    let range = settings.shard.range(receivers.len());
    let counter = Counter::new(range.len(), progress);
    range
        .into_par_iter()
        .with_min_len(16)
        .map(|g| {
            let r = receiver(receivers, settings, g);
            let value = bake(&r, &mut Rng::for_item(settings.seed, g as u64));
            counter.add(1);
            value
        })
        .collect()
}
