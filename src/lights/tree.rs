//! The light tree (docs/restir.md §13): a bounding volume hierarchy over the lights whose nodes
//! carry the total power, a box and a cone bounding the emitters' normals, so that a light can
//! be chosen in proportion to a conservative estimate of what each subtree contributes at the
//! receiver (the scheme of pbrt-v4's BVH light sampler and of Cycles' light tree). It is built
//! binary and sampled four-wide: each node of the sampled tree holds a binary node's children
//! and grandchildren, whose importances are evaluated together in SIMD lanes (§13.3).
//!
//! Triangles, point and spot lights live in the tree; directional lights and the environment,
//! which have no position, are chosen beside it with their share of the power (§13.4). Lights of zero power
//! are never chosen, as with the power sampler; when no light has power the sampler chooses
//! uniformly.

use glam::Vec3;
use rayon::prelude::*;
use wide::{f32x4, CmpEq, CmpGe, CmpGt, CmpLe};

use crate::sampling::alias::SelectionU;
use crate::scene::{PunctualKind, Scene};

use super::sampler::{LightContext, LightSampler, SampledLight, UniformLightSampler};
use super::LightSet;

/// Slack of the bound tests, in cosine: a node is ruled out only when it is at least this far
/// beyond the emission or the receiver's horizon, so that rounding in the cones can never give
/// a mass of 0 to a light that contributes (§13.2).
const COS_SLACK: f32 = 1e-4;

/// Smallest squared distance used in an importance (a receiver on a point light).
const MIN_DIST2: f32 = 1e-12;

/// Buckets of the split search along each axis (§13.3).
const BUCKETS: usize = 12;

/// Subtrees with more lights than this are built in parallel (deterministically: the split of a
/// node does not depend on the threads).
const PARALLEL_BUILD: usize = 4096;

/// Most levels of the binary tree below the root: collapsed to at most half as many, the trail
/// of a light (two bits per level) is one `u64` (§13.3).
const MAX_DEPTH: u32 = 64;

/// The high bit of [`Node::child_or_light`]: the node is a leaf.
const LEAF_BIT: u32 = 1 << 31;

/// What a subtree's lights can emit: the bounds of §13.1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LightBounds {
    /// Minimum corner of the box bounding the emitting points.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
    /// Total power `Φ` ([`LightSet::power`] summed).
    pub phi: f32,
    /// Axis `w` of the cone bounding the emitters' normals (spot directions).
    pub w: Vec3,
    /// `cos θ_o`: every normal lies within `θ_o` of `w`.
    pub cos_theta_o: f32,
    /// `cos θ_e`: light leaves a point only within `θ_e` of its normal.
    pub cos_theta_e: f32,
    /// True when some emitter also emits from the back of its normal (the cone `−w` counts).
    pub two_sided: bool,
}

impl LightBounds {
    /// The bounds of both `self` and `other`.
    pub(crate) fn union(&self, other: &LightBounds) -> LightBounds {
        let (w, cos_theta_o) = cone_union(self.w, self.cos_theta_o, other.w, other.cos_theta_o);
        LightBounds {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
            phi: self.phi + other.phi,
            w,
            cos_theta_o,
            cos_theta_e: self.cos_theta_e.min(other.cos_theta_e),
            two_sided: self.two_sided || other.two_sided,
        }
    }

    /// The surface area of the box with every side grown by `pad` (so that boxes of aligned
    /// point lights, flat or thin, still compare by their extent).
    fn padded_area(&self, pad: f32) -> f32 {
        let d = (self.max - self.min).max(Vec3::ZERO) + Vec3::splat(pad);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }

    /// The split cost of §13.3: `Φ · M_Ω · area`, `M_Ω` the solid-angle measure of the normal
    /// cone widened by the emission angle.
    fn cost(&self, pad: f32) -> f32 {
        let theta_o = self.cos_theta_o.clamp(-1.0, 1.0).acos();
        let theta_e = self.cos_theta_e.clamp(-1.0, 1.0).acos();
        let theta_w = (theta_o + theta_e).min(std::f32::consts::PI);
        let sin_o = theta_o.sin();
        let pi = std::f32::consts::PI;
        let m_omega = 2.0 * pi * (1.0 - self.cos_theta_o)
            + 0.5
                * pi
                * (2.0 * theta_w * sin_o - (theta_o - 2.0 * theta_w).cos() - 2.0 * theta_o * sin_o
                    + self.cos_theta_o);
        self.phi * m_omega * self.padded_area(pad)
    }
}

