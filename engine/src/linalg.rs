//! Dense linear algebra on column-major `f64` slices for the hot kernels: a
//! vectorisable dot product, a forgetting rank-k update, Cholesky solves,
//! diagonal-dominance measures and Jacobi sweeps.
//!
//! Every function takes the dimension `n` first, so a caller can pass it as a
//! compile-time constant ([`with_const_n`]) and LLVM unrolls and vectorises the
//! length-n loops; the functions are `#[inline(always)]` so they are compiled
//! inside the caller's kernel (`crate::isa`). Slices are at least as long as
//! their n-sized use; only that prefix is read. Nothing here allocates.

/// Calls `$kernel(n, ...)` with `n` a compile-time constant for the common
/// rotor counts, so LLVM unrolls and vectorises the length-n loops, and with
/// the runtime `n` otherwise. The arithmetic, and so every result, is the same.
macro_rules! with_const_n {
    ($n:expr, $kernel:ident($($arg:expr),* $(,)?)) => {
        match $n {
            4 => $kernel(4, $($arg),*),
            6 => $kernel(6, $($arg),*),
            8 => $kernel(8, $($arg),*),
            12 => $kernel(12, $($arg),*),
            18 => $kernel(18, $($arg),*),
            n => $kernel(n, $($arg),*),
        }
    };
}
pub(crate) use with_const_n;

/// a · b, with four partial sums so the compiler can vectorise it.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Y ← λ Y + Σ_i φ_i φ_iᵀ, for the rows φ_i stored one after another in
/// `rows` (a multiple of n long), Y n×n. Each entry is scaled, then gets the
/// rows' products φ_ia φ_ib in row order; a product is symmetric in its
/// indices, so a symmetric Y stays exactly symmetric.
#[inline(always)]
pub(crate) fn forget_and_add_rows(n: usize, y_mat: &mut [f64], lambda: f64, rows: &[f64]) {
    if rows.len() == 4 * n {
        // Four rows (the FDD's usual case): one pass over Y, the same
        // operations per entry in the same order as the general loop below.
        let (r0, rest) = rows.split_at(n);
        let (r1, rest) = rest.split_at(n);
        let (r2, r3) = rest.split_at(n);
        for (b, col) in y_mat[..n * n].chunks_exact_mut(n).enumerate() {
            let (p0, p1, p2, p3) = (r0[b], r1[b], r2[b], r3[b]);
            for (a, v) in col.iter_mut().enumerate() {
                let mut t = *v * lambda;
                t += r0[a] * p0;
                t += r1[a] * p1;
                t += r2[a] * p2;
                t += r3[a] * p3;
                *v = t;
            }
        }
        return;
    }
    for (b, col) in y_mat[..n * n].chunks_exact_mut(n).enumerate() {
        for v in col.iter_mut() {
            *v *= lambda;
        }
        for phi in rows.chunks_exact(n) {
            let (phi, pb) = (&phi[..n], phi[b]);
            for (v, &pa) in col.iter_mut().zip(phi) {
                *v += pa * pb;
            }
        }
    }
}

/// Solves Y δ = g in place of `g` by Cholesky (Y = L Lᵀ into `l`). Returns
/// false, leaving `g` as it was, when Y is not positive definite. Matrices are
/// column-major; only Y's lower triangle is read, and L is the lower triangle
/// of `l`.
#[inline(always)]
pub(crate) fn cholesky_solve(n: usize, y_mat: &[f64], g: &mut [f64], l: &mut [f64]) -> bool {
    let (y_mat, g, l) = (&y_mat[..n * n], &mut g[..n], &mut l[..n * n]);
    // Right-looking Cholesky by columns: column j of L from column j of Y minus
    // the earlier columns' contributions.
    l.copy_from_slice(y_mat);
    for j in 0..n {
        let d = l[j * n + j];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let ljj = d.sqrt();
        let inv = 1.0 / ljj;
        for v in &mut l[j * n + j..(j + 1) * n] {
            *v *= inv;
        }
        // Trailing update: column k > j of the remainder −= L_kj L[k.., j].
        let (head, tail) = l.split_at_mut((j + 1) * n);
        let lj = &head[j * n..];
        for (k, col) in (j + 1..n).zip(tail.chunks_exact_mut(n)) {
            let lkj = lj[k];
            if lkj != 0.0 {
                for (c, &a) in col[k..].iter_mut().zip(&lj[k..]) {
                    *c -= a * lkj;
                }
            }
        }
    }
    // δ = L⁻ᵀ L⁻¹ g: forward then backward substitution.
    for j in 0..n {
        let gj = g[j] / l[j * n + j];
        g[j] = gj;
        for (ga, &a) in g[j + 1..].iter_mut().zip(&l[j * n + j + 1..(j + 1) * n]) {
            *ga -= a * gj;
        }
    }
    for j in (0..n).rev() {
        let col = &l[j * n + j + 1..(j + 1) * n];
        let s = dot(col, &g[j + 1..]);
        g[j] = (g[j] - s) / l[j * n + j];
    }
    true
}

