//! Stiff integrator and damped Newton solver on nalgebra.
//!
//! Integrator: the Rosenbrock W-method ROS34PW2 of Rang & Angermann (2005): 4 stages, order 3
//! for *any* Jacobian approximation A, stiffly accurate and L-stable, with an embedded order-2
//! W-method for the error estimate (filtered by (I - hγA)⁻¹, see `attempt`). Per step: one LU
//! of (1/(hγ)) I - A, three new right-hand sides and f at the new state (the next step's first
//! stage).
//!
//! Why a W-method: the plant is only mildly stiff (eigenvalues down to about -10 /s) and moves
//! 1 s per communication step, so a step covers most communication steps; the former ode23s pair
//! (Shampine & Reichelt) needed the exact Jacobian for its order and spent N of its N + 2
//! right-hand sides per step on a finite-difference Jacobian. A W-method keeps its order with
//! an outdated A, so A is kept across steps and communication steps. The W-property covers
//! the non-stiff components only: in the stiff ones an outdated A leaves an error that neither
//! solution's difference shows (measured on a closed-loop replay: the Tsec_evap_out error grew
//! with the age of A, to 4e-4 K after 100 steps). So after each step the secant residual
//! f(x₁) - f(x₀) - A Δ estimates that error (`StageMatrix::stiff_error`, no extra evaluation), and
//! when it is a fair part of the tolerance the Jacobian columns along which the state moved most
//! are re-evaluated, one right-hand side each; a full Jacobian only at the start, after a zone
//! switch (the caller drops A) and when a step is rejected with an A not evaluated there.
//! The first step of each call (the inputs jump at communication points) starts from the size
//! the previous call's first step proposed, not from the last step's (on the closed-loop
//! replay at tol 1e-7 this cut the rejections from 2074 to 15).
//!
//! Why hand-written rather than a crate:
//! - the plant is a descriptor system with a *state-dependent* matrix Z(x); diffsol (0.19, the
//!   maintained Rust stiff-solver crate) takes a mass matrix M(t) linear in the state derivative
//!   but not depending on the state, so it would get the explicit form dx/dt = Z^-1 f anyway;
//! - the FMU restarts the integrator at every communication point and Get/SetFMUstate must be
//!   bit-exact, so everything carried between calls (step sizes, A) is the small serialisable
//!   `Memory`, part of the plant's state; a crate's solver history (BDF order, Nordsieck arrays,
//!   its own Jacobian reuse) would be opaque;
//! - a few states and 1 s communication steps: a one-step method with a dense LU is as fast as
//!   it gets and compiles in seconds.
//!
//! Coefficients: as published by Rang & Angermann (BIT 45, 2005) to 17 digits, the same in
//! PETSc (TSROSWRA34PW2) and MATLODE (Coefficients_ROS34PW2). Checked by tests: the W-order
//! conditions up to order 3 (Hairer & Wanner IV.7, Table 7.1), observed order 3 on van der Pol
//! with the exact, a frozen, a distorted and a zero Jacobian, and the estimate's order.
//!
//! Newton: scaled, damped by backtracking on the residual norm, Jacobian by forward differences,
//! for the steady state (an N x N system with the charge condition).

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Counters for benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    pub rhs: u64,
    pub steps: u64,
    pub rejected: u64,
    /// Full finite-difference Jacobians (N right-hand sides each, included in `rhs`).
    pub jacobians: u64,
    /// Single Jacobian columns re-evaluated (one right-hand side each, included in `rhs`).
    pub columns: u64,
    /// Accepted tries taken back and shortened to land on a switching surface (their work is
    /// in `rhs`).
    pub located: u64,
}

/// Settings of the error control.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance<const N: usize> {
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: SVector<f64, N>,
    pub h_min: f64,
}

/// Why an integration stopped early.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure<E> {
    /// Time reached, relative to the start of the call, and the state there.
    pub t_reached: f64,
    pub error: Option<E>,
    pub message: String,
}

/// Column c of the Jacobian at x (f0 = f(x)) by a forward difference.
fn jacobian_column<const N: usize, E>(
    f: &mut impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    x: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    scale: &SVector<f64, N>,
    c: usize,
) -> Result<SVector<f64, N>, E> {
    let mut xp = *x;
    xp[c] = x[c] + 1.0e-7 * x[c].abs().max(scale[c]);
    // Exact representable increment.
    let d = xp[c] - x[c];
    Ok((f(&xp)? - f0) / d)
}

fn jacobian<const N: usize, E>(
    f: &mut impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    x: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    scale: &SVector<f64, N>,
    stats: &mut Stats,
) -> Result<SMatrix<f64, N, N>, E> {
    let mut j = SMatrix::<f64, N, N>::zeros();
    for c in 0..N {
        let col = jacobian_column(f, x, f0, scale, c);
        stats.rhs += 1;
        j.set_column(c, &col?);
    }
    Ok(j)
}

/// What the integrator carries from one call to the next, part of the caller's saved state:
/// the step-size guess and the approximate Jacobian. A restored copy continues
/// bit-identically only if all of it is restored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "MemoryRepr", try_from = "MemoryRepr")]
pub struct Memory<const N: usize> {
    /// Step-size guess for the next step (the last accepted step's proposal).
    pub h: f64,
    /// Step-size guess for the first step of the next call (after an input change).
    pub h_first: f64,
    /// The Jacobian approximation the W-method uses; None: evaluate one at the next step.
    pub jac: Option<SMatrix<f64, N, N>>,
    /// A refresh of `jac` due at the start of the next step: the last step's size h, its
    /// increment Δ and the secant residual f(x₁) - f(x₀) - A Δ.
    pub pending: Option<Pending<N>>,
}

/// See `Memory::pending`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pending<const N: usize> {
    pub h: f64,
    pub dx: SVector<f64, N>,
    pub residual: SVector<f64, N>,
}

impl<const N: usize> Memory<N> {
    /// No Jacobian yet, step-size guess `h`.
    pub fn new(h: f64) -> Self {
        Self {
            h,
            h_first: h,
            jac: None,
            pending: None,
        }
    }

    /// Forgets the Jacobian (the equations changed, e.g. a zone switch).
    pub fn forget_jacobian(&mut self) {
        self.jac = None;
        self.pending = None;
    }
}

/// The serialised layout of `Memory`: the Jacobian column-major, the pending refresh as
/// (h, Δ, residual).
#[derive(Serialize, Deserialize)]
struct MemoryRepr {
    h: f64,
    h_first: f64,
    jac: Option<Vec<f64>>,
    pending: Option<(f64, Vec<f64>, Vec<f64>)>,
}