/// A node's bounds as its importance reads them, with what depends on the node alone (the
/// box's centre, half extent and bounding radius, `sin θ_o`, the slack thresholds) computed
/// once when the tree is built: the same arithmetic as from the [`LightBounds`], bit for bit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NodeImportance {
    centre: Vec3,
    half: Vec3,
    /// Squared radius of the box's bounding sphere.
    r2: f32,
    /// `−COS_SLACK · |half|`, the margin of the horizon test.
    horizon_margin: f32,
    phi: f32,
    w: Vec3,
    cos_theta_o: f32,
    sin_theta_o: f32,
    /// `cos θ_e − COS_SLACK`.
    cos_theta_e_slack: f32,
    two_sided: bool,
}

impl NodeImportance {
    /// An unused lane: no power, so no importance anywhere.
    const NONE: NodeImportance = NodeImportance {
        centre: Vec3::ZERO,
        half: Vec3::ZERO,
        r2: 1.0,
        horizon_margin: 0.0,
        phi: 0.0,
        w: Vec3::Z,
        cos_theta_o: -1.0,
        sin_theta_o: 0.0,
        cos_theta_e_slack: -1.0,
        two_sided: false,
    };

    fn new(b: &LightBounds) -> NodeImportance {
        let half = 0.5 * (b.max - b.min);
        NodeImportance {
            centre: 0.5 * (b.min + b.max),
            half,
            r2: 0.25 * (b.max - b.min).length_squared(),
            horizon_margin: -COS_SLACK * half.length(),
            phi: b.phi,
            w: b.w,
            cos_theta_o: b.cos_theta_o,
            sin_theta_o: sin_of(b.cos_theta_o),
            cos_theta_e_slack: b.cos_theta_e - COS_SLACK,
            two_sided: b.two_sided,
        }
    }

    /// The conservative importance of the node's lights at the receiver `ctx` (§13.2):
    /// `Φ · cos θ'_e / d² · cos θ'_i`, with `d` the distance to the box's centre (at least the
    /// radius of its bounding sphere), `θ'_e` the smallest angle the emitters' normals can make
    /// with the direction to the receiver and `θ'_i` the smallest angle a direction into the
    /// box can make with the receiver's normal. 0 only when no light of the box can reach the
    /// receiver.
    #[inline(always)]
    pub(crate) fn importance(&self, ctx: LightContext) -> f32 {
        let pc = self.centre;
        let r2 = self.r2;
        let to_receiver = ctx.p - pc;
        let d2_centre = to_receiver.length_squared();
        if !d2_centre.is_finite() {
            return 0.0;
        }
        if d2_centre == 0.0 && r2 == 0.0 {
            // The receiver sits on a point light: nothing arrives from it.
            return 0.0;
        }
        let wi = if d2_centre > 0.0 {
            to_receiver / d2_centre.sqrt()
        } else {
            Vec3::Z
        };
        // θ_b, the half-angle of the cone of directions from the receiver into the sphere.
        let (cos_b, sin_b) = if d2_centre <= r2 {
            (-1.0, 0.0)
        } else {
            let sin2 = r2 / d2_centre;
            ((1.0 - sin2).max(0.0).sqrt(), sin2.sqrt())
        };
        // θ'_e = max(0, θ_w − θ_o − θ_b), θ_w the angle between w and the centre's direction.
        let mut cos_w = self.w.dot(wi);
        if self.two_sided {
            cos_w = cos_w.abs();
        }
        let (cos_x, sin_x) =
            cos_sin_of_difference(cos_w, sin_of(cos_w), self.cos_theta_o, self.sin_theta_o);
        let (cos_p, _) = cos_sin_of_difference(cos_x, sin_x, cos_b, sin_b);
        if cos_p <= self.cos_theta_e_slack {
            return 0.0;
        }
        let d2 = d2_centre.max(r2).max(MIN_DIST2);
        let mut importance = self.phi * cos_p.max(COS_SLACK) / d2;
        if let Some(n) = ctx.n {
            // The box lies below the receiver's horizon when its support along n does
            // (exact for the box, where the cone of θ_b is loose near or inside the sphere).
            if n.dot(pc - ctx.p) + n.abs().dot(self.half) <= self.horizon_margin {
                return 0.0;
            }
            // θ'_i = max(0, θ_i − θ_b), θ_i the angle between n and the direction to the centre.
            let cos_i = -n.dot(wi);
            let (cos_ip, _) = cos_sin_of_difference(cos_i, sin_of(cos_i), cos_b, sin_b);
            if cos_ip <= -COS_SLACK {
                return 0.0;
            }
            importance *= cos_ip.max(COS_SLACK);
        }
        if importance.is_nan() {
            0.0
        } else {
            importance.min(f32::MAX)
        }
    }
}

/// `sin θ` of an angle in [0, π] from its cosine.
#[inline]
fn sin_of(cos: f32) -> f32 {
    (1.0 - cos * cos).max(0.0).sqrt()
}

/// Cosine and sine of `max(0, α − β)` for angles in [0, π] given by theirs.
#[inline]
fn cos_sin_of_difference(cos_a: f32, sin_a: f32, cos_b: f32, sin_b: f32) -> (f32, f32) {
    if cos_a >= cos_b {
        (1.0, 0.0)
    } else {
        (cos_a * cos_b + sin_a * sin_b, sin_a * cos_b - cos_a * sin_b)
    }
}

