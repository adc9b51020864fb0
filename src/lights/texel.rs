//! Textured emitters sampled by texel (docs/restir.md §16): each emissive triangle whose material
//! has an emissive texture is cut, in barycentric space, into `n²` congruent cells; a cell is
//! chosen from a CDF proportional to the emission integrated over it (with a defensive uniform
//! part) and a point uniformly inside it, so that `pdf_area(x) = P(cell(x)) · n² / area`.
//!
//! The cell grid: `(b1, b2)` scaled by `n` falls in the unit square `(i, j)` of the grid; the
//! square's lower-left half (`fx + fy < 1`) is the "up" cell `(i, j)`, its upper-right half the
//! "down" cell. Row `j` holds `n − j` up and `n − j − 1` down cells, stored in the order
//! up 0, down 0, up 1, …, and starts at index `j (2n − j)`.
//!
//! Cells live with the mesh triangle, not the world triangle: congruent cells in barycentric
//! space have equal areas under any affine map, so every instance of a mesh shares one table.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::luminance;
use crate::sampling::warp::sample_uniform_triangle;
use crate::scene::{Mesh, Scene};

/// Most cells along a triangle's side: at most 64² = 4096 cells (16 KiB of CDF) per triangle.
pub const MAX_CELLS_PER_SIDE: u32 = 64;

/// Most cells of all the tables of a scene (64 MiB of CDF): beyond it every triangle's side is
/// scaled down by the same factor.
pub const MAX_SCENE_CELLS: u64 = 1 << 24;

/// Share of a cell's probability that is uniform over the cells (defensive sampling): every
/// point of the triangle keeps a density of at least `DEFENSIVE / area`, so emission that the
/// quadrature misses (bilinear bleeding, texels between quadrature points) is still sampled,
/// and the variance is at most `1 / DEFENSIVE` times that of uniform sampling.
pub const DEFENSIVE: f64 = 0.1;

/// A triangle's light power is at least this fraction of what the texture's mean would give
/// it, so that a triangle whose quadrature saw no emission (a bright texel between its
/// quadrature points) is still chosen by the light samplers.
pub const POWER_FLOOR: f32 = 1e-3;

/// Marks a mesh emitter without a texel table.
const NO_TABLE: u32 = u32::MAX;

/// The texel data of one textured mesh emitter.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TexelEmitter {
    /// Mean emitted luminance over the triangle (area-uniform), coverage included: its power is
    /// `area · mean` per emitting side.
    mean: f32,
    /// Cells per side; 1 means uniform sampling (no CDF).
    n: u32,
    /// Start of its `n² + 1` CDF values in [`TexelTables::cdf`].
    offset: u32,
}

/// Every textured emitter's mean emission and cell distribution (see the module docs).
#[derive(Clone, Debug, Default)]
pub(crate) struct TexelTables {
    /// Per mesh, per emitter rank: index into `emitters` or [`NO_TABLE`] (empty for meshes
    /// without textured emitters).
    of_rank: Vec<Vec<u32>>,
    emitters: Vec<TexelEmitter>,
    /// Concatenated CDFs: `n² + 1` values from 0 to 1 per emitter with `n > 1`.
    cdf: Vec<f32>,
}

/// Number of cells of a grid of side `n`.
#[inline]
fn cell_count(n: u32) -> usize {
    (n as usize) * (n as usize)
}

/// First index of row `j` of a grid of side `n`.
#[inline]
fn row_start(n: u32, j: u32) -> usize {
    (j as usize) * (2 * n as usize - j as usize)
}

/// The cell of a grid of side `n` holding barycentrics `bary` (points a little outside the
/// triangle, by rounding, go to the nearest border cell).
#[inline]
pub(crate) fn cell_of(n: u32, bary: Vec2) -> usize {
    let (x, y) = (bary.x * n as f32, bary.y * n as f32);
    let j = (y.floor().max(0.0) as u32).min(n - 1);
    let i = (x.floor().max(0.0) as u32).min(n - 1 - j);
    let down = (x - i as f32) + (y - j as f32) > 1.0 && i + j + 1 < n;
    row_start(n, j) + 2 * i as usize + down as usize
}

