//! The light tree (docs/restir.md §13): a bounding volume hierarchy over the lights whose nodes
//! carry the total power, a box and a cone bounding the emitters' normals, so that a light can
//! be chosen in proportion to a conservative estimate of what each subtree contributes at the
//! receiver (the scheme of pbrt-v4's BVH light sampler and of Cycles' light tree).
//!
//! Triangles, point and spot lights live in the tree; directional lights and the environment,
//! which have no position, are chosen beside it with their share of the power (§13.4). Lights of zero power
//! are never chosen, as with the power sampler; when no light has power the sampler chooses
//! uniformly.

use glam::Vec3;
use rayon::prelude::*;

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

/// Most levels below the root: the bit trail of a light is one `u64` (§13.3).
const MAX_DEPTH: u32 = 64;

/// Marks a light that has no leaf in the tree.
const NO_LEAF: u32 = u32::MAX;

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

/// One node, in depth-first order: a node's first child follows it, its second child is
/// `child_or_light` nodes further on.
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

/// A light as the builder sees it.
#[derive(Clone, Copy, Debug)]
struct BuildLight {
    bounds: LightBounds,
    centroid: Vec3,
    light: u32,
}

/// The two children's probabilities from their importances (0 when neither can contribute).
#[inline]
fn child_probabilities(left: f32, right: f32) -> Option<(f64, f64)> {
    let sum = left as f64 + right as f64;
    (sum > 0.0).then(|| (left as f64 / sum, right as f64 / sum))
}

/// Successive binary choices from the 64 index bits of a [`SelectionU`] and then its coin
/// (§13.2): `u` is uniform over `0..range`; choosing "first" with probability `p` keeps the
/// first `⌊p · range⌋` values, so the choice has probability `p` up to `1/range` and what is
/// left of `u` stays exactly uniform for the next choice. The range shrinks by the chosen
/// probability at every level (to `pmf · 2⁶⁴` after a whole path); when it falls below 2⁴⁰ the
/// coin's top 24 bits, independent of the index, are appended once.
struct Choices {
    u: u128,
    range: u128,
    coin: Option<u128>,
}

impl Choices {
    fn new(u: SelectionU) -> Choices {
        let coin = (u.coin as f64 * 16_777_216.0) as u128;
        Choices {
            u: u.index as u128,
            range: 1 << 64,
            coin: (coin < 1 << 24).then_some(coin),
        }
    }