impl<const N: usize> From<Memory<N>> for MemoryRepr {
    fn from(m: Memory<N>) -> Self {
        Self {
            h: m.h,
            h_first: m.h_first,
            jac: m.jac.map(|j| j.as_slice().to_vec()),
            pending: m.pending.map(|p| {
                (
                    p.h,
                    p.dx.as_slice().to_vec(),
                    p.residual.as_slice().to_vec(),
                )
            }),
        }
    }
}

impl<const N: usize> TryFrom<MemoryRepr> for Memory<N> {
    type Error = String;
    fn try_from(r: MemoryRepr) -> Result<Self, String> {
        let jac = match r.jac {
            None => None,
            Some(v) if v.len() == N * N => Some(SMatrix::<f64, N, N>::from_column_slice(&v)),
            Some(v) => {
                return Err(format!(
                    "solver memory: Jacobian with {} entries, expected {}",
                    v.len(),
                    N * N
                ));
            }
        };
        let pending = match r.pending {
            None => None,
            Some((h, dx, residual)) if dx.len() == N && residual.len() == N => Some(Pending {
                h,
                dx: SVector::<f64, N>::from_column_slice(&dx),
                residual: SVector::<f64, N>::from_column_slice(&residual),
            }),
            Some(_) => return Err("solver memory: pending refresh of the wrong size".into()),
        };
        Ok(Self {
            h: r.h,
            h_first: r.h_first,
            jac,
            pending,
        })
    }
}

/// Number of stages of ROS34PW2.
const S: usize = 4;

/// A Rosenbrock (W-)method in the transformed form of Hairer & Wanner (IV.7.25): with
/// u_i = Σ_j γ_ij k_j, each stage solves
///   (1/(hγ) I - A) u_i = f(x + Σ_{j<i} a_ij u_j) + Σ_{j<i} (c_ij / h) u_j,
/// x_new = x + Σ m_i u_i, error estimate Σ e_i u_i, where A approximates the Jacobian,
/// (a_ij) = (α_ij) Γ⁻¹, C = diag(1/γ) - Γ⁻¹, m = b Γ⁻¹ and e = (b - b̂) Γ⁻¹.
/// This form needs no matrix-vector products with A.
struct Tableau {
    gamma: f64,
    a: [[f64; S]; S],
    c: [[f64; S]; S],
    m: [f64; S],
    e: [f64; S],
}

impl Tableau {
    /// ROS34PW2 of Rang & Angermann (BIT 45, 2005, "New Rosenbrock W-methods of order 3 for
    /// partial differential algebraic equations of index 1"): order 3 for any A (W-method),
    /// stiffly accurate, L-stable; embedded W-method of order 2 (its R(∞) ≈ 0.48).
    /// Coefficients as published (17 significant digits, kept verbatim to compare with the
    /// sources), identical in PETSc's TSROSWRA34PW2 and MATLODE's Coefficients_ROS34PW2; the
    /// order conditions and the observed orders are checked by the tests below.
    #[allow(clippy::excessive_precision)]
    fn ros34pw2() -> Self {
        let g = 4.358_665_215_084_590_0e-1;
        let alpha = [
            [0.0, 0.0, 0.0, 0.0],
            [8.717_330_430_169_180_1e-1, 0.0, 0.0, 0.0],
            [
                8.445_706_001_536_942_3e-1,
                -1.129_906_423_648_418_5e-1,
                0.0,
                0.0,
            ],
            [0.0, 0.0, 1.0, 0.0],
        ];
        let gam = [
            [g, 0.0, 0.0, 0.0],
            [-8.717_330_430_169_180_1e-1, g, 0.0, 0.0],
            [
                -9.033_805_701_304_408_2e-1,
                5.418_067_238_809_532_6e-2,
                g,
                0.0,
            ],
            [
                2.421_238_070_609_534_6e-1,
                -1.223_250_583_904_514_7,
                5.452_602_553_351_021_4e-1,
                g,
            ],
        ];
        let b = [
            2.421_238_070_609_534_6e-1,
            -1.223_250_583_904_514_7,
            1.545_260_255_335_102_0,
            4.358_665_215_084_590_0e-1,
        ];
        let b_hat = [
            3.781_090_314_581_936_9e-1,
            -9.604_229_221_242_317_8e-2,
            5.0e-1,
            2.179_332_607_542_295_0e-1,
        ];
        Self::transformed(g, &alpha, &gam, &b, &b_hat)
    }

    fn transformed(
        g: f64,
        alpha: &[[f64; S]; S],
        gam: &[[f64; S]; S],
        b: &[f64; S],
        b_hat: &[f64; S],
    ) -> Self {
        // Γ⁻¹ by forward substitution (Γ lower triangular).
        let mut inv = [[0.0; S]; S];
        for j in 0..S {
            inv[j][j] = 1.0 / gam[j][j];
            for i in j + 1..S {
                let s: f64 = (j..i).map(|k| gam[i][k] * inv[k][j]).sum();
                inv[i][j] = -s / gam[i][i];
            }
        }
        let mut a = [[0.0; S]; S];
        let mut c = [[0.0; S]; S];
        for i in 0..S {
            for j in 0..i {
                a[i][j] = (j..i).map(|k| alpha[i][k] * inv[k][j]).sum();
                c[i][j] = -inv[i][j];
            }
        }
        let mut m = [0.0; S];
        let mut e = [0.0; S];
        for j in 0..S {
            m[j] = (j..S).map(|i| b[i] * inv[i][j]).sum();
            e[j] = (j..S).map(|i| (b[i] - b_hat[i]) * inv[i][j]).sum();
        }
        Self {
            gamma: g,
            a,
            c,
            m,
            e,
        }
    }
}

/// The matrix (1/(hγ)) I - A of the stage equations, factorised.
struct StageMatrix<const N: usize>
where
    nalgebra::Const<N>: nalgebra::DimMin<nalgebra::Const<N>, Output = nalgebra::Const<N>>,
{
    lu: nalgebra::LU<f64, nalgebra::Const<N>, nalgebra::Const<N>>,
    /// 1/(hγ).
    hg: f64,
}

