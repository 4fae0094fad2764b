//! A tiny sparse SOCP modelling layer over Clarabel.
//!
//! Constraints are affine expressions `e(x) = t·x + c` that must lie in a
//! cone (zero, non-negative orthant, Lorentz cone). Clarabel wants
//! `s = b − A x ∈ K`, so a row is `A = −t`, `b = c`; rows are emitted in
//! the order of the cones (all zero rows, all non-negative rows, then one
//! block per second-order cone).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Affine expression `Σ coef·x[var] + constant`.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Expr {
    pub terms: Vec<(usize, f64)>,
    pub constant: f64,
}

impl Expr {
    pub fn var(i: usize) -> Expr {
        Expr {
            terms: vec![(i, 1.0)],
            constant: 0.0,
        }
    }
    pub fn constant(c: f64) -> Expr {
        Expr {
            terms: Vec::new(),
            constant: c,
        }
    }
    /// `self += k · other`
    pub fn add(&mut self, other: &Expr, k: f64) {
        if k == 0.0 {
            return;
        }
        self.terms
            .extend(other.terms.iter().map(|&(i, c)| (i, c * k)));
        self.constant += k * other.constant;
    }
    /// `self + k · other`
    pub fn plus(&self, other: &Expr, k: f64) -> Expr {
        let mut e = self.clone();
        e.add(other, k);
        e
    }
    pub fn scaled(&self, k: f64) -> Expr {
        Expr::default().plus(self, k)
    }
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.terms.iter().map(|&(i, c)| c * x[i]).sum::<f64>() + self.constant
    }
}

/// How a Clarabel solve ended, mapped to what the GCS layer needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Outcome {
    /// Full accuracy.
    Solved,
    /// Reduced accuracy (`AlmostSolved`): usable as a guide, not as a
    /// certificate.
    Almost,
    /// `PrimalInfeasible` (or its reduced-accuracy variant).
    Infeasible,
    /// Anything else: numerical error, stalled, iteration/time limit.
    Failed,
}

pub(crate) struct Solution {
    pub outcome: Outcome,
    pub x: Vec<f64>,
    pub cost_primal: f64,
    pub cost_dual: f64,
    pub iterations: u32,
}

/// Problem size, for reports and benches.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ModelSize {
    /// Variables.
    pub variables: usize,
    /// Equality rows.
    pub zero_rows: usize,
    /// Inequality rows.
    pub nonneg_rows: usize,
    /// Second-order cones.
    pub soc_cones: usize,
    /// Rows of all second-order cones.
    pub soc_rows: usize,
    /// Non-zeros of the constraint matrix.
    pub nonzeros: usize,
}

#[derive(Debug, Default)]
pub(crate) struct Model {
    n: usize,
    q: Vec<f64>,
    q0: f64,
    zero: Vec<Expr>,
    nonneg: Vec<Expr>,
    socs: Vec<Vec<Expr>>,
}

/// Solver accuracy of one kind of program (see [`super::GcsSettings`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Clarabel's absolute and relative duality-gap tolerance.
    pub gap: f64,
    /// Clarabel's feasibility tolerance.
    pub feas: f64,
    /// Iterative refinement of each KKT solve (at most 3 steps to 1e-10).
    /// It buys accuracy per step, not a different termination test: the
    /// solver stops on the same residual and gap checks either way.
    pub refine: bool,
}

impl Model {
    pub fn new_var(&mut self) -> usize {
        self.n += 1;
        self.q.push(0.0);
        self.n - 1
    }
    pub fn add_cost(&mut self, e: &Expr, w: f64) {
        for &(i, c) in &e.terms {
            self.q[i] += w * c;
        }
        self.q0 += w * e.constant;
    }
    pub fn eq0(&mut self, e: Expr) {
        if e.terms.is_empty() {
            return; // constant row: the caller has checked it holds
        }
        self.zero.push(e);
    }
    pub fn nonneg(&mut self, e: Expr) {
        if e.terms.is_empty() {
            return;
        }
        self.nonneg.push(e);
    }
    /// `e[0] ≥ ‖e[1..]‖₂`
    pub fn soc(&mut self, e: Vec<Expr>) {
        debug_assert!(e.len() >= 2);
        self.socs.push(e);
    }

