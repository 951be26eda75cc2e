//! The small dense linear algebra SH needs, in f64: a symmetric eigensolver and
//! Gauss–Legendre quadrature.
//!
//! Matrices are at most 64×64 here (8 bands), so the cyclic Jacobi method is fast
//! enough and, unlike QR-based solvers, gives orthonormal eigenvectors to machine
//! precision even for clustered eigenvalues, which SH product matrices have.

/// Eigen decomposition `A = R Λ Rᵀ` of a symmetric `n×n` matrix.
#[derive(Clone, Debug)]
pub struct SymmetricEigen {
    /// Matrix size.
    pub n: usize,
    /// Eigenvalues `λ_i` (unsorted).
    pub values: Vec<f64>,
    /// Eigenvectors as the columns of `R`, row-major: `vectors[row * n + col]`.
    pub vectors: Vec<f64>,
}

impl SymmetricEigen {
    /// Computes `R · diag(φ(λ_i)) · Rᵀ · x` for a function `φ` of the eigenvalues.
    pub fn apply_function(&self, phi: impl Fn(f64) -> f64, x: &[f64]) -> Vec<f64> {
        let n = self.n;
        debug_assert_eq!(x.len(), n);
        // t = diag(φ) Rᵀ x
        let mut t = vec![0.0; n];
        for c in 0..n {
            let mut s = 0.0;
            for r in 0..n {
                s += self.vectors[r * n + c] * x[r];
            }
            t[c] = phi(self.values[c]) * s;
        }
        let mut y = vec![0.0; n];
        for r in 0..n {
            let mut s = 0.0;
            for c in 0..n {
                s += self.vectors[r * n + c] * t[c];
            }
            y[r] = s;
        }
        y
    }

    /// The largest eigenvalue.
    pub fn max_value(&self) -> f64 {
        self.values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Eigen decomposition of the symmetric row-major `n×n` matrix `a` by cyclic Jacobi
/// rotations, iterated until the off-diagonal norm is below `1e-14` of the matrix norm.
///
/// Only the upper triangle's symmetry is assumed, not checked.
pub fn symmetric_eigen(a: &[f64], n: usize) -> SymmetricEigen {
    assert_eq!(a.len(), n * n, "matrix must be n×n");
    let mut a = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let total: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let threshold = 1e-14 * total.max(f64::MIN_POSITIVE);
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum::<f64>()
            .sqrt();
        if off <= threshold {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = a[p * n + q];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let app = a[p * n + p];
                let aqq = a[q * n + q];
                // Rotation angle that zeroes a[p][q] (Golub & Van Loan, alg. 8.4.1).
                let tau = (aqq - app) / (2.0 * apq);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let t = if tau == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                for k in 0..n {
                    let akp = a[k * n + p];
                    let akq = a[k * n + q];
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let apk = a[p * n + k];
                    let aqk = a[q * n + k];
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    SymmetricEigen {
        n,
        values: (0..n).map(|i| a[i * n + i]).collect(),
        vectors: v,
    }
}

/// Gauss–Legendre nodes and weights on `[-1, 1]`, exact for polynomials of degree
/// `≤ 2·n_points − 1`. Newton iteration on `P_n` from Chebyshev starting points.
pub fn gauss_legendre(n_points: usize) -> (Vec<f64>, Vec<f64>) {
    let n = n_points;
    if n == 1 {
        return (vec![0.0], vec![2.0]);
    }
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p;
            }
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = -z;
        x[n - 1 - i] = z;
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        w[i] = wi;
        w[n - 1 - i] = wi;
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        for n in 1..12usize {
            let (x, w) = gauss_legendre(n);
            for deg in 0..2 * n {
                let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(deg as i32)).sum();
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                assert!((q - exact).abs() < 1e-13, "n={n} deg={deg}: {q} vs {exact}");
            }
        }
    }

    #[test]
    fn eigen_reconstructs_a_random_symmetric_matrix() {
        let n = 20;
        let mut a = vec![0.0; n * n];
        let mut s = 12345u64;
        for i in 0..n {
            for j in i..n {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let v = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                a[i * n + j] = v;
                a[j * n + i] = v;
            }
        }
        let e = symmetric_eigen(&a, n);
        for c in 0..n {
            let col: Vec<f64> = (0..n).map(|r| e.vectors[r * n + c]).collect();
            for r in 0..n {
                let av: f64 = (0..n).map(|k| a[r * n + k] * col[k]).sum();
                assert!((av - e.values[c] * col[r]).abs() < 1e-12);
            }
        }
        // Identity function reproduces A·x.
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let y = e.apply_function(|l| l, &x);
        for r in 0..n {
            let ax: f64 = (0..n).map(|k| a[r * n + k] * x[k]).sum();
            assert!((ax - y[r]).abs() < 1e-11);
        }
    }
}
