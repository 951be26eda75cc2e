//! Storage: the index table per page, and runs of neighbouring lines that cross the same
//! triangle sequence (run-length encoding along a page).
//!
//! A page is one scanline of one slice: the lines `k = 0..n_u` of row `m`. Stored form, all
//! `u32`, in slice order (so shards concatenate):
//! - `page_runs[p]`: how many runs page `p` has (the index table; its prefix sum gives each
//!   page's first run, which the runtime keeps),
//! - `runs[r]`: `n_lines << 16 | n_ids`: `n_lines` consecutive lines crossing the same
//!   ordered sequence of `n_ids` triangles,
//! - `ids`: the sequences, one per run, concatenated.
//!
//! `T` is not stored \[I\]: for a planar triangle it is recomputed exactly from the line and
//! the triangle, and queries test the true triangles anyway. The encoding is lossless with
//! respect to each line's ordered triangle sequence ([`IFieldBake::line`] decodes it).
//!
//! Memory accounting ([`MemoryReport`]): *raw* is the uncompressed layout of the same
//! information plus `T`: a `u32` index per page, a `u32` offset per line and an 8-byte record
//! (`u32` triangle, `f32` T) per crossing; *compressed* is what is stored here: 4 bytes per
//! page, per run and per id.

use crate::scan::Crossing;
use crate::space::{LineCoord, LineSpace};

/// Most crossings of one line, and most lines of one run (16-bit fields of a run word).
pub const MAX_RUN_FIELD: usize = u16::MAX as usize;

/// A baked intersection field (or a shard of one: the slices `first_slice..first_slice +
/// n_slices`). Plain data; [`crate::IntersectionField::new`] makes it queryable.
#[derive(Clone, Debug, PartialEq)]
pub struct IFieldBake {
    /// The line space.
    pub space: LineSpace,
    /// The resolution the space was made with.
    pub res: u32,
    /// Triangles of the mesh the field was baked from.
    pub n_triangles: u32,
    /// First slice held.
    pub first_slice: u64,
    /// Slices held.
    pub n_slices: u64,
    /// Runs per page, for the pages of the slices held, in order.
    pub page_runs: Vec<u32>,
    /// Run words `n_lines << 16 | n_ids`.
    pub runs: Vec<u32>,
    /// Triangle sequences of the runs, concatenated.
    pub ids: Vec<u32>,
}

/// Sizes of a field in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryReport {
    /// Lines.
    pub n_lines: u64,
    /// Pages.
    pub n_pages: u64,
    /// Crossings over all lines (records of the raw layout).
    pub n_records: u64,
    /// Runs.
    pub n_runs: u64,
    /// Stored ids.
    pub n_ids: u64,
    /// Raw layout: `4·pages + 4·lines + 8·records`.
    pub raw_bytes: u64,
    /// Raw layout without `T`: `4·pages + 4·lines + 4·records`.
    pub raw_no_t_bytes: u64,
    /// Stored (compressed) layout: `4·(pages + runs + ids)`.
    pub compressed_bytes: u64,
}

impl MemoryReport {
    /// `compressed / raw`.
    pub fn ratio(&self) -> f64 {
        self.compressed_bytes as f64 / self.raw_bytes.max(1) as f64
    }
}

/// Why a bake could not be encoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StoreError {
    /// A line crosses more triangles than a run word holds.
    #[error("a line crosses {0} triangles, more than the limit of {MAX_RUN_FIELD}")]
    TooManyCrossings(usize),
    /// Shards do not tile the bake, or belong to different bakes.
    #[error("shards do not merge: {0}")]
    Merge(MergeError),
    /// The stored arrays disagree with each other or with the line space.
    #[error("inconsistent field: {0}")]
    Inconsistent(String),
}

/// Appends the run-length encoding of one slice's lines (`lines[m·n_u + k]`) to the arrays.
pub fn encode_slice(
    lines: &[Vec<Crossing>],
    n_u: usize,
    page_runs: &mut Vec<u32>,
    runs: &mut Vec<u32>,
    ids: &mut Vec<u32>,
) -> Result<(), StoreError> {
    for page in lines.chunks(n_u) {
        let mut n_runs = 0u32;
        let mut k = 0;
        while k < page.len() {
            let seq = &page[k];
            if seq.len() > MAX_RUN_FIELD {
                return Err(StoreError::TooManyCrossings(seq.len()));
            }
            let mut end = k + 1;
            while end < page.len()
                && end - k < MAX_RUN_FIELD
                && page[end].len() == seq.len()
                && page[end]
                    .iter()
                    .zip(seq)
                    .all(|(a, b)| a.triangle == b.triangle)
            {
                end += 1;
            }
            runs.push(((end - k) as u32) << 16 | seq.len() as u32);
            ids.extend(seq.iter().map(|c| c.triangle));
            n_runs += 1;
            k = end;
        }
        page_runs.push(n_runs);
    }
    Ok(())
}