/// Angle between unit vectors, accurate at both ends.
fn angle_between(a: Vec3, b: Vec3) -> f32 {
    if a.dot(b) < 0.0 {
        std::f32::consts::PI - 2.0 * ((a + b).length() * 0.5).min(1.0).asin()
    } else {
        2.0 * ((a - b).length() * 0.5).min(1.0).asin()
    }
}

/// The smallest cone (axis, cos of half-angle) found by widening cone `a` toward cone `b` until
/// it holds both; the whole sphere when they point apart.
fn cone_union(wa: Vec3, cos_a: f32, wb: Vec3, cos_b: f32) -> (Vec3, f32) {
    let pi = std::f32::consts::PI;
    let theta_a = cos_a.clamp(-1.0, 1.0).acos();
    let theta_b = cos_b.clamp(-1.0, 1.0).acos();
    let theta_d = angle_between(wa, wb);
    if (theta_d + theta_b).min(pi) <= theta_a {
        return (wa, cos_a);
    }
    if (theta_d + theta_a).min(pi) <= theta_b {
        return (wb, cos_b);
    }
    // Both axes (nearly) along one line: the wider cone grown by the tiny angle between.
    if theta_d < 1e-6 {
        return (wa, (theta_a.max(theta_b) + theta_d).cos());
    }
    let theta_o = 0.5 * (theta_a + theta_d + theta_b);
    let axis = wa.cross(wb);
    if theta_o >= pi || axis.length_squared() < 1e-12 {
        return (wa, -1.0);
    }
    // Rotate wa toward wb by θ_o − θ_a (Rodrigues, about an axis orthogonal to wa).
    let k = axis.normalize();
    let theta_r = theta_o - theta_a;
    let w = (wa * theta_r.cos() + k.cross(wa) * theta_r.sin()).normalize();
    (w, theta_o.cos())
}

/// One node of the binary tree the builder makes, in depth-first order: a node's first child
/// follows it, its second child is `child_or_light` nodes further on.
#[derive(Clone, Copy, Debug)]
struct Node {
    /// The node's bounds, as its importance reads them.
    bounds: NodeImportance,
    /// For an interior node, the offset of the second child; for a leaf, [`LEAF_BIT`] | light.
    child_or_light: u32,
}

impl Node {
    #[inline]
    fn leaf_light(&self) -> Option<u32> {
        (self.child_or_light & LEAF_BIT != 0).then_some(self.child_or_light & !LEAF_BIT)
    }
}

/// Most children of a node of the sampled tree (§13.3: the binary tree collapsed two levels
/// at a time).
const WIDTH: usize = 4;

/// One node of the tree that sampling walks, in depth-first order: up to [`WIDTH`] children,
/// the children and grandchildren of one binary node (a leaf child stays a child), whose
/// importances are evaluated together, one SIMD lane each.
#[derive(Clone, Copy, Debug)]
struct WideNode {
    /// The children's bounds, one lane each (unused lanes have no power).
    lanes: Lanes,
    /// Per used lane, [`LEAF_BIT`] | light, or the index of the child's own wide node.
    child: [u32; WIDTH],
    /// Lanes used: 2 to [`WIDTH`] (1 only for the root of a tree of one light).
    used: u8,
}

/// [`NodeImportance`] of up to [`WIDTH`] nodes, field by field (structure of arrays).
#[derive(Clone, Copy, Debug)]
struct Lanes {
    centre: [f32x4; 3],
    half: [f32x4; 3],
    r2: f32x4,
    horizon_margin: f32x4,
    phi: f32x4,
    w: [f32x4; 3],
    cos_theta_o: f32x4,
    sin_theta_o: f32x4,
    cos_theta_e_slack: f32x4,
    /// All bits set in the lanes of two-sided nodes.
    two_sided: f32x4,
}

impl Lanes {
    /// The lanes of `nodes` (at most [`WIDTH`]); the rest have no power.
    fn new(nodes: &[NodeImportance]) -> Lanes {
        debug_assert!(!nodes.is_empty() && nodes.len() <= WIDTH);
        let lane = |k: usize| nodes.get(k).copied().unwrap_or(NodeImportance::NONE);
        let field =
            |f: &dyn Fn(&NodeImportance) -> f32| f32x4::new([0, 1, 2, 3].map(|k| f(&lane(k))));
        let vec3 = |f: &dyn Fn(&NodeImportance) -> Vec3| {
            [0, 1, 2].map(|axis| field(&|n: &NodeImportance| f(n)[axis]))
        };
        Lanes {
            centre: vec3(&|n| n.centre),
            half: vec3(&|n| n.half),
            r2: field(&|n| n.r2),
            horizon_margin: field(&|n| n.horizon_margin),
            phi: field(&|n| n.phi),
            w: vec3(&|n| n.w),
            cos_theta_o: field(&|n| n.cos_theta_o),
            sin_theta_o: field(&|n| n.sin_theta_o),
            cos_theta_e_slack: field(&|n| n.cos_theta_e_slack),
            two_sided: f32x4::new([0, 1, 2, 3].map(|k| {
                if lane(k).two_sided {
                    f32::from_bits(u32::MAX)
                } else {
                    0.0
                }
            })),
        }
    }