/// (Y⁻¹)_jj from Y's Cholesky factor in `l` (as [`cholesky_solve`] leaves
/// it): the squared norm of column j of L⁻¹ (since Y⁻¹ = L⁻ᵀ L⁻¹), found by
/// solving L x = e_j into `x` (x is zero above j).
#[inline(always)]
pub(crate) fn inverse_diagonal_entry(n: usize, l: &[f64], j: usize, x: &mut [f64]) -> f64 {
    let (l, x) = (&l[..n * n], &mut x[..n]);
    x.fill(0.0);
    x[j] = 1.0;
    for i in j..n {
        let xi = x[i] / l[i * n + i];
        x[i] = xi;
        for (xa, &a) in x[i + 1..].iter_mut().zip(&l[i * n + i + 1..(i + 1) * n]) {
            *xa -= a * xi;
        }
    }
    dot(&x[j..], &x[j..])
}

/// A symmetric Y is solved by Jacobi iteration when its scaled off-diagonal
/// row sums ρ are at most this (then at most 7 sweeps reach the rounding
/// level), by Cholesky otherwise.
const JACOBI_RHO_MAX: f64 = 0.01;

/// How diagonally dominant a symmetric Y is. Scale Y symmetrically to a unit
/// diagonal, Ỹ = D^{−½} Y D^{−½} with D = diag Y, and let
/// ρ = max_i Σ_{k≠i} |Ỹ_ik| (Gershgorin: every eigenvalue of Ỹ lies in
/// [1 − ρ, 1 + ρ]). The scaling keeps a weak row (a small Y_ii) from spoiling
/// the bound of the others, as an unscaled Gershgorin bound would.
///
/// Two uses. **Bounds on Y⁻¹**: when ρ < 1, (Y⁻¹)_jj = (Ỹ⁻¹)_jj / Y_jj ≤
/// 1/(Y_jj (1 − ρ)). **Solver**: Jacobi's iteration x ← x + D⁻¹(g − Y x) is,
/// in the scaled variables, a contraction by ‖Ỹ − I‖_∞ = ρ, so from
/// x₀ = D⁻¹ g it is within ρ^{k+1} of the solution after k sweeps (relative,
/// in the scaled ∞-norm); a sweep is one dense product Y x, which vectorises,
/// where Cholesky's substitutions are chains of dependent divisions.
#[derive(Debug, Clone)]
pub(crate) struct Dominance {
    /// 1/√Y_ii and 1/Y_ii.
    pub(crate) inv_sqrt_diag: Vec<f64>,
    pub(crate) inv_diag: Vec<f64>,
    /// Σ_{k≠i} |Ỹ_ik| per row, and ρ, their maximum (∞ when Y's diagonal is
    /// not positive and finite).
    pub(crate) scaled_abs_sum: Vec<f64>,
    pub(crate) rho: f64,
}

impl Dominance {
    /// Buffers for an n×n Y.
    pub(crate) fn new(n: usize) -> Self {
        Self {
            inv_sqrt_diag: vec![0.0; n],
            inv_diag: vec![0.0; n],
            scaled_abs_sum: vec![0.0; n],
            rho: f64::INFINITY,
        }
    }