impl IFieldBake {
    /// Pages of the slices held.
    fn n_pages_held(&self) -> Result<u64, StoreError> {
        let mut n = 0u64;
        for s in self.first_slice..self.first_slice + self.n_slices {
            if s >= self.space.n_slices() {
                return Err(StoreError::Inconsistent(format!(
                    "slice {s} beyond the {} slices of the line space",
                    self.space.n_slices()
                )));
            }
            let (f, _, _) = self.space.slice_coord(s);
            n += u64::from(self.space.slabs[f as usize].n[1]);
        }
        Ok(n)
    }

    /// Checks that the arrays agree with each other and with the line space (every page has
    /// exactly `n_u` lines, runs' ids add up, ids are triangles).
    pub fn validate(&self) -> Result<(), StoreError> {
        let pages = self.n_pages_held()?;
        if self.page_runs.len() as u64 != pages {
            return Err(StoreError::Inconsistent(format!(
                "{} pages stored, the line space has {pages}",
                self.page_runs.len()
            )));
        }
        let mut r = 0usize;
        let mut n_ids = 0usize;
        let mut s = self.first_slice;
        let mut page_in_slice = 0u32;
        for &pr in &self.page_runs {
            let (f, _, _) = self.space.slice_coord(s);
            let slab = &self.space.slabs[f as usize];
            let end = r
                .checked_add(pr as usize)
                .filter(|&e| e <= self.runs.len())
                .ok_or_else(|| StoreError::Inconsistent("run table overruns".into()))?;
            let lines: u64 = self.runs[r..end].iter().map(|w| u64::from(w >> 16)).sum();
            if lines != u64::from(slab.n[0]) {
                return Err(StoreError::Inconsistent(format!(
                    "a page of slice {s} has {lines} lines, expected {}",
                    slab.n[0]
                )));
            }
            n_ids += self.runs[r..end]
                .iter()
                .map(|w| (w & 0xffff) as usize)
                .sum::<usize>();
            r = end;
            page_in_slice += 1;
            if page_in_slice == slab.n[1] {
                page_in_slice = 0;
                s += 1;
            }
        }
        if r != self.runs.len() || n_ids != self.ids.len() {
            return Err(StoreError::Inconsistent(format!(
                "{} runs and {} ids stored, the index table accounts for {r} and {n_ids}",
                self.runs.len(),
                self.ids.len()
            )));
        }
        if let Some(bad) = self.ids.iter().find(|&&t| t >= self.n_triangles) {
            return Err(StoreError::Inconsistent(format!(
                "triangle id {bad} with {} triangles",
                self.n_triangles
            )));
        }
        Ok(())
    }

    /// Whether this holds every slice.
    pub fn is_whole(&self) -> bool {
        self.first_slice == 0 && self.n_slices == self.space.n_slices()
    }

    /// Sizes (see the module docs).
    pub fn memory(&self) -> MemoryReport {
        let n_pages = self.page_runs.len() as u64;
        let mut n_lines = 0u64;
        let mut n_records = 0u64;
        for w in &self.runs {
            n_lines += u64::from(w >> 16);
            n_records += u64::from(w >> 16) * u64::from(w & 0xffff);
        }
        let n_runs = self.runs.len() as u64;
        let n_ids = self.ids.len() as u64;
        MemoryReport {
            n_lines,
            n_pages,
            n_records,
            n_runs,
            n_ids,
            raw_bytes: 4 * n_pages + 4 * n_lines + 8 * n_records,
            raw_no_t_bytes: 4 * n_pages + 4 * n_lines + 4 * n_records,
            compressed_bytes: 4 * (n_pages + n_runs + n_ids),
        }
    }

    /// The ordered triangle sequence of line `l`, decoded from the stored runs by a linear
    /// walk (the slow, obvious decoder; [`crate::IntersectionField`] indexes pages instead).
    /// `None` when the line's slice is not held.
    pub fn line(&self, l: &LineCoord) -> Option<Vec<u32>> {
        let page = self.space.page_of(l);
        let first_page = self
            .space
            .page_base(self.space.slice_coord(self.first_slice).0)
            + self.first_page_offset();
        let p = page.checked_sub(first_page)? as usize;
        if p >= self.page_runs.len() {
            return None;
        }
        let r0: usize = self.page_runs[..p].iter().map(|&x| x as usize).sum();
        let id0: usize = self.runs[..r0].iter().map(|w| (w & 0xffff) as usize).sum();
        let (mut k, mut id) = (0u32, id0);
        for w in &self.runs[r0..r0 + self.page_runs[p] as usize] {
            let (n, len) = (w >> 16, (w & 0xffff) as usize);
            if l.k < k + n {
                return Some(self.ids[id..id + len].to_vec());
            }
            k += n;
            id += len;
        }
        None
    }