    pub fn size(&self) -> ModelSize {
        let nnz = |es: &[Expr]| es.iter().map(|e| e.terms.len()).sum::<usize>();
        ModelSize {
            variables: self.n,
            zero_rows: self.zero.len(),
            nonneg_rows: self.nonneg.len(),
            soc_cones: self.socs.len(),
            soc_rows: self.socs.iter().map(|c| c.len()).sum(),
            nonzeros: nnz(&self.zero)
                + nnz(&self.nonneg)
                + self.socs.iter().map(|c| nnz(c)).sum::<usize>(),
        }
    }

    /// Solves the model; a solve without refinement that ends short of
    /// full accuracy (or fails) is repeated with it, and the iterations of
    /// both are counted.
    pub fn solve(&self, tol: Tolerances) -> Solution {
        let sol = self.solve_once(tol);
        if tol.refine || matches!(sol.outcome, Outcome::Solved | Outcome::Infeasible) {
            return sol;
        }
        let again = self.solve_once(Tolerances {
            refine: true,
            ..tol
        });
        Solution {
            iterations: sol.iterations + again.iterations,
            ..again
        }
    }

    fn solve_once(&self, tol: Tolerances) -> Solution {
        let size = self.size();
        let m = size.zero_rows + size.nonneg_rows + size.soc_rows;
        let mut ri = Vec::with_capacity(size.nonzeros);
        let mut cj = Vec::with_capacity(size.nonzeros);
        let mut vv = Vec::with_capacity(size.nonzeros);
        let mut b = Vec::with_capacity(m);
        let rows = self
            .zero
            .iter()
            .chain(self.nonneg.iter())
            .chain(self.socs.iter().flatten());
        for (r, e) in rows.enumerate() {
            for &(j, c) in &e.terms {
                ri.push(r);
                cj.push(j);
                vv.push(-c);
            }
            b.push(e.constant);
        }
        let a = CscMatrix::new_from_triplets(m, self.n, ri, cj, vv);
        let p = CscMatrix::zeros((self.n, self.n));
        let mut cones = Vec::with_capacity(2 + self.socs.len());
        if size.zero_rows > 0 {
            cones.push(SupportedConeT::ZeroConeT(size.zero_rows));
        }
        if size.nonneg_rows > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(size.nonneg_rows));
        }
        for c in &self.socs {
            cones.push(SupportedConeT::SecondOrderConeT(c.len()));
        }
        let failed = |n| Solution {
            outcome: Outcome::Failed,
            x: vec![0.0; n],
            cost_primal: f64::NAN,
            cost_dual: f64::NAN,
            iterations: 0,
        };
        let settings = match DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(tol.gap)
            .tol_gap_rel(tol.gap)
            .tol_feas(tol.feas)
            .max_threads(1)
            // Refinement to 1e-10 in at most 3 steps: the default 1e-13 / 10
            // steps spent a quarter of the time for identical results.
            .iterative_refinement_enable(tol.refine)
            .iterative_refinement_max_iter(3)
            .iterative_refinement_reltol(1e-10)
            .iterative_refinement_abstol(1e-10)
            .build()
        {
            Ok(s) => s,
            Err(_) => return failed(self.n),
        };
        let mut solver = match DefaultSolver::new(&p, &self.q, &a, &b, &cones, settings) {
            Ok(s) => s,
            Err(_) => return failed(self.n),
        };
        solver.solve();
        let outcome = match solver.solution.status {
            SolverStatus::Solved => Outcome::Solved,
            SolverStatus::AlmostSolved => Outcome::Almost,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Outcome::Infeasible
            }
            _ => Outcome::Failed,
        };
        Solution {
            outcome,
            x: solver.solution.x.clone(),
            cost_primal: solver.info.cost_primal + self.q0,
            cost_dual: solver.info.cost_dual + self.q0,
            iterations: solver.info.iterations,
        }
    }
}