    /// True (first) with probability `p_first`.
    #[inline]
    fn first(&mut self, p_first: f64) -> bool {
        let t = ((self.range as f64 * p_first) as u128).min(self.range);
        let first = self.u < t;
        if first {
            self.range = t;
        } else {
            self.u -= t;
            self.range -= t;
        }
        if self.range < 1 << 40 {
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
    nodes: Vec<Node>,
    /// Per light: its leaf's index in `nodes`, or [`NO_LEAF`].
    leaf_of: Vec<u32>,
    /// Per light: the choices from the root to its leaf, bit `k` set when level `k` took the
    /// second child.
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
        let mut leaf_of = vec![NO_LEAF; lights.len()];
        let mut trail = vec![0u64; lights.len()];
        if !nodes.is_empty() {
            record_trails(&nodes, &mut leaf_of, &mut trail);
        }

        let phi_tree = nodes.first().map_or(0.0, |n| n.bounds.phi as f64);
        let phi_directional: f64 = directional.iter().map(|&(_, p)| p as f64).sum();
        let total = phi_tree + phi_directional;
        let uniform = (total == 0.0).then(|| UniformLightSampler::new(lights));
        TreeLightSampler {
            nodes,
            leaf_of,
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

    /// Levels of the deepest leaf (0 for a single light).
    pub fn depth(&self) -> u32 {
        (0..self.leaf_of.len())
            .filter(|&l| self.leaf_of[l] != NO_LEAF)
            .map(|l| self.path_len(l as u32))
            .max()
            .unwrap_or(0)
    }

    /// Levels from the root to the leaf of `light` (in the tree).
    fn path_len(&self, light: u32) -> u32 {
        let (mut i, mut depth) = (0usize, 0u32);
        let trail = self.trail[light as usize];
        while self.nodes[i].leaf_light().is_none() {
            i = self.child(i, (trail >> depth) & 1 == 1);
            depth += 1;
        }
        depth
    }

    /// The first (`second` false) or second child of interior node `i`.
    #[inline]
    fn child(&self, i: usize, second: bool) -> usize {
        if second {
            i + self.nodes[i].child_or_light as usize
        } else {
            i + 1
        }
    }

    /// The probability of choosing a directional light at `ctx` (§13.4): their power share,
    /// or 1 when the tree has nothing that can contribute there.
    fn p_directional(&self, ctx: LightContext) -> f64 {
        if self.directional.is_empty() {
            return 0.0;
        }
        match self.nodes.first() {
            Some(root) if root.bounds.importance(ctx) > 0.0 => self.p_directional,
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
                if let Some(light) = self.nodes[i].leaf_light() {
                    break (light, pmf);
                }
                let (first, second) = (self.child(i, false), self.child(i, true));
                let (p_first, p_second) = child_probabilities(
                    self.nodes[first].bounds.importance(ctx),
                    self.nodes[second].bounds.importance(ctx),
                )?;
                if choices.first(p_first) {
                    pmf *= p_first;
                    i = first;
                } else {
                    pmf *= p_second;
                    i = second;
                }
            }
        };
        let pmf = pmf as f32;
        (pmf > 0.0).then_some(SampledLight { light, pmf })
    }

    fn pmf(&self, ctx: LightContext, light: u32) -> f32 {
        if let Some(uniform) = &self.uniform {
            return uniform.pmf(ctx, light);
        }
        let Some(&leaf) = self.leaf_of.get(light as usize) else {
            return 0.0;
        };
        let p_dir = self.p_directional(ctx);
        if leaf == NO_LEAF {
            let total: f64 = self.directional.iter().map(|&(_, p)| p as f64).sum();
            return self
                .directional
                .iter()
                .find(|&&(l, _)| l == light)
                .map_or(0.0, |&(_, phi)| (p_dir * phi as f64 / total) as f32);
        }
        let trail = self.trail[light as usize];
        let mut pmf = 1.0 - p_dir;
        let (mut i, mut depth) = (0usize, 0u32);
        while self.nodes[i].leaf_light().is_none() {
            let (first, second) = (self.child(i, false), self.child(i, true));
            let Some((p_first, p_second)) = child_probabilities(
                self.nodes[first].bounds.importance(ctx),
                self.nodes[second].bounds.importance(ctx),
            ) else {
                return 0.0;
            };
            if (trail >> depth) & 1 == 1 {
                pmf *= p_second;
                i = second;
            } else {
                pmf *= p_first;
                i = first;
            }
            depth += 1;
        }
        debug_assert_eq!(i as u32, leaf);
        pmf as f32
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

/// Fills each tree light's leaf index and bit trail by walking `nodes` from the root.
fn record_trails(nodes: &[Node], leaf_of: &mut [u32], trail: &mut [u64]) {
    let mut stack = vec![(0usize, 0u64, 0u32)];
    while let Some((i, bits, depth)) = stack.pop() {
        match nodes[i].leaf_light() {
            Some(light) => {
                leaf_of[light as usize] = i as u32;
                trail[light as usize] = bits;
            }
            None => {
                debug_assert!(depth < MAX_DEPTH);
                stack.push((i + 1, bits, depth + 1));
                let second = i + nodes[i].child_or_light as usize;
                stack.push((second, bits | 1 << depth, depth + 1));
            }
        }
    }
}

#[cfg(test)]
mod tests;