/// A point of cell `cell` of a grid of side `n`, uniform in it from `u` in [0, 1)².
#[inline]
pub(crate) fn cell_point(n: u32, cell: usize, u: Vec2) -> Vec2 {
    // The row: the largest j with row_start(j) ≤ cell (rounding of the root fixed up).
    let nf = n as f64;
    let mut j = (nf - (nf * nf - cell as f64).max(0.0).sqrt()).floor() as u32;
    j = j.min(n - 1);
    while j > 0 && row_start(n, j) > cell {
        j -= 1;
    }
    while j + 1 < n && row_start(n, j + 1) <= cell {
        j += 1;
    }
    let k = cell - row_start(n, j);
    let (i, down) = ((k / 2) as f32, k % 2 == 1);
    let b = sample_uniform_triangle(u);
    let inv = 1.0 / n as f32;
    if down {
        Vec2::new((i + 1.0 - b.y) * inv, (j as f32 + 1.0 - b.x) * inv)
    } else {
        Vec2::new((i + b.y) * inv, (j as f32 + b.z) * inv)
    }
}

/// The emitted luminance of triangle `prim` of `mesh` at `bary` as [`super::LightSet::emission`]
/// sees it (emission times coverage), for quadrature.
struct EmitterIntegrand<'a> {
    scene: &'a Scene,
    mesh: &'a Mesh,
    prim: u32,
    material: &'a crate::materials::Material,
    /// The uvs of the set the emissive texture reads.
    uv: [Vec2; 3],
}

impl EmitterIntegrand<'_> {
    fn at(&self, bary: Vec2) -> f64 {
        let uv = (1.0 - bary.x - bary.y) * self.uv[0] + bary.x * self.uv[1] + bary.y * self.uv[2];
        let le = self.material.emission(&self.scene.textures, &[uv, uv]);
        if le == Vec3::ZERO {
            return 0.0;
        }
        let mut y = luminance(le);
        if self.material.alpha_mode.has_alpha() {
            let uvs = crate::world::interpolate_uvs(self.mesh, self.prim, bary);
            y *= self.material.coverage(&self.scene.textures, &uvs);
        }
        if y.is_finite() && y > 0.0 {
            f64::from(y)
        } else {
            0.0
        }
    }
}

/// Texels the emissive texture's `uv` triangle covers (transform applied), or 0 when not finite.
fn texel_footprint(scene: &Scene, material: &crate::materials::Material, uv: [Vec2; 3]) -> f64 {
    let Some(r) = material.emissive_texture.as_ref() else {
        return 0.0;
    };
    let Some(texture) = r.resolve(&scene.textures) else {
        return 0.0;
    };
    let [a, b, c] = uv.map(|t| r.map(t).as_dvec2());
    let area = 0.5 * (b - a).perp_dot(c - a).abs();
    let texels = area * f64::from(texture.width) * f64::from(texture.height);
    if texels.is_finite() {
        texels
    } else {
        0.0
    }
}

/// Cells per side wanted for a footprint of `texels`: about one texel per cell, capped.
fn wanted_side(texels: f64) -> u32 {
    (texels.sqrt().ceil() as u32).clamp(1, MAX_CELLS_PER_SIDE)
}