    /// [`NodeImportance::importance`] of every lane at once, without branches: the same
    /// formula, with each early return a mask (§13.2).
    #[inline(always)]
    fn importance(&self, ctx: LightContext) -> [f32; WIDTH] {
        let (zero, one) = (f32x4::splat(0.0), f32x4::splat(1.0));
        let slack = f32x4::splat(COS_SLACK);
        let p = [ctx.p.x, ctx.p.y, ctx.p.z].map(f32x4::splat);
        let t = [0, 1, 2].map(|a| p[a] - self.centre[a]);
        let d2_centre = t[0] * t[0] + t[1] * t[1] + t[2] * t[2];
        let r2 = self.r2;
        // Not on a point light, and at a finite distance.
        let mut alive = d2_centre.is_finite() & !(d2_centre.cmp_eq(zero) & r2.cmp_eq(zero));
        let positive = d2_centre.cmp_gt(zero);
        let dist = d2_centre.sqrt();
        let wi = [
            positive.blend(t[0] / dist, zero),
            positive.blend(t[1] / dist, zero),
            positive.blend(t[2] / dist, one),
        ];
        // θ_b, the half-angle of the cone of directions from the receiver into the sphere.
        let inside = d2_centre.cmp_le(r2);
        let sin2 = r2 / d2_centre;
        let cos_b = inside.blend(-one, (one - sin2).max(zero).sqrt());
        let sin_b = inside.blend(zero, sin2.sqrt());
        // θ'_e = max(0, θ_w − θ_o − θ_b).
        let cos_w = self.w[0] * wi[0] + self.w[1] * wi[1] + self.w[2] * wi[2];
        let cos_w = self.two_sided.blend(cos_w.abs(), cos_w);
        let (cos_x, sin_x) =
            cos_sin_of_difference4(cos_w, sin_of4(cos_w), self.cos_theta_o, self.sin_theta_o);
        let (cos_p, _) = cos_sin_of_difference4(cos_x, sin_x, cos_b, sin_b);
        alive &= cos_p.cmp_gt(self.cos_theta_e_slack);
        let d2 = d2_centre.max(r2).max(f32x4::splat(MIN_DIST2));
        let mut importance = self.phi * cos_p.max(slack) / d2;
        if let Some(n) = ctx.n {
            let n4 = [n.x, n.y, n.z].map(f32x4::splat);
            let na = [n.x.abs(), n.y.abs(), n.z.abs()].map(f32x4::splat);
            // The box below the receiver's horizon.
            let support = n4[0] * -t[0]
                + n4[1] * -t[1]
                + n4[2] * -t[2]
                + (na[0] * self.half[0] + na[1] * self.half[1] + na[2] * self.half[2]);
            alive &= support.cmp_gt(self.horizon_margin);
            // θ'_i = max(0, θ_i − θ_b).
            let cos_i = -(n4[0] * wi[0] + n4[1] * wi[1] + n4[2] * wi[2]);
            let (cos_ip, _) = cos_sin_of_difference4(cos_i, sin_of4(cos_i), cos_b, sin_b);
            alive &= cos_ip.cmp_gt(-slack);
            importance *= cos_ip.max(slack);
        }
        let importance = (alive & !importance.is_nan()).blend(importance, zero);
        importance.min(f32x4::splat(f32::MAX)).to_array()
    }
}

/// [`sin_of`] of four cosines.
#[inline(always)]
fn sin_of4(cos: f32x4) -> f32x4 {
    (f32x4::splat(1.0) - cos * cos)
        .max(f32x4::splat(0.0))
        .sqrt()
}

/// [`cos_sin_of_difference`] of four pairs of angles.
#[inline(always)]
fn cos_sin_of_difference4(
    cos_a: f32x4,
    sin_a: f32x4,
    cos_b: f32x4,
    sin_b: f32x4,
) -> (f32x4, f32x4) {
    let none = cos_a.cmp_ge(cos_b);
    (
        none.blend(f32x4::splat(1.0), cos_a * cos_b + sin_a * sin_b),
        none.blend(f32x4::splat(0.0), sin_a * cos_b - cos_a * sin_b),
    )
}