impl<const N: usize> StageMatrix<N>
where
    nalgebra::Const<N>: nalgebra::DimMin<nalgebra::Const<N>, Output = nalgebra::Const<N>>,
{
    fn new(h: f64, gamma: f64, jac: &SMatrix<f64, N, N>) -> Self {
        let hg = 1.0 / (h * gamma);
        Self {
            lu: (SMatrix::<f64, N, N>::identity() * hg - jac).lu(),
            hg,
        }
    }

    /// ((1/(hγ)) I - A)⁻¹ r, NaN when singular (the step is then rejected).
    fn solve(&self, r: &SVector<f64, N>) -> SVector<f64, N> {
        self.lu
            .solve(r)
            .unwrap_or(SVector::<f64, N>::repeat(f64::NAN))
    }

    /// The error the Jacobian approximation A makes in the stiff components, from the
    /// residual r = (J - A) Δ along a step Δ: STIFF_ERROR_FACTOR · W⁻¹ A W⁻¹ r with
    /// W = (1/(hγ)) I - A. On y' = λy with A = μ and |hμ| ≫ 1 the method leaves an error of
    /// about 2 |λ/μ - 1| |Δ| (1.4-2.2 times over 1 % to 30 % mismatch, computed from its
    /// stability function), and W⁻¹ A W⁻¹ r → r/μ = (λ/μ - 1) Δ; for a non-stiff mode the
    /// factor (hγ)² μ/(1 - hγμ)² vanishes, as the W-method's order conditions and error estimate
    /// hold there for any A. A stiff mode that A misses altogether (μ ≈ 0) shows as rejected
    /// steps instead, which refresh the Jacobian.
    fn stiff_error(&self, jac: &SMatrix<f64, N, N>, r: &SVector<f64, N>) -> SVector<f64, N> {
        self.solve(&(jac * self.solve(r))) * STIFF_ERROR_FACTOR
    }
}

/// One step of size h from x (f0 = f(x)): the new state and the error estimate (f at the new
/// state is left to the caller).
fn attempt<const N: usize, E>(
    tab: &Tableau,
    f: &mut impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    x: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    h: f64,
    w: &StageMatrix<N>,
    stats: &mut Stats,
) -> Result<(SVector<f64, N>, SVector<f64, N>), E>
where
    nalgebra::Const<N>: nalgebra::DimMin<nalgebra::Const<N>, Output = nalgebra::Const<N>>,
{
    let mut u = [SVector::<f64, N>::zeros(); S];
    u[0] = w.solve(f0);
    for i in 1..S {
        let mut xi = *x;
        for (j, uj) in u.iter().enumerate().take(i) {
            if tab.a[i][j] != 0.0 {
                xi += uj * tab.a[i][j];
            }
        }
        let fi = f(&xi);
        stats.rhs += 1;
        let mut r = fi?;
        for (j, uj) in u.iter().enumerate().take(i) {
            r += uj * (tab.c[i][j] / h);
        }
        u[i] = w.solve(&r);
    }
    let mut xn = *x;
    let mut err = SVector::<f64, N>::zeros();
    for (i, ui) in u.iter().enumerate() {
        xn += ui * tab.m[i];
        err += ui * tab.e[i];
    }
    // Filtered estimate (I - hγA)⁻¹ err (Shampine; Hairer & Wanner IV.8 for RADAU5): the
    // embedded method has R(∞) ≈ 0.48, so the raw estimate charges the stiff components with
    // about half their decay, which the L-stable main method (R(∞) = 0) does not make; the
    // filter damps them and leaves the non-stiff components' h³ term unchanged.
    let err = w.solve(&err) * w.hg;
    Ok((xn, err))
}

/// Weighted max norm of the error control.
fn error_norm<const N: usize>(
    tol: &Tolerance<N>,
    x: &SVector<f64, N>,
    xn: &SVector<f64, N>,
    err: &SVector<f64, N>,
) -> f64 {
    let mut norm: f64 = 0.0;
    for i in 0..N {
        let w = tol.atol[i] + tol.rtol * x[i].abs().max(xn[i].abs());
        let r = (err[i] / w).abs();
        // NaN propagates (a NaN error rejects the step).
        if r.is_nan() || r > norm {
            norm = r;
        }
    }
    norm
}

/// Safety factor of the step-size controller.
const SAFETY: f64 = 0.9;
/// See `StageMatrix::stiff_error`.
const STIFF_ERROR_FACTOR: f64 = 2.0;
/// The Jacobian approximation is refreshed (column by column) when its estimated error in the
/// stiff components over the last step exceeds this fraction of the tolerance...
const JAC_REFRESH: f64 = 0.3;
/// ... until the part of that error the remaining columns explain is below this fraction.
const JAC_TARGET: f64 = 0.09;
/// Tries to land one step on a switching surface before the overshoot is accepted (regula
/// falsi on a smooth g converges in two or three).
const EVENT_TRIES: u32 = 8;