    /// The bound 1/(Y_jj (1 − ρ)) ≥ (Y⁻¹)_jj is at most `level` (false when
    /// there is no bound, ρ ≥ 1, or it is NaN).
    #[inline(always)]
    pub(crate) fn inverse_diagonal_below(&self, j: usize, level: f64) -> bool {
        self.rho < 1.0 && self.inv_diag[j] / (1.0 - self.rho) <= level
    }
}

/// Fills `dom` for the symmetric n×n `y_mat`.
#[inline(always)]
pub(crate) fn measure_dominance(n: usize, dom: &mut Dominance, y_mat: &[f64]) {
    let y_mat = &y_mat[..n * n];
    let (inv_sqrt, inv_diag, sums) = (
        &mut dom.inv_sqrt_diag[..n],
        &mut dom.inv_diag[..n],
        &mut dom.scaled_abs_sum[..n],
    );
    for i in 0..n {
        let d = y_mat[i * n + i];
        if !(d > 0.0 && d.is_finite()) {
            dom.rho = f64::INFINITY;
            return;
        }
        inv_sqrt[i] = 1.0 / d.sqrt();
        inv_diag[i] = 1.0 / d;
    }
    // Column b's scaled sum is row b's (Y is symmetric); the diagonal term is
    // summed with the rest and subtracted after the column's pass.
    for (b, col) in y_mat.chunks_exact(n).enumerate() {
        let mut sum = 0.0;
        for (v, &da) in col.iter().zip(inv_sqrt.iter()) {
            sum += v.abs() * da;
        }
        sum -= col[b] * inv_sqrt[b];
        sums[b] = (sum * inv_sqrt[b]).max(0.0);
    }
    let mut rho: f64 = 0.0;
    for &v in sums.iter() {
        rho = if v > rho || v.is_nan() { v } else { rho };
    }
    // Taking the diagonal term back out leaves an absolute rounding error of
    // about n ε (1 + ρ) in each scaled sum: round ρ up by more than that.
    dom.rho = rho * (1.0 + 1e-10) + 4.0 * n as f64 * f64::EPSILON;
}

/// Jacobi sweeps that bring the scaled error ρ^{k+1} below half an ulp
/// (2⁻⁵³), or `None` when ρ is too large for Jacobi to be the faster solver.
pub(crate) fn jacobi_sweeps(rho: f64) -> Option<usize> {
    if !(rho <= JACOBI_RHO_MAX) {
        return None;
    }
    if rho <= 0.0 {
        return Some(1); // Y diagonal: the start D⁻¹ g is the solution
    }
    let needed = (f64::EPSILON / 2.0).ln() / rho.ln(); // k + 1 ≥ ln ε / ln ρ
    Some((needed.ceil() as usize).saturating_sub(1).max(1))
}

