//! Tests of the light tree: its choices follow its pmf (chi-square, with a wrong pmf as the
//! negative control), the pmf sums to one, no light that can light a receiver has mass 0
//! there, the depth stays within the bit trail, and the build does not depend on the threads.

use glam::{Quat, Vec2, Vec3};
use wide::f32x4;

use super::*;
use crate::lights::{li_triangle, luminance};
use crate::materials::Material;
use crate::sampling::chi2::{chi2_test, SIGNIFICANCE};
use crate::sampling::Rng;
use crate::scene::{Mesh, PunctualLight};

/// A uniform point of the box [-h, h]³.
fn point_in(rng: &mut Rng, h: f32) -> Vec3 {
    Vec3::new(
        rng.next_f32() * 2.0 - 1.0,
        rng.next_f32() * 2.0 - 1.0,
        rng.next_f32() * 2.0 - 1.0,
    ) * h
}

/// A uniform unit vector.
fn direction(rng: &mut Rng) -> Vec3 {
    let z = 1.0 - 2.0 * rng.next_f32();
    let phi = 2.0 * std::f32::consts::PI * rng.next_f32();
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// 240 emissive triangles of random sizes and orientations in [-5, 5]³ (four emissions, two
/// of the materials double-sided), 40 point lights (one black), 30 spot lights of random
/// directions and cones, and two directional lights.
fn mixed_scene(seed: u64) -> Scene {
    let mut rng = Rng::new(seed, 3);
    let emitter = |e: Vec3, double_sided: bool| Material {
        emissive: e,
        double_sided,
        ..Material::default()
    };
    let materials = vec![
        emitter(Vec3::new(1.0, 0.8, 0.6), false),
        emitter(Vec3::splat(5.0), false),
        emitter(Vec3::new(0.2, 0.4, 2.0), true),
        emitter(Vec3::splat(0.05), true),
    ];
    let mut mesh = Mesh {
        name: "emitters".into(),
        ..Mesh::default()
    };
    for t in 0..240u32 {
        let c = point_in(&mut rng, 5.0);
        let size = 0.05 + 0.95 * rng.next_f32();
        let rot = Quat::from_axis_angle(direction(&mut rng), 6.0 * rng.next_f32());
        let base = mesh.positions.len() as u32;
        for v in [Vec3::ZERO, Vec3::X, Vec3::new(0.3, 0.9, 0.0)] {
            mesh.positions.push(c + rot * (v * size));
        }
        mesh.indices.push([base, base + 1, base + 2]);
        mesh.material_of_triangle.push(t % 4);
    }
    let mut lights = Vec::new();
    for k in 0..40 {
        lights.push(PunctualLight {
            name: format!("point {k}"),
            kind: PunctualKind::Point,
            intensity: if k == 7 {
                Vec3::ZERO
            } else {
                Vec3::new(1.0, 0.9, 0.7) * (0.05 + rng.next_f32())
            },
            position: point_in(&mut rng, 5.0),
            direction: Vec3::NEG_Z,
            range: None,
        });
    }
    for k in 0..30 {
        let outer = 0.2 + 1.0 * rng.next_f32();
        lights.push(PunctualLight {
            name: format!("spot {k}"),
            kind: PunctualKind::Spot {
                inner_cone_angle: 0.5 * outer,
                outer_cone_angle: outer,
            },
            intensity: Vec3::splat(0.1 + 3.0 * rng.next_f32()),
            position: point_in(&mut rng, 5.0),
            direction: direction(&mut rng),
            range: None,
        });
    }
    for (k, d) in [Vec3::new(0.3, -1.0, 0.2), Vec3::new(-0.5, -0.2, 0.8)]
        .into_iter()
        .enumerate()
    {
        lights.push(PunctualLight {
            name: format!("sun {k}"),
            kind: PunctualKind::Directional,
            intensity: Vec3::splat(0.02 * (k + 1) as f32),
            position: Vec3::ZERO,
            direction: d.normalize(),
            range: None,
        });
    }
    Scene {
        lights,
        ..crate::integrators::path::tests::one_instance(mesh, materials)
    }
}

/// Receivers: points in [-6, 6]³, with a random normal, or none for every third.
fn contexts(count: usize, seed: u64) -> Vec<LightContext> {
    let mut rng = Rng::new(seed, 11);
    (0..count)
        .map(|k| {
            let p = point_in(&mut rng, 6.0);
            let n = direction(&mut rng);
            if k % 3 == 2 {
                LightContext::point(p)
            } else {
                LightContext::surface(p, n)
            }
        })
        .collect()
}

/// Draws `draws` lights for `ctx`, checking that each sample's mass is `pmf(ctx, light)`;
/// the count of each light.
fn histogram(tree: &TreeLightSampler, ctx: LightContext, draws: u64, seed: u64) -> Vec<f64> {
    let mut counts = vec![0.0f64; tree.trail.len()];
    let mut rng = Rng::new(seed, 0);
    for _ in 0..draws {
        if let Some(s) = tree.sample(ctx, SelectionU::from_rng(&mut rng)) {
            assert_eq!(s.pmf, tree.pmf(ctx, s.light), "sample's pmf vs pmf()");
            counts[s.light as usize] += 1.0;
        }
    }
    counts
}

/// Chi-square of the lights drawn at six receivers against `draws · pmf(ctx, ·)` (Šidák over
/// the six, at [`SIGNIFICANCE`]). The negative control: the masses the tree would give without
/// the receiver's normal (a pmf that forgets one factor) are rejected at every receiver that
/// has a normal.
#[test]
fn chi2_sampled_lights_match_pmf_at_several_receivers() {
    let scene = mixed_scene(1);
    let lights = LightSet::new(&scene);
    assert_eq!(lights.len(), 240 + 72);
    let tree = TreeLightSampler::new(&scene, &lights);
    let contexts = contexts(6, 2);
    let draws = 300_000u64;
    for (k, &ctx) in contexts.iter().enumerate() {
        let observed = histogram(&tree, ctx, draws, 100 + k as u64);
        let expected: Vec<f64> = (0..lights.len() as u32)
            .map(|l| draws as f64 * tree.pmf(ctx, l) as f64)
            .collect();
        if let Err(e) = chi2_test(&observed, &expected).check(SIGNIFICANCE, 6) {
            panic!("receiver {k} ({ctx:?}): {e}");
        }
        if ctx.n.is_some() {
            let without_normal = LightContext::point(ctx.p);
            let wrong: Vec<f64> = (0..lights.len() as u32)
                .map(|l| draws as f64 * tree.pmf(without_normal, l) as f64)
                .collect();
            assert!(
                chi2_test(&observed, &wrong).check(SIGNIFICANCE, 6).is_err(),
                "receiver {k}: the pmf without the receiver's normal was not rejected"
            );
        }
    }
}

/// The mass of the dead ends of the descent at `ctx`: nodes reached with positive mass whose
/// children all have importance 0 (the bounds prove that none of their lights contributes;
/// [`TreeLightSampler::sample`] returns `None` there).
fn dead_end_mass(tree: &TreeLightSampler, ctx: LightContext) -> f64 {
    fn walk(tree: &TreeLightSampler, ctx: LightContext, i: usize, mass: f64) -> f64 {
        let node = &tree.nodes[i];
        let (imp, rest) = node.importances(ctx);
        let total = rest[0];
        if total <= 0.0 {
            return mass;
        }
        (0..node.used as usize)
            .filter(|&k| node.child[k] & LEAF_BIT == 0 && imp[k] > 0.0)
            .map(|k| walk(tree, ctx, node.child[k] as usize, mass * imp[k] / total))
            .sum()
    }
    if tree.nodes.is_empty() {
        return 0.0;
    }
    walk(tree, ctx, 0, 1.0 - tree.p_directional(ctx))
}

/// The four-lane importance of every node of the tree of the mixed scene is the scalar one
/// (§13.2) to within rounding, and 0 exactly where the scalar one is, at 300 receivers.
#[test]
fn lanes_give_the_scalar_importance() {
    let scene = mixed_scene(9);
    let lights = LightSet::new(&scene);
    let tree = TreeLightSampler::new(&scene, &lights);
    let mut checked = 0;
    for ctx in contexts(300, 10) {
        for node in &tree.nodes {
            let got = node.lanes.importance(ctx);
            for (k, &got) in got.iter().enumerate() {
                let lane = |v: f32x4| v.to_array()[k];
                let bounds = NodeImportance {
                    centre: Vec3::from_array(node.lanes.centre.map(lane)),
                    half: Vec3::from_array(node.lanes.half.map(lane)),
                    r2: lane(node.lanes.r2),
                    horizon_margin: lane(node.lanes.horizon_margin),
                    phi: lane(node.lanes.phi),
                    w: Vec3::from_array(node.lanes.w.map(lane)),
                    cos_theta_o: lane(node.lanes.cos_theta_o),
                    sin_theta_o: lane(node.lanes.sin_theta_o),
                    cos_theta_e_slack: lane(node.lanes.cos_theta_e_slack),
                    two_sided: lane(node.lanes.two_sided).to_bits() != 0,
                };
                let want = bounds.importance(ctx);
                assert_eq!(
                    got == 0.0,
                    want == 0.0,
                    "{ctx:?}, lane {k}: {got} vs {want}"
                );
                assert!(
                    (got - want).abs() <= 1e-5 * want,
                    "{ctx:?}, lane {k}: {got} vs {want}"
                );
                if k >= node.used as usize {
                    assert_eq!(got, 0.0, "unused lane {k}");
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 10_000, "{checked} lanes");
}

/// At 200 receivers: Σ pmf + the dead ends' mass = 1 (the scene has directional lights, so
/// some light is always possible), the dead ends are rare, sampling fails exactly that often
/// (z-test), every mass is in [0, 1], the black point light is never chosen, and an index out
/// of range has mass 0.
#[test]
fn pmf_sums_to_one() {
    let scene = mixed_scene(3);
    let lights = LightSet::new(&scene);
    let tree = TreeLightSampler::new(&scene, &lights);
    let black = lights.triangle_count() as u32 + 7;
    let mut dead_total = 0.0;
    let contexts = contexts(200, 4);
    for &ctx in &contexts {
        let pmfs: Vec<f64> = (0..lights.len() as u32)
            .map(|l| tree.pmf(ctx, l) as f64)
            .collect();
        let sum: f64 = pmfs.iter().sum();
        let dead = dead_end_mass(&tree, ctx);
        dead_total += dead;
        assert!(
            (sum + dead - 1.0).abs() < 1e-5,
            "{ctx:?}: Σ pmf = {sum}, dead ends {dead}"
        );
        assert!(pmfs.iter().all(|&p| (0.0..=1.0).contains(&p)));
        assert_eq!(pmfs[black as usize], 0.0, "the black light");
        assert_eq!(tree.pmf(ctx, lights.len() as u32), 0.0);
    }
    let mean_dead = dead_total / contexts.len() as f64;
    println!("mean dead-end mass {mean_dead:.4}");
    // A guard on efficiency in this adversarial scene (random orientations: half the one-sided
    // emitters of a node may face away from a receiver its bounds cannot rule out).
    assert!(mean_dead < 0.2, "dead ends take {mean_dead} of the mass");
    // Failed draws at the receiver with the most dead-end mass.
    let (ctx, dead) = contexts
        .iter()
        .map(|&c| (c, dead_end_mass(&tree, c)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let draws = 100_000u64;
    let mut rng = Rng::new(12, 0);
    let failed = (0..draws)
        .filter(|_| tree.sample(ctx, SelectionU::from_rng(&mut rng)).is_none())
        .count() as f64;
    let sigma = (draws as f64 * dead * (1.0 - dead)).sqrt().max(1.0);
    assert!(
        (failed - draws as f64 * dead).abs() < 4.5 * sigma,
        "failed draws: expected {:.1}, saw {failed}",
        draws as f64 * dead
    );
}

/// Brute force over 300 receivers: a light that delivers light there (through the normal's
/// side) from any of 24 points (random ones and points near its corners, for triangles) has a
/// positive mass.
#[test]
fn pmf_is_positive_wherever_a_light_contributes() {
    let scene = mixed_scene(5);
    let lights = LightSet::new(&scene);
    let tree = TreeLightSampler::new(&scene, &lights);
    let mut rng = Rng::new(6, 1);
    let corners = [
        Vec2::new(1e-3, 1e-3),
        Vec2::new(1.0 - 2e-3, 1e-3),
        Vec2::new(1e-3, 1.0 - 2e-3),
    ];
    let (mut checked, mut contributing) = (0usize, 0usize);
    for ctx in contexts(300, 7) {
        let receives = |wi: Vec3| ctx.n.map_or(true, |n| n.dot(wi) > 0.0);
        for l in 0..lights.len() as u32 {
            if lights.power(&scene, l) <= 0.0 {
                continue;
            }
            checked += 1;
            let contributes = if let Some(tri) = lights.triangle(l) {
                let emission = lights
                    .emission(&scene, &lights.triangle_point(l, Vec2::ZERO).unwrap())
                    .unwrap();
                (0..24).any(|k| {
                    let u = if k < 3 { corners[k] } else { rng.next_vec2() };
                    let b = crate::sampling::warp::sample_uniform_triangle(u);
                    let bary = if k < 3 { u } else { Vec2::new(b.y, b.z) };
                    let point = lights.triangle_point(l, bary).unwrap();
                    debug_assert_eq!(point.n, tri.n);
                    li_triangle(&point, &emission, ctx.p)
                        .is_some_and(|li| luminance(li.li) > 0.0 && receives(li.wi))
                })
            } else {
                let point = lights.sample_point(l, Vec2::ZERO).unwrap().point;
                lights
                    .li(&scene, &point, ctx.p)
                    .is_some_and(|li| luminance(li.li) > 0.0 && receives(li.wi))
            };
            if contributes {
                contributing += 1;
                assert!(
                    tree.pmf(ctx, l) > 0.0,
                    "light {l} lights {ctx:?} but has mass 0 there"
                );
            }
        }
    }
    // The check must not be vacuous, nor every light contribute everywhere.
    assert!(
        contributing > checked / 4 && contributing < checked,
        "{contributing} of {checked}"
    );
}

/// Evenly spaced point lights on a line with powers growing 5% from one to the next: the
/// bucketed splits are uneven (13 levels for 300 lights, where 9 would do). Built with a limit
/// of 10 levels, the median splits take over where needed, no leaf is deeper, and the choices
/// still follow the pmf.
#[test]
fn depth_is_limited_and_sampling_stays_exact() {
    let lights: Vec<PunctualLight> = (0..300)
        .map(|k| PunctualLight {
            name: format!("p{k}"),
            kind: PunctualKind::Point,
            intensity: Vec3::ONE * 1.05f32.powi(k),
            position: Vec3::X * 0.1 * k as f32,
            direction: Vec3::NEG_Z,
            range: None,
        })
        .collect();
    let scene = Scene {
        lights,
        ..Scene::default()
    };
    let set = LightSet::new(&scene);
    let free = TreeLightSampler::new(&scene, &set);
    let limited = TreeLightSampler::with_max_depth(&scene, &set, 10);
    assert!(
        free.depth() > 10,
        "depth {} without the limit",
        free.depth()
    );
    assert!(limited.depth() <= 10, "depth {}", limited.depth());
    for tree in [&free, &limited] {
        let ctx = LightContext::point(Vec3::new(3.0, 0.5, 0.0));
        let sum: f64 = (0..300).map(|l| tree.pmf(ctx, l) as f64).sum();
        assert!((sum - 1.0).abs() < 1e-5, "Σ pmf = {sum}");
        let draws = 200_000;
        let observed = histogram(tree, ctx, draws, 8);
        let expected: Vec<f64> = (0..300)
            .map(|l| draws as f64 * tree.pmf(ctx, l) as f64)
            .collect();
        if let Err(e) = chi2_test(&observed, &expected).check(SIGNIFICANCE, 2) {
            panic!("depth {}: {e}", tree.depth());
        }
    }
}

/// The successive choices keep exact probabilities below 2⁻⁶⁴: four levels of mass 10⁻⁵ each
/// (a branch of mass 10⁻²⁰, less than one of the 2⁶⁴ index values), then a fair choice, which
/// the coin's bits (appended once the range is small) still make fair.
#[test]
fn choices_keep_their_probabilities_below_the_index_resolution() {
    let p = 1e-5f64;
    // The coins that keep the branch: u = coin · 2²⁴ below 2⁶³·2²⁴·p⁴ ≈ 0.092 · 2²⁴.
    let coin_max = 0.09f64;
    let n = 1u32 << 20;
    let mut hits = 0u64;
    for k in 0..n {
        let coin = (coin_max * (k as f64 + 0.5) / n as f64) as f32;
        let mut c = Choices::new(SelectionU::new(0, coin));
        assert!((0..4).all(|_| c.first(p)), "coin {coin}");
        hits += c.first(0.5) as u64;
    }
    let expected = 0.5 * (2f64.powi(63) * 2f64.powi(24) * p.powi(4)) / (coin_max * 2f64.powi(24));
    let frac = hits as f64 / n as f64;
    assert!(
        (frac - expected.min(1.0)).abs() < 0.01,
        "a fair choice inside a 1e-20 branch: expected {expected:.4}, saw {frac:.4}"
    );
}

/// The tree built on one thread and on two is the same.
#[test]
fn build_is_independent_of_the_threads() {
    let scene = crate::scene::generate::many_lights(20_000, 2);
    let lights = LightSet::new(&scene);
    let build = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| TreeLightSampler::new(&scene, &lights))
    };
    let (a, b) = (build(1), build(2));
    assert_eq!(format!("{:?}", a.nodes), format!("{:?}", b.nodes));
    assert_eq!(a.trail, b.trail);
    assert!(a.depth() <= MAX_DEPTH);
}

/// Bounds of one triangle are exact, and the union of cones holds both.
#[test]
fn cone_union_holds_both_cones() {
    let mut rng = Rng::new(9, 9);
    for _ in 0..10_000 {
        let (wa, wb) = (direction(&mut rng), direction(&mut rng));
        let (ca, cb) = ((rng.next_f32() * 3.0).cos(), (rng.next_f32() * 3.0).cos());
        let (w, c) = cone_union(wa, ca, wb, cb);
        for (axis, cos) in [(wa, ca), (wb, cb)] {
            // The far edge of each input cone, toward away from w, is inside the union.
            let theta = angle_between(w, axis) + cos.clamp(-1.0, 1.0).acos();
            assert!(
                c <= 1.0 && (theta.min(std::f32::consts::PI)).cos() >= c - 1e-4,
                "union ({w}, {c}) misses cone ({axis}, {cos})"
            );
        }
    }
}