impl WideNode {
    /// The importances of the children at `ctx` (0 in unused lanes) and their suffix sums
    /// `Σ_{j ≥ k} imp[j]`, accumulated from the last lane to the first; `rest[0]`, their total,
    /// is the normaliser of the choice among them.
    #[inline]
    fn importances(&self, ctx: LightContext) -> ([f64; WIDTH], [f64; WIDTH]) {
        let imp = self.lanes.importance(ctx).map(|i| i as f64);
        let mut rest = [0.0f64; WIDTH];
        let mut acc = 0.0;
        for k in (0..WIDTH).rev() {
            acc += imp[k];
            rest[k] = acc;
        }
        (imp, rest)
    }

    /// The lane chosen with probability `imp[k] / rest[0]` (positive): successive choices
    /// "lane k or a later one" with probability `imp[k] / rest[k]`.
    #[inline]
    fn choose(imp: &[f64; WIDTH], rest: &[f64; WIDTH], choices: &mut Choices) -> usize {
        let last = (0..WIDTH).rev().find(|&k| imp[k] > 0.0).unwrap_or(0);
        (0..last)
            .find(|&k| imp[k] > 0.0 && choices.first(imp[k] / rest[k]))
            .unwrap_or(last)
    }
}

/// A light as the builder sees it.
#[derive(Clone, Copy, Debug)]
struct BuildLight {
    bounds: LightBounds,
    centroid: Vec3,
    light: u32,
}

/// Successive binary choices from the top 63 index bits of a [`SelectionU`] and then its coin
/// (§13.2): `u` is uniform over `0..range`; choosing "first" with probability `p` keeps the
/// first `⌊p · range⌋` values, so the choice has probability `p` up to `1/range` and what is
/// left of `u` stays exactly uniform for the next choice. The range shrinks by the chosen
/// probability at every level (to `pmf · 2⁶³` after a whole path); when it falls below 2³⁹ the
/// coin's top 24 bits, independent of the index, are appended once. 63 bits rather than 64 keep
/// every range, and the appended one, within `u64` (hardware conversions to and from `f64`).
struct Choices {
    u: u64,
    range: u64,
    coin: Option<u64>,
}

impl Choices {
    fn new(u: SelectionU) -> Choices {
        let coin = (u.coin as f64 * 16_777_216.0) as u64;
        Choices {
            u: u.index >> 1,
            range: 1 << 63,
            coin: (coin < 1 << 24).then_some(coin),
        }
    }

    /// True (first) with probability `p_first`.
    #[inline]
    fn first(&mut self, p_first: f64) -> bool {
        let t = ((self.range as f64 * p_first) as u64).min(self.range);
        let first = self.u < t;
        if first {
            self.range = t;
        } else {
            self.u -= t;
            self.range -= t;
        }
        if self.range < 1 << 39 {
            if let Some(c) = self.coin.take() {
                self.u = (self.u << 24) | c;
                self.range <<= 24;
            }
        }
        first
    }
}

/// A light BVH over a light set (see the module docs).
#[derive(Clone, Debug)]
pub struct TreeLightSampler {
    /// The tree, depth-first; empty when no light with position has power.
    nodes: Vec<WideNode>,
    /// The bounds of all the tree's lights (the root's importance decides whether the tree
    /// can contribute at all).
    root: Option<NodeImportance>,
    /// Levels of the deepest leaf of the binary tree the builder made.
    binary_depth: u32,
    /// Per light: whether it has a leaf in the tree.
    in_tree: Vec<bool>,
    /// Per light: the choices from the root to its leaf, bits `2k..2k+2` the lane taken at
    /// level `k`.
    trail: Vec<u64>,
    /// The distant lights (directional and the environment) with power, and their powers.
    directional: Vec<(u32, f32)>,
    /// Probability of choosing a directional light when the tree can contribute.
    p_directional: f64,
    /// `Some` when no light has power: the sampler chooses uniformly.
    uniform: Option<UniformLightSampler>,
}

impl TreeLightSampler {
    /// The tree over `lights`, the light set of `scene`.
    pub fn new(scene: &Scene, lights: &LightSet) -> Self {
        Self::with_max_depth(scene, lights, MAX_DEPTH)
    }