/// Integrates dx/dt = f(x) over [0, span] with error control by the W-method ROS34PW2,
/// stopping early after the first accepted step where the switching function `event` is >= 0
/// (a zone switch is due; NaN counts as not due). Returns the time reached. `event` is scaled
/// by the caller so that 1 is the overshoot it accepts: a step that starts with event < 0 and
/// ends beyond 1 is taken back and shortened by regula falsi until it ends in [0, 1]
/// (`EVENT_TRIES` tries at most, after which the overshoot is kept), so that the switch is
/// made at the surface and not wherever the step ended. `mem` carries the step-size guesses and the Jacobian
/// approximation from call to call, so a restored copy of `mem` and x continues exactly as an
/// uninterrupted run; `scale` sets the finite-difference increments of the Jacobian.
///
/// Jacobian policy (any approximation A keeps the order, its quality only changes the error in
/// the stiff components, which the estimate does not see): a full finite-difference J when
/// `mem` has none; after each accepted step the secant residual r = f(x₁) - f(x₀) - A Δ (no
/// extra evaluation) measures A's error along the step, and when `StageMatrix::stiff_error(r)`
/// exceeds `JAC_REFRESH` of the tolerance the columns along which the state moved most are
/// re-evaluated at the start of the next step (in the next call if it was the last, so with
/// the new inputs) until the rest explains less than `JAC_TARGET`; after a rejected try, every
/// column not yet evaluated at that point.
#[allow(clippy::too_many_arguments)]
pub fn ros34pw2<const N: usize, E: Clone>(
    mut f: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    mut event: impl FnMut(&SVector<f64, N>) -> f64,
    x: &mut SVector<f64, N>,
    span: f64,
    mem: &mut Memory<N>,
    tol: &Tolerance<N>,
    scale: &SVector<f64, N>,
    stats: &mut Stats,
) -> Result<f64, Failure<E>>
where
    nalgebra::Const<N>: nalgebra::DimMin<nalgebra::Const<N>, Output = nalgebra::Const<N>>,
{
    let tab = Tableau::ros34pw2();
    let fail = |t: f64, error: Option<E>, message: String| Failure {
        t_reached: t,
        error,
        message,
    };
    let in_jacobian = |t: f64| move |e: E| fail(t, Some(e), "in the Jacobian".into());
    let mut t = 0.0;
    let mut f0 = f(x).map_err(|e| fail(0.0, Some(e), "at the step's initial state".into()))?;
    stats.rhs += 1;
    if span < tol.h_min {
        // A sliver below the smallest step (a master's rounding remainder): one explicit Euler
        // step, whose error h² |x''| / 2 is far below any tolerance there, where the W-method's
        // (1/(hγ)) I - A overflows as h nears the smallest double (5e-324).
        let xn = *x + f0 * span;
        if !xn.iter().all(|v| v.is_finite()) {
            return Err(fail(0.0, None, "non-finite state".into()));
        }
        *x = xn;
        stats.steps += 1;
        return Ok(span);
    }
    // The inputs changed at the start of the call: the first step starts from the size the
    // previous call's first step proposed.
    let mut hh = mem.h.min(mem.h_first).max(tol.h_min);
    let mut first = true;
    // Which Jacobian columns were evaluated at the current point.
    let mut fresh = [false; N];
    let mut last_error: Option<E> = None;
    // The switching function at x, and while a crossing is being located the try that
    // overshot it: (its size from x, g at its end).
    let mut g0 = event(x);
    let mut overshoot: Option<(f64, f64)> = None;
    let mut event_tries = 0;
    while t < span {
        if mem.jac.is_none() {
            let j = jacobian(&mut f, x, &f0, scale, stats).map_err(in_jacobian(t))?;
            stats.jacobians += 1;
            mem.jac = Some(j);
            fresh = [true; N];
        }
        let jac = mem.jac.as_mut().expect("evaluated above");
        if let Some(Pending {
            h,
            dx,
            mut residual,
        }) = mem.pending.take()
        {
            // Evaluated here rather than at the end of the last step: with the current inputs,
            // and f's last evaluation in a call stays the one at the state it returns.
            let w = StageMatrix::new(h, tab.gamma, jac);
            let before = *jac;
            let small = |r: &SVector<f64, N>| {
                error_norm(tol, x, x, &w.stiff_error(&before, r)) <= JAC_TARGET
            };
            let check = Some((
                &dx,
                &mut residual,
                &small as &dyn Fn(&SVector<f64, N>) -> bool,
            ));
            refresh_columns(&mut f, x, &f0, scale, jac, &mut fresh, check, stats)
                .map_err(in_jacobian(t))?;
        }
        let remaining = span - t;
        // Stretch slightly to land exactly on the end instead of leaving a sliver.
        // (Not while locating a crossing, which would stretch back to the overshoot.)
        let stretch = overshoot.is_none() && hh * 1.1 >= remaining;
        let (hs, last) = if hh >= remaining * (1.0 - 1e-12) || stretch {
            (remaining, true)
        } else {
            (hh, false)
        };
        let w = StageMatrix::new(hs, tab.gamma, jac);
        // The new state, its error norm and f there; Err(norm) for a rejected try (NaN when f
        // failed).
        let trial = match attempt(&tab, &mut f, x, &f0, hs, &w, stats) {
            Ok((xn, err)) => {
                let norm = error_norm(tol, x, &xn, &err);
                if norm <= 1.0 && xn.iter().all(|v| v.is_finite()) {
                    let fx = f(&xn);
                    stats.rhs += 1;
                    match fx {
                        Ok(fx) if fx.iter().all(|v| v.is_finite()) => Ok((xn, norm, fx)),
                        Ok(_) => Err(f64::NAN),
                        Err(e) => {
                            last_error = Some(e);
                            Err(f64::NAN)
                        }
                    }
                } else {
                    Err(norm)
                }
            }
            Err(e) => {
                last_error = Some(e);
                Err(f64::NAN)
            }
        };
        let (xn, norm, fx) = match trial {
            Ok(accepted) => {
                // A failure blames only an error met since the last accepted step.
                last_error = None;
                accepted
            }
            Err(norm) => {
                stats.rejected += 1;
                hh = hs
                    * if norm.is_finite() {
                        (SAFETY * norm.powf(-1.0 / 3.0)).clamp(0.1, 0.5)
                    } else {
                        0.25
                    };
                if hh < tol.h_min {
                    mem.h = hh;
                    return Err(fail(
                        t,
                        last_error,
                        format!("step size fell below {:e} s", tol.h_min),
                    ));
                }
                // The Jacobian may be the cause (a stiff mode it misses makes the method
                // explicit there): evaluate the columns not yet evaluated here.
                refresh_columns(&mut f, x, &f0, scale, jac, &mut fresh, None, stats)
                    .map_err(in_jacobian(t))?;
                continue;
            }
        };
        let g1 = event(&xn);
        if g0 < 0.0 && g1 > 1.0 && event_tries < EVENT_TRIES {
            // Crossed the surface by more than the accepted overshoot: the same step again,
            // shortened to where g, linear in the step, is 0.5.
            let h = hs * (0.5 - g0) / (g1 - g0);
            if h >= tol.h_min && h < hs {
                event_tries += 1;
                stats.located += 1;
                overshoot = Some((hs, g1));
                hh = h;
                continue;
            }
        }
        let dx = xn - *x;
        let residual = fx - f0 - *jac * dx;
        // NaN or infinite counts as large.
        let eta = error_norm(tol, x, &xn, &w.stiff_error(jac, &residual));
        if eta.is_nan() || eta > JAC_REFRESH {
            mem.pending = Some(Pending {
                h: hs,
                dx,
                residual,
            });
        }
        *x = xn;
        f0 = fx;
        t = if last { span } else { t + hs };
        stats.steps += 1;
        fresh = [false; N];
        let fac = if norm > 0.0 {
            (SAFETY * norm.powf(-1.0 / 3.0)).clamp(0.2, 5.0)
        } else {
            5.0
        };
        // A step clipped to the end of the span keeps the earlier proposal when its
        // error allowed at least its own size.
        let proposal = hs * fac;
        hh = if last && hs < hh && fac >= 1.0 {
            proposal.max(hh)
        } else {
            proposal
        };
        if let Some((h_over, g_over)) = overshoot {
            let rest = h_over - hs;
            // (These aims count as tries too: a path that grazes the surface and turns back
            // would otherwise aim at a far end that never comes, at h_min.)
            if g1 < 0.0 && event_tries < EVENT_TRIES && rest > tol.h_min {
                // Short of the surface: the bracket's far end is still ahead, so the next
                // step aims at it by regula falsi.
                event_tries += 1;
                let h = rest * (0.5 - g1) / (g_over - g1);
                overshoot = Some((rest, g_over));
                hh = h.max(tol.h_min).min(hh);
            } else {
                overshoot = None;
            }
        }
        g0 = g1;
        if first {
            mem.h_first = hh;
            first = false;
        }
        if g1 >= 0.0 {
            mem.h = hh;
            return Ok(t);
        }
    }
    mem.h = hh;
    Ok(span)
}

