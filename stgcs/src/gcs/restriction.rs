//! A path's convex restriction: every flow fixed to 1, so the program is
//! the exact trajectory optimisation on that sequence of sets. Rounding and
//! repair solve one per candidate path; its cost, recomputed from the
//! control points by the spec's definition, is what a leg reports.

use super::formulation::{build_restriction, curve_cost, program_params};
use super::net::{path_net, Net};
use super::problem::GcsProblem;
use super::settings::GcsSettings;
use super::socp::Outcome;

/// One Bezier curve (order + 1 control points) per visited set.
pub(crate) type Curves = Vec<Vec<[f64; 4]>>;

/// A solved candidate path.
#[derive(Debug, Clone)]
pub(crate) struct Candidate {
    /// Spec cost of `curves`.
    pub cost: f64,
    /// The path in its net's local indices.
    pub path: Vec<usize>,
    /// Its trajectory.
    pub curves: Curves,
}

/// (cost, control points) of a restriction net, or None.
fn restrict(p: &GcsProblem, net: &Net, s: &GcsSettings, iters: &mut u32) -> Option<(f64, Curves)> {
    let params = p.params();
    let built = build_restriction(net, &program_params(p, s.formulation));
    let sol = built.model.solve(s.restriction_tolerances);
    *iters += sol.iterations;
    if sol.outcome != Outcome::Solved {
        return None;
    }
    let d = params.order;
    let curves: Curves = built
        .points
        .iter()
        .map(|c| {
            let pts: Vec<[f64; 4]> = c
                .iter()
                .map(|pt| std::array::from_fn(|j| pt[j].eval(&sol.x)))
                .collect();
            if pts.len() == d + 1 {
                return pts;
            }
            // A degree-1 curve elevated to degree d: evenly spaced points.
            let (a, b) = (
                nalgebra::Vector4::from(pts[0]),
                nalgebra::Vector4::from(pts[1]),
            );
            (0..=d)
                .map(|i| {
                    let x = a.lerp(&b, i as f64 / d as f64);
                    [x[0], x[1], x[2], x[3]]
                })
                .collect()
        })
        .collect();
    let cost = curves.iter().map(|c| curve_cost(&params, c)).sum();
    Some((cost, curves))
}

/// Solves one path's convex restriction: `path` are set indices, starting
/// in a source set and ending in a target set (consecutive sets need not
/// be listed as an edge; their junction is constrained to both), written
/// and solved as `settings` say. Returns the spec cost and the control
/// points, or None if infeasible or not solved to full accuracy.
pub fn solve_restriction(
    p: &GcsProblem,
    path: &[usize],
    settings: &GcsSettings,
) -> Option<(f64, Curves)> {
    p.validate().ok()?;
    restrict(p, &path_net(p, path, None)?, settings, &mut 0)
}

/// The restriction of `path` given in `net`'s local indices.
pub(crate) fn solve_local(
    p: &GcsProblem,
    net: &Net,
    path: Vec<usize>,
    s: &GcsSettings,
    iters: &mut u32,
) -> Option<Candidate> {
    let global: Vec<usize> = path.iter().map(|&v| net.ids[v]).collect();
    let (cost, curves) = restrict(p, &path_net(p, &global, Some(net))?, s, iters)?;
    Some(Candidate { cost, path, curves })
}