    /// [`Self::new`] with leaves at most `max_depth` (≤ [`MAX_DEPTH`]) levels below the root.
    fn with_max_depth(scene: &Scene, lights: &LightSet, max_depth: u32) -> Self {
        debug_assert!(max_depth <= MAX_DEPTH);
        let powers = lights.powers(scene);
        let usable = |phi: f32| phi > 0.0 && phi.is_finite();
        let mut items: Vec<BuildLight> = (0..lights.len() as u32)
            .into_par_iter()
            .filter_map(|l| {
                let phi = powers[l as usize];
                if !usable(phi) {
                    return None;
                }
                light_bounds(scene, lights, l, phi).map(|bounds| BuildLight {
                    centroid: 0.5 * (bounds.min + bounds.max),
                    bounds,
                    light: l,
                })
            })
            .collect();
        let directional: Vec<(u32, f32)> = (lights.triangle_count() as u32..lights.len() as u32)
            .filter(|&l| lights.is_distant(l) && usable(powers[l as usize]))
            .map(|l| (l, powers[l as usize]))
            .collect();

        let mut nodes = Vec::new();
        if !items.is_empty() {
            nodes = vec![
                Node {
                    bounds: NodeImportance::new(&items[0].bounds),
                    child_or_light: 0,
                };
                2 * items.len() - 1
            ];
            build(&mut items, &mut nodes, 0, max_depth);
        }
        let root = nodes.first().map(|n| n.bounds);
        let binary_depth = if nodes.is_empty() {
            0
        } else {
            binary_depth(&nodes)
        };
        let mut wide = Vec::with_capacity(nodes.len() / 2 + 1);
        if !nodes.is_empty() {
            collapse(&nodes, 0, &mut wide);
        }
        drop(nodes);
        let mut in_tree = vec![false; lights.len()];
        let mut trail = vec![0u64; lights.len()];
        if !wide.is_empty() {
            record_trails(&wide, &mut in_tree, &mut trail);
        }

        let phi_tree = root.map_or(0.0, |r| r.phi as f64);
        let phi_directional: f64 = directional.iter().map(|&(_, p)| p as f64).sum();
        let total = phi_tree + phi_directional;
        let uniform = (total == 0.0).then(|| UniformLightSampler::new(lights));
        TreeLightSampler {
            nodes: wide,
            root,
            binary_depth,
            in_tree,
            trail,
            directional,
            p_directional: if total > 0.0 {
                phi_directional / total
            } else {
                0.0
            },
            uniform,
        }
    }

    /// Levels of the deepest leaf of the binary tree (0 for a single light); the sampled tree
    /// has half as many, rounded up.
    pub fn depth(&self) -> u32 {
        self.binary_depth
    }

    /// The probability of choosing a directional light at `ctx` (§13.4): their power share,
    /// or 1 when the tree has nothing that can contribute there.
    fn p_directional(&self, ctx: LightContext) -> f64 {
        if self.directional.is_empty() {
            return 0.0;
        }
        match &self.root {
            Some(root) if root.importance(ctx) > 0.0 => self.p_directional,
            _ => 1.0,
        }
    }
}

impl LightSampler for TreeLightSampler {
    fn sample(&self, ctx: LightContext, u: SelectionU) -> Option<SampledLight> {
        if let Some(uniform) = &self.uniform {
            return uniform.sample(ctx, u);
        }
        if u.coin.is_nan() {
            return None;
        }
        let mut choices = Choices::new(u);
        let p_dir = self.p_directional(ctx);
        let (light, pmf) = if p_dir > 0.0 && (p_dir >= 1.0 || choices.first(p_dir)) {
            // One directional light by power: successive choices "this one or a later one".
            let mut rest: f64 = self.directional.iter().map(|&(_, p)| p as f64).sum();
            let total = rest;
            let mut chosen = self.directional[self.directional.len() - 1];
            for &(l, phi) in &self.directional[..self.directional.len() - 1] {
                if choices.first(phi as f64 / rest) {
                    chosen = (l, phi);
                    break;
                }
                rest -= phi as f64;
            }
            (chosen.0, p_dir * chosen.1 as f64 / total)
        } else {
            if self.nodes.is_empty() {
                return None;
            }
            let mut pmf = 1.0 - p_dir;
            let mut i = 0usize;
            loop {
                let node = &self.nodes[i];
                let (imp, rest) = node.importances(ctx);
                let total = rest[0];
                if total <= 0.0 {
                    return None;
                }
                let k = WideNode::choose(&imp, &rest, &mut choices);
                pmf *= imp[k] / total;
                let child = node.child[k];
                if child & LEAF_BIT != 0 {
                    break (child & !LEAF_BIT, pmf);
                }
                i = child as usize;
            }
        };
        let pmf = pmf as f32;
        (pmf > 0.0).then_some(SampledLight { light, pmf })
    }

    fn pmf(&self, ctx: LightContext, light: u32) -> f32 {
        if let Some(uniform) = &self.uniform {
            return uniform.pmf(ctx, light);
        }
        let Some(&in_tree) = self.in_tree.get(light as usize) else {
            return 0.0;
        };
        let p_dir = self.p_directional(ctx);
        if !in_tree {
            let total: f64 = self.directional.iter().map(|&(_, p)| p as f64).sum();
            return self
                .directional
                .iter()
                .find(|&&(l, _)| l == light)
                .map_or(0.0, |&(_, phi)| (p_dir * phi as f64 / total) as f32);
        }
        let mut trail = self.trail[light as usize];
        let mut pmf = 1.0 - p_dir;
        let mut i = 0usize;
        loop {
            let node = &self.nodes[i];
            let (imp, rest) = node.importances(ctx);
            let total = rest[0];
            if total <= 0.0 {
                return 0.0;
            }
            let k = (trail & 3) as usize;
            trail >>= 2;
            pmf *= imp[k] / total;
            let child = node.child[k];
            if child & LEAF_BIT != 0 {
                debug_assert_eq!(child & !LEAF_BIT, light);
                return pmf as f32;
            }
            i = child as usize;
        }
    }
}