/// The directional information of a Jacobian refresh: the step d, the residual
/// r = f(x + d) - f(x) - A d (updated as columns are refreshed), and whether r is small enough.
type Check<'a, const N: usize> = (
    &'a SVector<f64, N>,
    &'a mut SVector<f64, N>,
    &'a dyn Fn(&SVector<f64, N>) -> bool,
);

/// Re-evaluates the columns of `jac` at x (f0 = f(x)) not yet evaluated there: all of them
/// without a check; with one, in order of the relative motion |d_c| / max(|x_c|, scale_c)
/// (largest first, ties in column order), taking each column's share (J_c - A_c) d_c off the
/// residual, until the check holds or the motion along the rest is zero.
#[allow(clippy::too_many_arguments)]
fn refresh_columns<const N: usize, E>(
    f: &mut impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    x: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    scale: &SVector<f64, N>,
    jac: &mut SMatrix<f64, N, N>,
    fresh: &mut [bool; N],
    check: Option<Check<'_, N>>,
    stats: &mut Stats,
) -> Result<(), E> {
    let mut order: Vec<usize> = (0..N).filter(|&c| !fresh[c]).collect();
    let full = check.is_none() && order.len() == N;
    let mut check = check;
    if let Some((d, _, _)) = &check {
        let motion = |c: usize| d[c].abs() / x[c].abs().max(scale[c]);
        order.sort_by(|&a, &b| motion(b).total_cmp(&motion(a)));
    }
    for c in order {
        if let Some((d, _, _)) = &check
            && d[c] == 0.0
        {
            break;
        }
        let col = jacobian_column(f, x, f0, scale, c);
        stats.rhs += 1;
        let col = col?;
        // A non-finite column (f crossing a boundary under the nudge) would poison every
        // later try: keep the old column, not fresh.
        if !col.iter().all(|v| v.is_finite()) {
            continue;
        }
        if !full {
            stats.columns += 1;
        }
        let done = match &mut check {
            Some((d, r, small)) => {
                **r -= (col - jac.column(c)) * d[c];
                small(r)
            }
            None => false,
        };
        jac.set_column(c, &col);
        fresh[c] = true;
        if done {
            break;
        }
    }
    if full {
        stats.jacobians += 1;
    }
    Ok(())
}

