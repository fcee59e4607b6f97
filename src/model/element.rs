//! The Euler–Bernoulli beam element and its cubic Hermite shape functions.
//!
//! Element DOFs `[w_a, θ_a, w_b, θ_b]` (θ = ∂w/∂x), length `l`, local `ξ = (x − x_a)/l ∈ [0, 1]`
//! (Przemieniecki, *Theory of Matrix Structural Analysis*, 1968, §5.2 and §11.3):
//!
//! ```text
//! N(ξ) = [1 − 3ξ² + 2ξ³,  l·(ξ − 2ξ² + ξ³),  3ξ² − 2ξ³,  l·(−ξ² + ξ³)]
//! K_e = EI/l³ · [[12, 6l, −12, 6l], [6l, 4l², −6l, 2l²], [−12, −6l, 12, −6l], [6l, 2l², −6l, 4l²]]
//! M_e = μl/420 · [[156, 22l, 54, −13l], [22l, 4l², 13l, −3l²], [54, 13l, 156, −22l], [−13l, −3l², −22l, 4l²]]
//! f_e (uniform load q) = q·l · [½, l/12, ½, −l/12]
//! ```

/// Cubic Hermite shape functions and their first and second derivatives with respect to the
/// global coordinate x, at local position `xi` of an element of length `l`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hermite {
    /// N(ξ).
    pub n: [f64; 4],
    /// dN/dx.
    pub d1: [f64; 4],
    /// d²N/dx².
    pub d2: [f64; 4],
}

impl Hermite {
    /// The shape functions at `xi ∈ [0, 1]` of an element of length `l`.
    pub fn at(xi: f64, l: f64) -> Self {
        let x2 = xi * xi;
        let x3 = x2 * xi;
        Self {
            n: [
                1.0 - 3.0 * x2 + 2.0 * x3,
                l * (xi - 2.0 * x2 + x3),
                3.0 * x2 - 2.0 * x3,
                l * (-x2 + x3),
            ],
            d1: [
                (-6.0 * xi + 6.0 * x2) / l,
                1.0 - 4.0 * xi + 3.0 * x2,
                (6.0 * xi - 6.0 * x2) / l,
                -2.0 * xi + 3.0 * x2,
            ],
            d2: [
                (-6.0 + 12.0 * xi) / (l * l),
                (-4.0 + 6.0 * xi) / l,
                (6.0 - 12.0 * xi) / (l * l),
                (-2.0 + 6.0 * xi) / l,
            ],
        }
    }
}

/// Element stiffness matrix `K_e` (module docs).
pub fn stiffness(ei: f64, l: f64) -> [[f64; 4]; 4] {
    let s = ei / (l * l * l);
    let (l2, l1) = (l * l, l);
    [
        [12.0 * s, 6.0 * l1 * s, -12.0 * s, 6.0 * l1 * s],
        [6.0 * l1 * s, 4.0 * l2 * s, -6.0 * l1 * s, 2.0 * l2 * s],
        [-12.0 * s, -6.0 * l1 * s, 12.0 * s, -6.0 * l1 * s],
        [6.0 * l1 * s, 2.0 * l2 * s, -6.0 * l1 * s, 4.0 * l2 * s],
    ]
}

/// Consistent element mass matrix `M_e` (module docs).
pub fn mass(mu: f64, l: f64) -> [[f64; 4]; 4] {
    let s = mu * l / 420.0;
    let l2 = l * l;
    [
        [156.0 * s, 22.0 * l * s, 54.0 * s, -13.0 * l * s],
        [22.0 * l * s, 4.0 * l2 * s, 13.0 * l * s, -3.0 * l2 * s],
        [54.0 * s, 13.0 * l * s, 156.0 * s, -22.0 * l * s],
        [-13.0 * l * s, -3.0 * l2 * s, -22.0 * l * s, 4.0 * l2 * s],
    ]
}

/// Consistent nodal load of a uniform distributed load `q` (N/m, positive up).
pub fn uniform_load(q: f64, l: f64) -> [f64; 4] {
    [
        q * l / 2.0,
        q * l * l / 12.0,
        q * l / 2.0,
        -q * l * l / 12.0,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_interpolates_cubics_exactly_and_derivatives_match_finite_differences() {
        let l = 0.2725;
        // w(x) = 1 + 2x − 3x² + 5x³ on [0, l]: nodal values and slopes.
        let w = |x: f64| 1.0 + 2.0 * x - 3.0 * x * x + 5.0 * x * x * x;
        let dw = |x: f64| 2.0 - 6.0 * x + 15.0 * x * x;
        let ddw = |x: f64| -6.0 + 30.0 * x;
        let dofs = [w(0.0), dw(0.0), w(l), dw(l)];
        for k in 0..=10 {
            let xi = k as f64 / 10.0;
            let h = Hermite::at(xi, l);
            let dot = |v: &[f64; 4]| v.iter().zip(&dofs).map(|(a, b)| a * b).sum::<f64>();
            let x = xi * l;
            for (name, got, want) in [
                ("w", dot(&h.n), w(x)),
                ("w'", dot(&h.d1), dw(x)),
                ("w''", dot(&h.d2), ddw(x)),
            ] {
                assert!(
                    (got - want).abs() < 1e-12 * (1.0 + want.abs()),
                    "xi={xi} {name}: got {got} expected {want}"
                );
            }
        }
    }

    #[test]
    fn element_matrices_reproduce_rigid_body_mass_and_zero_rigid_strain() {
        let (l, mu, ei) = (0.5, 3.0, 7.0);
        let m = mass(mu, l);
        let k = stiffness(ei, l);
        // Translation [1, 0, 1, 0]: uᵀMu = μl (total mass), K·u = 0.
        let t = [1.0, 0.0, 1.0, 0.0];
        // Rotation about node a: w = x → [0, 1, l, 1]: K·u = 0.
        let r = [0.0, 1.0, l, 1.0];
        let quad = |a: &[[f64; 4]; 4], u: &[f64; 4]| {
            (0..4)
                .map(|i| (0..4).map(|j| u[i] * a[i][j] * u[j]).sum::<f64>())
                .sum::<f64>()
        };
        assert!((quad(&m, &t) - mu * l).abs() < 1e-14);
        for u in [t, r] {
            for row in &k {
                let v: f64 = row.iter().zip(&u).map(|(a, b)| a * b).sum();
                assert!(v.abs() < 1e-12, "rigid mode strains: {v}");
            }
        }
        let f = uniform_load(2.0, l);
        assert!((f[0] + f[2] - 2.0 * l).abs() < 1e-15);
    }
}