/// The bounds of one light with power `phi` (§13.1); `None` for directional lights and the
/// environment (outside the tree) and indices out of range.
fn light_bounds(scene: &Scene, lights: &LightSet, light: u32, phi: f32) -> Option<LightBounds> {
    if let Some(tri) = lights.triangle(light) {
        let two_sided = scene
            .materials
            .get(tri.material as usize)
            .is_some_and(|m| m.double_sided);
        return Some(LightBounds {
            min: tri.p[0].min(tri.p[1]).min(tri.p[2]),
            max: tri.p[0].max(tri.p[1]).max(tri.p[2]),
            phi,
            w: tri.n,
            cos_theta_o: 1.0,
            cos_theta_e: 0.0,
            two_sided,
        });
    }
    let punctual = lights.punctual(light)?;
    let (w, cos_theta_o, cos_theta_e) = match punctual.kind {
        PunctualKind::Directional => return None,
        // Every direction, from one point.
        PunctualKind::Point => (Vec3::Z, -1.0, 0.0),
        // Along the spot's axis, out to the outer cone where the attenuation reaches 0.
        PunctualKind::Spot {
            outer_cone_angle, ..
        } => {
            let w = punctual.direction.normalize_or_zero();
            if w == Vec3::ZERO {
                (Vec3::Z, -1.0, 0.0)
            } else {
                (w, 1.0, outer_cone_angle.min(std::f32::consts::PI).cos())
            }
        }
    };
    Some(LightBounds {
        min: punctual.position,
        max: punctual.position,
        phi,
        w,
        cos_theta_o,
        cos_theta_e,
        two_sided: false,
    })
}

/// ⌈log₂ n⌉ for n ≥ 1.
fn ceil_log2(n: usize) -> u32 {
    usize::BITS - (n - 1).leading_zeros()
}

/// Builds the subtree of `items` (at least one) into `nodes` (exactly `2·len − 1` of them) at
/// `depth` below the root, no leaf deeper than `max_depth` (§13.3).
fn build(items: &mut [BuildLight], nodes: &mut [Node], depth: u32, max_depth: u32) {
    debug_assert_eq!(nodes.len(), 2 * items.len() - 1);
    let bounds = NodeImportance::new(
        &items[1..]
            .iter()
            .fold(items[0].bounds, |b, it| b.union(&it.bounds)),
    );
    if items.len() == 1 {
        nodes[0] = Node {
            bounds,
            child_or_light: LEAF_BIT | items[0].light,
        };
        return;
    }
    let split = split_point(items, depth, max_depth);
    let (left_items, right_items) = items.split_at_mut(split);
    let (node, rest) = nodes.split_at_mut(1);
    let (left_nodes, right_nodes) = rest.split_at_mut(2 * split - 1);
    node[0] = Node {
        bounds,
        child_or_light: 2 * split as u32,
    };
    if left_items.len() + right_items.len() > PARALLEL_BUILD {
        rayon::join(
            || build(left_items, left_nodes, depth + 1, max_depth),
            || build(right_items, right_nodes, depth + 1, max_depth),
        );
    } else {
        build(left_items, left_nodes, depth + 1, max_depth);
        build(right_items, right_nodes, depth + 1, max_depth);
    }
}