impl TexelTables {
    /// The tables of the textured emitters among `mesh_emitters` (per mesh, its emissive
    /// triangles in rank order).
    pub(crate) fn new(scene: &Scene, mesh_emitters: &[Vec<u32>]) -> Self {
        // The textured mesh emitters and their footprints.
        struct Wanted {
            mesh: usize,
            rank: usize,
            uv: [Vec2; 3],
            texels: f64,
        }
        let textured = |m: u32| {
            scene.materials.get(m as usize).filter(|m| {
                m.is_emissive()
                    && m.emissive_texture
                        .as_ref()
                        .is_some_and(|r| r.resolve(&scene.textures).is_some())
            })
        };
        let mut wanted = Vec::new();
        for (mesh_index, emitters) in mesh_emitters.iter().enumerate() {
            let mesh = &scene.meshes[mesh_index];
            for (rank, &t) in emitters.iter().enumerate() {
                let material = mesh.material_of_triangle[t as usize];
                if let Some(m) = textured(material) {
                    let uv = super::emission_uvs(scene, mesh, t);
                    wanted.push(Wanted {
                        mesh: mesh_index,
                        rank,
                        uv,
                        texels: texel_footprint(scene, m, uv),
                    });
                }
            }
        }
        if wanted.is_empty() {
            return TexelTables::default();
        }
        // The scene's budget: scale every side by one factor when the cells would exceed it.
        let total: u64 = wanted
            .iter()
            .map(|w| wanted_side(w.texels))
            .filter(|&n| n > 1)
            .map(|n| cell_count(n) as u64)
            .sum();
        let scale = if total > MAX_SCENE_CELLS {
            (MAX_SCENE_CELLS as f64 / total as f64).sqrt()
        } else {
            1.0
        };
        let built: Vec<(f32, u32, Vec<f32>)> = wanted
            .par_iter()
            .map(|w| {
                let mesh = &scene.meshes[w.mesh];
                let prim = mesh_emitters[w.mesh][w.rank];
                let material_index = mesh.material_of_triangle[prim as usize];
                let material = &scene.materials[material_index as usize];
                let integrand = EmitterIntegrand {
                    scene,
                    mesh,
                    prim,
                    material,
                    uv: w.uv,
                };
                let n = ((wanted_side(w.texels) as f64 * scale) as u32).max(1);
                let floor = POWER_FLOOR * luminance(material.average_emission(&scene.textures));
                build_one(&integrand, n, w.texels, floor)
            })
            .collect();

        let mut tables = TexelTables {
            of_rank: vec![Vec::new(); scene.meshes.len()],
            emitters: Vec::with_capacity(built.len()),
            cdf: Vec::new(),
        };
        for (w, (mean, n, cdf)) in wanted.iter().zip(built) {
            let ranks = &mut tables.of_rank[w.mesh];
            if ranks.is_empty() {
                ranks.resize(mesh_emitters[w.mesh].len(), NO_TABLE);
            }
            ranks[w.rank] = tables.emitters.len() as u32;
            tables.emitters.push(TexelEmitter {
                mean,
                n,
                offset: tables.cdf.len() as u32,
            });
            tables.cdf.extend(cdf);
        }
        tables
    }

    /// True when no emitter is textured.
    #[inline]
    pub(crate) fn is_empty(&self) -> bool {
        self.emitters.is_empty()
    }

    fn emitter(&self, mesh: u32, rank: u32) -> Option<&TexelEmitter> {
        let i = *self.of_rank.get(mesh as usize)?.get(rank as usize)?;
        self.emitters.get(i as usize)
    }

    /// Mean emitted luminance of the textured mesh emitter `(mesh, rank)`, or `None` when it
    /// has no texture.
    pub(crate) fn mean(&self, mesh: u32, rank: u32) -> Option<f32> {
        self.emitter(mesh, rank).map(|e| e.mean)
    }

    /// The cell grid side and CDF of `(mesh, rank)` when it has more than one cell.
    fn cells(&self, mesh: u32, rank: u32) -> Option<(u32, &[f32])> {
        let e = self.emitter(mesh, rank)?;
        (e.n > 1).then(|| {
            let start = e.offset as usize;
            (e.n, &self.cdf[start..start + cell_count(e.n) + 1])
        })
    }

