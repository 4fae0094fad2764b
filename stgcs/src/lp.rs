//! Small linear programs over 4D H-polytopes, solved with Clarabel.
//!
//! Every LP here is `min cᵀx` s.t. `E x = f`, `G x ≤ h`, with Clarabel's
//! rows in cone order (zero cone first, then the nonnegative cone). A solve
//! that ends in `InsufficientProgress`, `NumericalError` or `MaxIterations`
//! counts as "no answer" (the callers then keep whatever is conservative).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

/// Outcome of one LP.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum LpOutcome {
    Optimal {
        x: Vec<f64>,
        value: f64,
    },
    Infeasible,
    /// Unbounded or numerically unresolved.
    Unknown,
}

/// `min cᵀx` s.t. `eq` rows (`a·x = b`) and `le` rows (`a·x ≤ b`); `n` variables.
pub(crate) fn solve_lp(
    n: usize,
    c: &[f64],
    eq: &[(Vec<f64>, f64)],
    le: &[(Vec<f64>, f64)],
) -> LpOutcome {
    let m = eq.len() + le.len();
    let (mut ri, mut ci, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    let mut rhs = Vec::with_capacity(m);
    for (r, (a, b)) in eq.iter().chain(le.iter()).enumerate() {
        for (j, &v) in a.iter().enumerate() {
            if v != 0.0 {
                ri.push(r);
                ci.push(j);
                vv.push(v);
            }
        }
        rhs.push(*b);
    }
    let amat = CscMatrix::new_from_triplets(m, n, ri, ci, vv);
    let p = CscMatrix::<f64>::zeros((n, n));
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    if !eq.is_empty() {
        cones.push(ZeroConeT(eq.len()));
    }
    if !le.is_empty() {
        cones.push(NonnegativeConeT(le.len()));
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .presolve_enable(false)
        .build()
        .expect("static LP settings are valid");
    let mut solver = match DefaultSolver::new(&p, c, &amat, &rhs, &cones, settings) {
        Ok(s) => s,
        Err(_) => return LpOutcome::Unknown,
    };
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => LpOutcome::Optimal {
            x: sol.x.clone(),
            value: sol.obj_val,
        },
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            LpOutcome::Infeasible
        }
        _ => LpOutcome::Unknown,
    }
}