/// Reorders `items` (two or more) so that `items[..k]` and `items[k..]` are the two children,
/// and returns `k`: the bucketed split of least cost over the three axes, or the median along
/// the widest axis when the centroids coincide or a leaf could otherwise end up deeper than
/// `max_depth` (the median split of n lights needs ⌈log₂ n⌉ more levels).
fn split_point(items: &mut [BuildLight], depth: u32, max_depth: u32) -> usize {
    let n = items.len();
    let (mut cmin, mut cmax) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for it in items.iter() {
        cmin = cmin.min(it.centroid);
        cmax = cmax.max(it.centroid);
    }
    let extent = cmax - cmin;
    let widest = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let max_extent = extent[widest];
    let median = |items: &mut [BuildLight]| {
        items.select_nth_unstable_by(n / 2, |a, b| {
            a.centroid[widest]
                .total_cmp(&b.centroid[widest])
                .then(a.light.cmp(&b.light))
        });
        n / 2
    };
    if max_extent.is_nan() || max_extent <= 0.0 || depth + ceil_log2(n) >= max_depth {
        return median(items);
    }
    let pad = 1e-3 * max_extent;
    let bucket_of = |c: Vec3, axis: usize| -> usize {
        let t = (c[axis] - cmin[axis]) / extent[axis];
        ((t * BUCKETS as f32) as usize).min(BUCKETS - 1)
    };
    // (cost, axis, first bucket of the second child)
    let mut best: Option<(f32, usize, usize)> = None;
    for axis in 0..3 {
        if extent[axis].is_nan() || extent[axis] <= 0.0 {
            continue;
        }
        let mut buckets: [Option<LightBounds>; BUCKETS] = [None; BUCKETS];
        for it in items.iter() {
            let b = &mut buckets[bucket_of(it.centroid, axis)];
            *b = Some(b.map_or(it.bounds, |x| x.union(&it.bounds)));
        }
        // Costs of every prefix and suffix of buckets.
        let mut below = [None::<LightBounds>; BUCKETS];
        let mut acc: Option<LightBounds> = None;
        for k in 0..BUCKETS {
            acc = match (acc, buckets[k]) {
                (Some(a), Some(b)) => Some(a.union(&b)),
                (a, b) => a.or(b),
            };
            below[k] = acc;
        }
        let kr = max_extent / extent[axis];
        let mut above: Option<LightBounds> = None;
        for k in (1..BUCKETS).rev() {
            above = match (above, buckets[k]) {
                (Some(a), Some(b)) => Some(a.union(&b)),
                (a, b) => a.or(b),
            };
            if let (Some(l), Some(r)) = (below[k - 1], above) {
                let cost = kr * (l.cost(pad) + r.cost(pad));
                if best.map_or(true, |(c, _, _)| cost < c) {
                    best = Some((cost, axis, k));
                }
            }
        }
    }
    let Some((_, axis, k)) = best else {
        return median(items);
    };
    // Partition in place, keeping the order deterministic.
    let mut first = 0;
    for i in 0..n {
        if bucket_of(items[i].centroid, axis) < k {
            items.swap(i, first);
            first += 1;
        }
    }
    if first == 0 || first == n {
        return median(items);
    }
    first
}

/// Levels of the deepest leaf of the binary tree `nodes`.
fn binary_depth(nodes: &[Node]) -> u32 {
    let (mut stack, mut deepest) = (vec![(0usize, 0u32)], 0);
    while let Some((i, depth)) = stack.pop() {
        if nodes[i].leaf_light().is_some() {
            deepest = deepest.max(depth);
        } else {
            stack.push((i + 1, depth + 1));
            stack.push((i + nodes[i].child_or_light as usize, depth + 1));
        }
    }
    deepest
}

/// Appends to `wide` the wide node of binary node `b` and, depth-first, those below it;
/// returns its index (§13.3). Its lanes are `b`'s children, each interior child replaced by
/// its own two children; an interior lane therefore sits two binary levels below `b`, and a
/// leaf `L` levels below the root is at most `⌈L / 2⌉` wide levels down.
fn collapse(nodes: &[Node], b: usize, wide: &mut Vec<WideNode>) -> u32 {
    let second = |i: usize| i + nodes[i].child_or_light as usize;
    let (mut lanes, mut count) = ([b; WIDTH], 0);
    if nodes[b].leaf_light().is_some() {
        count = 1;
    } else {
        for c in [b + 1, second(b)] {
            if nodes[c].leaf_light().is_some() {
                lanes[count] = c;
                count += 1;
            } else {
                lanes[count] = c + 1;
                lanes[count + 1] = second(c);
                count += 2;
            }
        }
    }
    let index = wide.len();
    let bounds = lanes.map(|i| nodes[i].bounds);
    wide.push(WideNode {
        lanes: Lanes::new(&bounds[..count]),
        child: [0; WIDTH],
        used: count as u8,
    });
    for (k, &lane) in lanes[..count].iter().enumerate() {
        let child = match nodes[lane].leaf_light() {
            Some(light) => LEAF_BIT | light,
            None => collapse(nodes, lane, wide),
        };
        wide[index].child[k] = child;
    }
    index as u32
}

/// Marks each tree light and fills its trail by walking the wide tree from the root.
fn record_trails(nodes: &[WideNode], in_tree: &mut [bool], trail: &mut [u64]) {
    let mut stack = vec![(0usize, 0u64, 0u32)];
    while let Some((i, bits, depth)) = stack.pop() {
        let node = &nodes[i];
        debug_assert!(2 * depth < u64::BITS);
        for (k, &child) in node.child[..node.used as usize].iter().enumerate() {
            let bits = bits | (k as u64) << (2 * depth);
            if child & LEAF_BIT != 0 {
                let light = (child & !LEAF_BIT) as usize;
                in_tree[light] = true;
                trail[light] = bits;
            } else {
                stack.push((child as usize, bits, depth + 1));
            }
        }
    }
}

#[cfg(test)]
mod tests;