/// Damped Newton on r(x) = 0 with unknowns scaled by `scale`. Returns the solution and the
/// number of iterations.
pub fn newton<const N: usize, E>(
    mut r: impl FnMut(&SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    x0: SVector<f64, N>,
    scale: &SVector<f64, N>,
    tol: f64,
    max_iter: usize,
) -> Result<(SVector<f64, N>, usize), String>
where
    E: Clone + std::fmt::Display,
    nalgebra::Const<N>: nalgebra::DimMin<nalgebra::Const<N>, Output = nalgebra::Const<N>>,
{
    let mut x = x0;
    let mut stats = Stats::default();
    let mut fx = r(&x).map_err(|e| format!("residual at the initial guess: {e}"))?;
    for it in 0..max_iter {
        let norm = fx.norm();
        if norm < tol {
            return Ok((x, it));
        }
        let j = jacobian(&mut r, &x, &fx, scale, &mut stats)
            .map_err(|e| format!("Newton Jacobian, iteration {it}: {e}"))?;
        let dx = j
            .lu()
            .solve(&(-fx))
            .ok_or_else(|| format!("singular Newton matrix at iteration {it}"))?;
        // Limit each unknown's move to half its scale (zone lengths, pressures stay physical).
        let mut lim: f64 = 1.0;
        for i in 0..N {
            let m = (dx[i] / scale[i]).abs();
            if m > 0.5 {
                lim = lim.min(0.5 / m);
            }
        }
        let mut lambda = lim;
        let mut accepted = false;
        for _ in 0..30 {
            let xt = x + dx * lambda;
            if let Ok(ft) = r(&xt)
                && ft.norm() < (1.0 - 1e-4 * lambda) * norm
            {
                x = xt;
                fx = ft;
                accepted = true;
                break;
            }
            lambda *= 0.5;
        }
        if !accepted {
            return Err(format!(
                "Newton stalled at iteration {it}, residual norm {norm:e}"
            ));
        }
    }
    let norm = fx.norm();
    if norm < tol {
        Ok((x, max_iter))
    } else {
        Err(format!(
            "Newton did not converge in {max_iter} iterations, residual norm {norm:e}"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type V = SVector<f64, 2>;
    type M = SMatrix<f64, 2, 2>;

    const MU: f64 = 1.0;

    fn sci(v: &[f64]) -> String {
        let s: Vec<String> = v.iter().map(|x| format!("{x:.2e}")).collect();
        s.join(", ")
    }

    /// Van der Pol, μ = 1 (non-stiff, nonlinear).
    fn vdp(x: &V) -> Result<V, ()> {
        Ok(V::new(x[1], MU * (1.0 - x[0] * x[0]) * x[1] - x[0]))
    }

    fn vdp_jacobian(x: &V) -> M {
        M::new(
            0.0,
            1.0,
            -2.0 * MU * x[0] * x[1] - 1.0,
            MU * (1.0 - x[0] * x[0]),
        )
    }

    /// n fixed steps of ROS34PW2 over [0, t_end] with A = approx(x) at each step; the end state
    /// and the largest error estimate met.
    fn fixed_steps(x0: V, t_end: f64, n: usize, approx: &dyn Fn(&V) -> M) -> (V, f64) {
        let tab = Tableau::ros34pw2();
        let h = t_end / n as f64;
        let mut x = x0;
        let mut est: f64 = 0.0;
        let mut st = Stats::default();
        let mut f = vdp;
        for _ in 0..n {
            let w = StageMatrix::new(h, tab.gamma, &approx(&x));
            let f0 = vdp(&x).unwrap();
            let (xn, err) = attempt(&tab, &mut f, &x, &f0, h, &w, &mut st).unwrap();
            est = est.max(err.amax());
            x = xn;
        }
        (x, est)
    }

    /// The Jacobian approximations of the W-property tests: exact, frozen at the initial state,
    /// none at all (the method is then an explicit Runge-Kutta method), and a distorted one.
    type Approximation = Box<dyn Fn(&V) -> M>;

    fn approximations() -> Vec<(&'static str, Approximation)> {
        let x0 = V::new(2.0, 0.0);
        vec![
            ("exact", Box::new(vdp_jacobian)),
            ("frozen at x(0)", Box::new(move |_: &V| vdp_jacobian(&x0))),
            ("zero", Box::new(|_: &V| M::zeros())),
            (
                "1.5 J + E",
                Box::new(|x: &V| vdp_jacobian(x) * 1.5 + M::new(0.3, -0.2, 0.1, 0.4)),
            ),
        ]
    }

    #[test]
    #[allow(clippy::excessive_precision, clippy::needless_range_loop)]
    fn tableau_meets_the_w_order_conditions_up_to_order_three() {
        // Hairer & Wanner IV.7, Table 7.1 (W-methods, any A), with β_ij = α_ij + γ_ij,
        // α_i = Σ_j α_ij, β'_i = Σ_{j<i} β_ij, in the published (α, Γ, b) form.
        let g = 4.358_665_215_084_590_0e-1;
        let t = Tableau::ros34pw2();
        // Rebuild α, Γ, b from the transformed form: Γ⁻¹ = diag(1/γ) - C, α = a Γ, b = m Γ.
        let mut ginv = [[0.0; S]; S];
        for i in 0..S {
            for j in 0..S {
                ginv[i][j] = if i == j { 1.0 / g } else { -t.c[i][j] };
            }
        }
        // Γ = (Γ⁻¹)⁻¹ by forward substitution.
        let mut gam = [[0.0; S]; S];
        for j in 0..S {
            gam[j][j] = g;
            for i in j + 1..S {
                let s: f64 = (j..i).map(|k| ginv[i][k] * gam[k][j]).sum();
                gam[i][j] = -s * g;
            }
        }
        let mut alpha = [[0.0; S]; S];
        let mut b = [0.0; S];
        for i in 0..S {
            for j in 0..S {
                alpha[i][j] = (0..S).map(|k| t.a[i][k] * gam[k][j]).sum();
            }
            b[i] = (0..S).map(|k| t.m[k] * gam[k][i]).sum();
        }
        let ai: Vec<f64> = (0..S).map(|i| alpha[i].iter().sum()).collect();
        let bi: Vec<f64> = (0..S)
            .map(|i| (0..i).map(|j| alpha[i][j] + gam[i][j]).sum())
            .collect();
        let sum = |v: &dyn Fn(usize) -> f64| (0..S).map(v).sum::<f64>();
        let ab = |i: usize, v: &dyn Fn(usize) -> f64| {
            (0..i)
                .map(|j| (alpha[i][j] + gam[i][j]) * v(j))
                .sum::<f64>()
        };
        let aa =
            |i: usize, v: &dyn Fn(usize) -> f64| (0..i).map(|j| alpha[i][j] * v(j)).sum::<f64>();
        let conditions = [
            ("Σ b = 1", sum(&|i| b[i]) - 1.0),
            ("Σ b α = 1/2", sum(&|i| b[i] * ai[i]) - 0.5),
            ("Σ b β' = 1/2 - γ", sum(&|i| b[i] * bi[i]) - (0.5 - g)),
            ("Σ b α² = 1/3", sum(&|i| b[i] * ai[i] * ai[i]) - 1.0 / 3.0),
            (
                "Σ b α_ij α_j = 1/6",
                sum(&|i| b[i] * aa(i, &|j| ai[j])) - 1.0 / 6.0,
            ),
            (
                "Σ b α_ij β'_j = 1/6 - γ/2",
                sum(&|i| b[i] * aa(i, &|j| bi[j])) - (1.0 / 6.0 - g / 2.0),
            ),
            (
                "Σ b β_ij α_j = 1/6 - γ/2",
                sum(&|i| b[i] * ab(i, &|j| ai[j])) - (1.0 / 6.0 - g / 2.0),
            ),
            (
                "Σ b β_ij β'_j = 1/6 - γ + γ²",
                sum(&|i| b[i] * ab(i, &|j| bi[j])) - (1.0 / 6.0 - g + g * g),
            ),
        ];
        for (name, residual) in conditions {
            assert!(residual.abs() < 1e-14, "{name}: residual {residual:e}");
        }
        // Stiffly accurate: the last row of α + Γ is b.
        for j in 0..S {
            assert!((alpha[S - 1][j] + gam[S - 1][j] - b[j]).abs() < 1e-14);
        }
    }

    #[test]
    fn order_three_with_exact_and_with_approximate_jacobians() {
        // Global error at t = 2 of van der Pol from (2, 0): halving h divides it by about 8 for
        // every A (the W-property); a classical Rosenbrock method drops to order 1 or 2 with an
        // approximate or zero Jacobian.
        let x0 = V::new(2.0, 0.0);
        let (reference, _) = fixed_steps(x0, 2.0, 4096, &vdp_jacobian);
        for (name, approx) in approximations() {
            let e: Vec<f64> = [20, 40, 80, 160]
                .iter()
                .map(|&n| (fixed_steps(x0, 2.0, n, approx.as_ref()).0 - reference).amax())
                .collect();
            let orders: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
            println!("{name}: errors {}, observed orders {orders:.2?}", sci(&e));
            for p in &orders[1..] {
                assert!((2.7..3.5).contains(p), "{name}: order {p} ({})", sci(&e));
            }
        }
    }

    #[test]
    fn embedded_estimate_is_of_order_two_with_any_jacobian() {
        // One step from (2, 0): the error estimate (the difference to the embedded order-2
        // solution) scales as h³.
        let x0 = V::new(2.0, 0.0);
        for (name, approx) in approximations() {
            let est: Vec<f64> = [0.1, 0.05, 0.025, 0.0125]
                .iter()
                .map(|&h| fixed_steps(x0, h, 1, approx.as_ref()).1)
                .collect();
            let orders: Vec<f64> = est.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
            println!(
                "{name}: estimates {}, observed orders {orders:.2?}",
                sci(&est)
            );
            for p in &orders[1..] {
                assert!((2.8..3.3).contains(p), "{name}: order {p}");
            }
        }
    }

    #[test]
    fn a_step_size_collapse_blames_no_error_met_before_the_last_accepted_step() {
        // x' = 1/(2 - x) from 0 reaches x = 2 at t = 2, where the step size collapses under the
        // error control alone; one early, transient error of f must not be blamed for it.
        type W = SVector<f64, 1>;
        let mut calls = 0;
        let f = |x: &W| -> Result<W, &'static str> {
            calls += 1;
            if calls == 3 {
                return Err("transient");
            }
            Ok(W::new(1.0 / (2.0 - x[0])))
        };
        let tol = Tolerance {
            rtol: 1e-6,
            atol: W::new(1e-9),
            h_min: 1e-10,
        };
        let (mut x, mut mem, mut st) = (W::new(0.0), Memory::new(1e-2), Stats::default());
        let sc = W::new(1.0);
        let e = ros34pw2(f, |_| -1.0, &mut x, 3.0, &mut mem, &tol, &sc, &mut st).unwrap_err();
        assert!((e.t_reached - 2.0).abs() < 1e-2, "{}", e.t_reached);
        assert!(st.steps > 10 && st.rejected >= 1, "{st:?}");
        assert_eq!(e.error, None, "{}", e.message);
    }

    #[test]
    fn w_method_on_stiff_linear_system_converges_to_exact_solution() {
        // x0' = -x0, x1' = -1000 x1 + x0 (stiff): x0 = e^-t, x1 = (e^-t - e^-1000t)/999.
        let f = |x: &V| -> Result<V, ()> { Ok(V::new(-x[0], -1000.0 * x[1] + x[0])) };
        let run = |rtol: f64| {
            let mut x = V::new(1.0, 0.0);
            let mut mem = Memory::new(1e-3);
            let tol = Tolerance {
                rtol,
                atol: V::new(rtol * 1e-3, rtol * 1e-3),
                h_min: 1e-12,
            };
            let mut st = Stats::default();
            for _ in 0..5 {
                let sc = V::new(1.0, 1.0);
                ros34pw2(f, |_| -1.0, &mut x, 1.0, &mut mem, &tol, &sc, &mut st).unwrap();
            }
            let t = 5.0f64;
            let x0 = (-t).exp();
            let x1 = (x0 - (-1000.0 * t).exp()) / 999.0;
            let err = ((x[0] - x0) / x0).abs().max(((x[1] - x1) / x1).abs());
            (err, st)
        };
        let (e_loose, _) = run(1e-5);
        let (e_tight, st) = run(1e-7);
        assert!(e_tight < 5e-6, "{e_tight}");
        // 100x tighter tolerance, well over 10x smaller error.
        assert!(e_loose / e_tight > 10.0, "{e_loose} {e_tight}");
        // L-stability: steps far larger than 1/1000 s once the fast mode has decayed.
        assert!(st.steps < 1000, "{st:?}");
        // A linear problem: one Jacobian, never refreshed.
        assert_eq!((st.jacobians, st.columns), (1, 0), "{st:?}");
    }

    /// A step that crosses the switching surface by more than the accepted overshoot is taken
    /// back and shortened: the integration stops with g in [0, 1], at the crossing time of the
    /// exact solution to within the overshoot, and a switching function already >= 0 or NaN at
    /// the start is not located.
    #[test]
    fn a_crossing_of_the_switching_surface_is_located() {
        // x0' = 2 - x0 from 0: x0 = 2 (1 - e^-t), which reaches 1 at t = ln 2 with slope 1.
        let f = |x: &V| -> Result<V, ()> { Ok(V::new(2.0 - x[0], -x[1])) };
        let tol = Tolerance {
            rtol: 1e-8,
            atol: V::new(1e-10, 1e-10),
            h_min: 1e-12,
        };
        let sc = V::new(1.0, 1.0);
        let overshoot = 1e-6;
        let g = |x: &V| (x[0] - 1.0) / overshoot;
        let run = |event: &dyn Fn(&V) -> f64, x0: f64| {
            let mut x = V::new(x0, 1.0);
            // A large first step, as the plant's would be after a slow stretch.
            let mut mem = Memory::new(0.5);
            let mut st = Stats::default();
            let t = ros34pw2(f, event, &mut x, 3.0, &mut mem, &tol, &sc, &mut st).unwrap();
            (t, x, st)
        };
        let (t, x, st) = run(&g, 0.0);
        assert!((0.0..=1.0).contains(&g(&x)), "stopped at g {}", g(&x));
        let exact = 2f64.ln();
        assert!(
            t >= exact - 1e-7 && t <= exact + overshoot + 1e-7,
            "stopped at t {t}, crossing at {exact} ({st:?})"
        );
        assert!(st.located > 0, "{st:?}");
        // The state agrees with the exact solution at the time returned: the shortened steps
        // are ordinary steps.
        let x0 = 2.0 * (1.0 - (-t).exp());
        assert!((x[0] - x0).abs() < 1e-6, "x0 {} against {x0}", x[0]);
        // Already past the surface at the start: one accepted step, no location.
        let (t, _, st) = run(&g, 1.0);
        assert!(
            t > 0.0 && t < 3.0 && st.steps == 1 && st.located == 0,
            "{t} {st:?}"
        );
        // Not evaluable: never due, the whole span.
        let (t, _, st) = run(&|_: &V| f64::NAN, 0.0);
        assert!(t == 3.0 && st.located == 0, "{t} {st:?}");
    }

    /// Spans below the smallest step, down to the smallest double, are taken as one explicit
    /// Euler step: x0' = 2 - x0 moves by 2 span.
    #[test]
    fn a_span_below_the_smallest_step_is_one_euler_step() {
        let f = |x: &V| -> Result<V, ()> { Ok(V::new(2.0 - x[0], -x[1])) };
        let tol = Tolerance {
            rtol: 1e-6,
            atol: V::new(1e-9, 1e-9),
            h_min: 1e-7,
        };
        for span in [5e-324, 1e-300, 5e-8] {
            let (mut x, mut mem, mut st) = (V::new(0.0, 1.0), Memory::new(0.5), Stats::default());
            let t = ros34pw2(
                f,
                |_| -1.0,
                &mut x,
                span,
                &mut mem,
                &tol,
                &V::new(1.0, 1.0),
                &mut st,
            )
            .unwrap();
            assert_eq!(t, span);
            assert_eq!(x, V::new(2.0 * span, 1.0 - span), "span {span:e}");
            assert_eq!((st.steps, st.rhs, mem.h), (1, 1, 0.5));
        }
    }

    /// Stiff and nonlinear (Robertson's chemistry), for the Jacobian policy.
    fn robertson(x: &SVector<f64, 3>) -> Result<SVector<f64, 3>, ()> {
        let (a, b, c) = (0.04, 1.0e4, 3.0e7);
        let r1 = a * x[0];
        let r2 = b * x[1] * x[2];
        let r3 = c * x[1] * x[1];
        Ok(SVector::<f64, 3>::new(-r1 + r2, r1 - r2 - r3, r3))
    }

    fn robertson_run(mem: &mut Memory<3>, st: &mut Stats, x: &mut SVector<f64, 3>, spans: &[f64]) {
        let tol = Tolerance {
            rtol: 1e-6,
            atol: SVector::<f64, 3>::new(1e-10, 1e-14, 1e-10),
            h_min: 1e-14,
        };
        let sc = SVector::<f64, 3>::new(1.0, 1e-4, 1.0);
        for &span in spans {
            ros34pw2(robertson, |_| -1.0, x, span, mem, &tol, &sc, st).unwrap();
        }
    }

    #[test]
    fn a_stale_jacobian_is_refreshed_and_the_solution_keeps_its_accuracy() {
        // Robertson to t = 40 with a Jacobian kept across calls, the first one evaluated at
        // the initial state, where the stiff reaction is absent: it is refreshed (after a
        // rejection, then column by column as the state moves through decades), and the result
        // matches a run that evaluates a full Jacobian at every call, and a tight reference.
        let spans: Vec<f64> = (0..40).map(|_| 1.0).collect();
        let x0 = SVector::<f64, 3>::new(1.0, 0.0, 0.0);
        let (mut xa, mut ma, mut sa) = (x0, Memory::new(1e-6), Stats::default());
        robertson_run(&mut ma, &mut sa, &mut xa, &[1e-3]);
        robertson_run(&mut ma, &mut sa, &mut xa, &spans);
        let (mut xb, mut mb, mut sb) = (x0, Memory::new(1e-6), Stats::default());
        robertson_run(&mut mb, &mut sb, &mut xb, &[1e-3]);
        for &span in &spans {
            mb.forget_jacobian();
            robertson_run(&mut mb, &mut sb, &mut xb, &[span]);
        }
        // Reference: a start with a deliberately wrong Jacobian (the policy must recover) and
        // 100x tighter tolerance.
        let mut xr = x0;
        let mut mr = Memory::new(1e-8);
        mr.jac = Some(SMatrix::<f64, 3, 3>::identity() * -1.0);
        let mut sr = Stats::default();
        let tol = Tolerance {
            rtol: 1e-8,
            atol: SVector::<f64, 3>::new(1e-12, 1e-16, 1e-12),
            h_min: 1e-16,
        };
        let sc = SVector::<f64, 3>::new(1.0, 1e-4, 1.0);
        ros34pw2(
            robertson,
            |_| -1.0,
            &mut xr,
            40.001,
            &mut mr,
            &tol,
            &sc,
            &mut sr,
        )
        .unwrap();
        println!("kept: {sa:?}\nfresh each call: {sb:?}\nreference: {sr:?}");
        println!("x kept {xa:.6e}, fresh {xb:.6e}, reference {xr:.6e}");
        for i in 0..3 {
            let scale = if i == 1 { 1e-5 } else { 1.0 };
            assert!(
                (xa[i] - xr[i]).abs() < 1e-5 * scale,
                "component {i}: {xa:?} vs {xr:?}"
            );
            assert!(
                (xb[i] - xr[i]).abs() < 1e-5 * scale,
                "component {i}: {xb:?} vs {xr:?}"
            );
        }
        // The kept Jacobian is maintained by columns (here, with the state moving over
        // decades, that costs about as much as a full Jacobian per call).
        assert!(sa.columns > 0 && sa.jacobians < 5, "{sa:?}");
        assert!(
            sr.columns + 3 * sr.jacobians > 3,
            "the wrong Jacobian was replaced: {sr:?}"
        );
    }

    #[test]
    fn restart_from_state_and_memory_is_bit_identical_also_through_serde() {
        // Van der Pol, μ = 1: the Jacobian drifts slowly and is kept over many steps.
        let f = vdp;
        let tol = Tolerance {
            rtol: 1e-6,
            atol: V::new(1e-8, 1e-8),
            h_min: 1e-12,
        };
        let sc = V::new(1.0, 1.0);
        let mut st = Stats::default();
        let (mut xa, mut ma) = (V::new(2.0, 0.0), Memory::new(1e-3));
        for _ in 0..8 {
            ros34pw2(f, |_| -1.0, &mut xa, 0.5, &mut ma, &tol, &sc, &mut st).unwrap();
        }
        let (mut xb, mut mb) = (V::new(2.0, 0.0), Memory::new(1e-3));
        for _ in 0..4 {
            ros34pw2(f, |_| -1.0, &mut xb, 0.5, &mut mb, &tol, &sc, &mut st).unwrap();
        }
        // A copy through postcard (the FMU's serialisation) and a plain clone.
        let bytes = postcard::to_allocvec(&mb).unwrap();
        let mut mc: Memory<2> = postcard::from_bytes(&bytes).unwrap();
        let mut xc = xb;
        let mut md = mb.clone();
        let mut xd = xb;
        for _ in 0..4 {
            ros34pw2(f, |_| -1.0, &mut xb, 0.5, &mut mb, &tol, &sc, &mut st).unwrap();
            ros34pw2(f, |_| -1.0, &mut xc, 0.5, &mut mc, &tol, &sc, &mut st).unwrap();
            ros34pw2(f, |_| -1.0, &mut xd, 0.5, &mut md, &tol, &sc, &mut st).unwrap();
        }
        let bits = |x: &V, m: &Memory<2>| {
            (
                x.map(f64::to_bits),
                m.h.to_bits(),
                m.h_first.to_bits(),
                m.jac.map(|j| j.map(f64::to_bits)),
                m.pending.map(|p| {
                    (
                        p.h.to_bits(),
                        p.dx.map(f64::to_bits),
                        p.residual.map(f64::to_bits),
                    )
                }),
            )
        };
        assert_eq!(bits(&xa, &ma), bits(&xb, &mb));
        assert_eq!(bits(&xb, &mb), bits(&xc, &mc));
        assert_eq!(bits(&xb, &mb), bits(&xd, &md));
        // The memory matters: without the kept Jacobian the run differs.
        let (mut xe, mut me) = (V::new(2.0, 0.0), Memory::new(1e-3));
        for k in 0..8 {
            if k == 4 {
                me.forget_jacobian();
            }
            ros34pw2(f, |_| -1.0, &mut xe, 0.5, &mut me, &tol, &sc, &mut st).unwrap();
        }
        assert_ne!(xe.map(f64::to_bits), xa.map(f64::to_bits));
        // A Jacobian of the wrong size is refused.
        let m3 = Memory::<3> {
            h: 0.1,
            h_first: 0.1,
            jac: Some(SMatrix::<f64, 3, 3>::identity()),
            pending: None,
        };
        let bytes = postcard::to_allocvec(&m3).unwrap();
        assert!(postcard::from_bytes::<Memory<2>>(&bytes).is_err());
    }

    #[test]
    fn newton_finds_a_known_root() {
        // x² + y² = 4, x = y: root (√2, √2).
        let r = |v: &V| -> Result<V, String> {
            Ok(V::new(v[0] * v[0] + v[1] * v[1] - 4.0, v[0] - v[1]))
        };
        let (x, _) = newton(r, V::new(3.0, 0.5), &V::new(1.0, 1.0), 1e-12, 50).unwrap();
        assert!((x[0] - 2f64.sqrt()).abs() < 1e-10 && (x[1] - 2f64.sqrt()).abs() < 1e-10);
    }
}