    /// Samples barycentrics on `(mesh, rank)` by its cells from `u` in [0, 1)²: a cell by
    /// `u.x` through the CDF (`u.x` rescaled within the cell is reused), then a uniform point
    /// in it. `None` for an emitter sampled uniformly (one cell or no texture).
    pub(crate) fn sample_bary(&self, mesh: u32, rank: u32, u: Vec2) -> Option<Vec2> {
        let (n, cdf) = self.cells(mesh, rank)?;
        let cells = cell_count(n);
        let cell = (cdf.partition_point(|&c| c <= u.x).max(1) - 1).min(cells - 1);
        let width = cdf[cell + 1] - cdf[cell];
        let ux = if width > 0.0 {
            ((u.x - cdf[cell]) / width).clamp(0.0, 1.0 - f32::EPSILON / 2.0)
        } else {
            0.5
        };
        Some(cell_point(n, cell, Vec2::new(ux, u.y)))
    }

    /// Density of [`Self::sample_bary`] at `bary` relative to uniform sampling,
    /// `P(cell) · n²`; `None` for an emitter sampled uniformly.
    pub(crate) fn pdf_relative(&self, mesh: u32, rank: u32, bary: Vec2) -> Option<f32> {
        let (n, cdf) = self.cells(mesh, rank)?;
        let cell = cell_of(n, bary);
        Some((cdf[cell + 1] - cdf[cell]) * cell_count(n) as f32)
    }

    /// Bytes held by the tables (their vectors' contents).
    pub(crate) fn bytes(&self) -> usize {
        self.of_rank.iter().map(|r| r.len() * 4).sum::<usize>()
            + self.emitters.len() * std::mem::size_of::<TexelEmitter>()
            + self.cdf.len() * 4
    }

    /// Textured emitters with more than one cell, and their cells in all.
    pub(crate) fn tabled(&self) -> (usize, usize) {
        let tabled = self.emitters.iter().filter(|e| e.n > 1);
        (
            tabled.clone().count(),
            tabled.map(|e| cell_count(e.n)).sum(),
        )
    }
}

/// The mean, the side and the CDF (empty for `n` = 1) of one emitter: each cell's emission is
/// the sum of the integrand at the centroids of the `m²` sub-cells of a grid `m` times finer,
/// `m` chosen so that the finer grid samples each texel about four times (at least 2, at most 8).
fn build_one(
    integrand: &EmitterIntegrand<'_>,
    n: u32,
    texels: f64,
    floor: f32,
) -> (f32, u32, Vec<f32>) {
    let m = ((2.0 * texels.sqrt() / n as f64).ceil() as u32).clamp(2, 8);
    let fine = n * m;
    let mut weights = vec![0.0f64; cell_count(n)];
    for f in 0..cell_count(fine) {
        // The centroid of a fine cell (u = (⅔, ⅔) maps to barycentrics (⅓, ⅓, ⅓)).
        let x = cell_point(fine, f, Vec2::splat(2.0 / 3.0));
        debug_assert_eq!(cell_of(fine, x), f);
        weights[cell_of(n, x)] += integrand.at(x);
    }
    let total: f64 = weights.iter().sum();
    let mean = (total / cell_count(fine) as f64) as f32;
    let mean = mean.max(floor);
    if n == 1 || !(total > 0.0 && total.is_finite()) {
        return (mean, 1, Vec::new());
    }
    let uniform = DEFENSIVE / weights.len() as f64;
    let mut cdf = Vec::with_capacity(weights.len() + 1);
    let mut sum = 0.0f64;
    cdf.push(0.0);
    for w in &weights {
        sum += (1.0 - DEFENSIVE) * w / total + uniform;
        cdf.push(sum as f32);
    }
    *cdf.last_mut().expect("n² + 1 values") = 1.0;
    (mean, n, cdf)
}

#[cfg(test)]
pub(crate) mod tests;