/// Solves Y x = `rhs` by `sweeps` Jacobi sweeps x ← x + D⁻¹(rhs − Y x) from
/// x = D⁻¹ rhs, with `inv_diag` = D⁻¹ and `work` as scratch (see [`Dominance`]
/// for when this converges and how fast). Y is symmetric.
#[inline(always)]
pub(crate) fn jacobi_solve(
    n: usize,
    y_mat: &[f64],
    inv_diag: &[f64],
    rhs: &[f64],
    x: &mut [f64],
    work: &mut [f64],
    sweeps: usize,
) {
    let (y_mat, inv_diag, rhs, x, work) = (
        &y_mat[..n * n],
        &inv_diag[..n],
        &rhs[..n],
        &mut x[..n],
        &mut work[..n],
    );
    for ((xa, &r), &di) in x.iter_mut().zip(rhs).zip(inv_diag) {
        *xa = r * di;
    }
    for _ in 0..sweeps {
        // (Y x)_a as the dot product of column a with x (Y is symmetric): one
        // contiguous, vectorised reduction per row.
        for (((w, col), &r), &di) in work
            .iter_mut()
            .zip(y_mat.chunks_exact(n))
            .zip(rhs)
            .zip(inv_diag)
        {
            *w = (r - dot(col, x)) * di;
        }
        for (xa, &w) in x.iter_mut().zip(work.iter()) {
            *xa += w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn jacobi_sweeps_solve_dominant_systems_to_rounding() {
        // Sweep counts: ρ^{k+1} ≤ 2⁻⁵³ ⇔ k + 1 ≥ 36.7/(−ln ρ).
        assert_eq!(jacobi_sweeps(0.01), Some(7)); // 36.7/4.61 = 7.97
        assert_eq!(jacobi_sweeps(2.5e-4), Some(4)); // 36.7/8.29 = 4.43
        assert_eq!(jacobi_sweeps(0.0), Some(1));
        assert_eq!(jacobi_sweeps(0.011), None);
        assert_eq!(jacobi_sweeps(f64::NAN), None);
        // Y as the FDD has it in flight (its wind-up screen test) at ρ from ≈ 1e-6 to the limit;
        // the solution against nalgebra's LU inverse, relative to its size.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut tried = 0;
        for n in [5, 18] {
            for trial in 0..300 {
                let scale = 10f64.powf(rng.gen_range(-4.0..1.5));
                let a = DMatrix::from_fn(4, n, |_, _| rng.gen_range(-3.0..3.0));
                let mut y = a.transpose() * &a * (scale / (1.0 - 0.985));
                for j in 0..n {
                    y[(j, j)] += rng.gen_range(1e6..1e7);
                }
                let mut dom = Dominance::new(n);
                with_const_n!(n, measure_dominance(&mut dom, y.as_slice()));
                let Some(sweeps) = jacobi_sweeps(dom.rho) else {
                    continue;
                };
                tried += 1;
                let g: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let (mut x, mut work) = (vec![0.0; n], vec![0.0; n]);
                with_const_n!(
                    n,
                    jacobi_solve(y.as_slice(), &dom.inv_diag, &g, &mut x, &mut work, sweeps)
                );
                let want =
                    y.clone().try_inverse().unwrap() * nalgebra::DVector::from_column_slice(&g);
                let err = (nalgebra::DVector::from_column_slice(&x) - &want).amax() / want.amax();
                assert!(
                    err < 1e-14,
                    "n {n} trial {trial}: ρ {:.1e}, {sweeps} sweeps, error {err:.1e}",
                    dom.rho
                );
            }
        }
        assert!(tried > 300, "only {tried} systems dominant enough");
    }

    #[test]
    fn cholesky_kernels_match_an_explicit_inverse() {
        // Random dense SPD Y at n = 5 (runtime size) and 18 (compile-time size):
        // the step solves Y δ = g and the covariance diagonal is diag(Y⁻¹), both
        // against nalgebra's LU inverse, to 1e-10 relative.
        for n in [5, 18] {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let a = DMatrix::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
            let y = &a * a.transpose() + DMatrix::identity(n, n) * 0.1;
            let g: Vec<f64> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let inv = y.clone().try_inverse().unwrap();
            let want_step = &inv * nalgebra::DVector::from_column_slice(&g);
            let mut step = g.clone();
            let mut l = vec![0.0; n * n];
            // Only the lower triangle may be read: poison the upper one.
            let lower = DMatrix::from_fn(n, n, |a, b| if a >= b { y[(a, b)] } else { f64::NAN });
            assert!(with_const_n!(
                n,
                cholesky_solve(lower.as_slice(), &mut step, &mut l)
            ));
            let mut x = vec![0.0; n];
            let diag: Vec<f64> = (0..n)
                .map(|j| with_const_n!(n, inverse_diagonal_entry(&l, j, &mut x)))
                .collect();
            let step_err = (nalgebra::DVector::from_column_slice(&step) - &want_step).amax();
            assert!(
                step_err <= 1e-10 * want_step.amax(),
                "n = {n}: δ off by {step_err}"
            );
            for j in 0..n {
                let rel = (diag[j] - inv[(j, j)]).abs() / inv[(j, j)];
                assert!(
                    rel < 1e-10,
                    "n = {n}, N_{j}{j}: {} vs {}",
                    diag[j],
                    inv[(j, j)]
                );
            }
            // Not positive definite: refused, g untouched.
            let mut bad = y.clone();
            bad[(n - 1, n - 1)] = -1.0;
            let mut g2 = g.clone();
            assert!(!with_const_n!(
                n,
                cholesky_solve(bad.as_slice(), &mut g2, &mut l)
            ));
            assert_eq!(g2, g);
        }
    }
}