    /// Pages between the first page of the first held slice's family and the first held slice.
    fn first_page_offset(&self) -> u64 {
        let (f, _, _) = self.space.slice_coord(self.first_slice);
        let slab = &self.space.slabs[f as usize];
        (self.first_slice - self.space.slice_base(f)) * u64::from(slab.n[1])
    }
}

/// Why shards do not merge ([`merge_shards`]), each shard named by its index in the
/// caller's list (so that a caller can name its files: [`MergeError::describe`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MergeError {
    /// No shard was given.
    Empty,
    /// Shard `other` is of another bake than shard 0: another line space, resolution or
    /// mesh.
    DifferentBakes {
        /// The shard unlike shard 0.
        other: usize,
        /// Resolutions of shard 0 and of `other`.
        res: [u32; 2],
        /// Triangle counts of shard 0 and of `other`.
        triangles: [u32; 2],
    },
    /// Shards `a` and `b` overlap.
    Overlap {
        /// The shard starting first.
        a: usize,
        /// Its slices.
        a_slices: std::ops::Range<u64>,
        /// The shard starting inside it.
        b: usize,
        /// Its slices.
        b_slices: std::ops::Range<u64>,
    },
    /// No shard holds `slices`.
    Gap {
        /// The slices missing.
        slices: std::ops::Range<u64>,
    },
}

impl MergeError {
    /// The message, shard `k` called `name(k)`.
    pub fn describe(&self, name: impl Fn(usize) -> String) -> String {
        match self {
            MergeError::Empty => "no shards to merge".into(),
            MergeError::DifferentBakes {
                other,
                res,
                triangles,
            } => format!(
                "{} and {} are shards of different bakes (res {} and {}, {} and {} triangles, \
                 or another line space)",
                name(0),
                name(*other),
                res[0],
                res[1],
                triangles[0],
                triangles[1]
            ),
            MergeError::Overlap {
                a,
                a_slices,
                b,
                b_slices,
            } => format!(
                "{} (slices {a_slices:?}) and {} (slices {b_slices:?}) overlap",
                name(*a),
                name(*b)
            ),
            MergeError::Gap { slices } => format!("slices {slices:?} are in no shard given"),
        }
    }
}

impl std::fmt::Display for MergeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe(|k| format!("shard {k}")))
    }
}

/// Joins shards (any order) into the whole bake: the arrays concatenated in slice order.
/// The result equals the bake run in one process. Refuses shards of different line spaces or
/// meshes, overlaps and gaps ([`MergeError`]).
pub fn merge_shards(shards: Vec<IFieldBake>) -> Result<IFieldBake, StoreError> {
    let fail = |e| Err(StoreError::Merge(e));
    let Some(first) = shards.first() else {
        return fail(MergeError::Empty);
    };
    let (space, res, n_tri) = (first.space, first.res, first.n_triangles);
    if let Some(k) = shards
        .iter()
        .position(|s| s.space != space || s.res != res || s.n_triangles != n_tri)
    {
        return fail(MergeError::DifferentBakes {
            other: k,
            res: [res, shards[k].res],
            triangles: [n_tri, shards[k].n_triangles],
        });
    }
    let mut shards: Vec<(usize, IFieldBake)> = shards.into_iter().enumerate().collect();
    shards.sort_by_key(|(_, s)| s.first_slice);
    let slices = |s: &IFieldBake| s.first_slice..s.first_slice + s.n_slices;
    let mut next = 0u64;
    for (w, (k, s)) in shards.iter().enumerate() {
        if s.first_slice > next {
            return fail(MergeError::Gap {
                slices: next..s.first_slice,
            });
        }
        if s.first_slice < next {
            let (q, before) = &shards[w - 1];
            return fail(MergeError::Overlap {
                a: *q,
                a_slices: slices(before),
                b: *k,
                b_slices: slices(s),
            });
        }
        next = s.first_slice + s.n_slices;
    }
    if next != space.n_slices() {
        return fail(MergeError::Gap {
            slices: next..space.n_slices(),
        });
    }
    let mut out = IFieldBake {
        space,
        res,
        n_triangles: n_tri,
        first_slice: 0,
        n_slices: 0,
        page_runs: Vec::new(),
        runs: Vec::new(),
        ids: Vec::new(),
    };
    for (_, s) in shards {
        out.n_slices += s.n_slices;
        out.page_runs.extend(s.page_runs);
        out.runs.extend(s.runs);
        out.ids.extend(s.ids);
    }
    Ok(out)
}
