//! Kernels: the Cortez (2005) regularized Stokeslet and the Ainley et al. (2008) wall images.
//!
//! Every kernel here returns 8πμ times the mobility tensor, `G[i][j]` = velocity component i per
//! unit force component j; divide by 8πμ to get [m/(N·s)].

use nalgebra::{Matrix3, Vector3};

/// 8πμ × the regularized Stokeslet of Cortez, Fauci & Medovikov (2005) for the blob
/// φ_ε = 15ε⁴/(8π(r² + ε²)^{7/2}):
///
/// ```text
/// 8πμ G(x) = [I (r² + 2ε²) + x xᵀ] / (r² + ε²)^{3/2}
/// ```
///
/// At r = 0 this is 2I/ε (self-mobility 1/(4πμε)); for r ≫ ε it tends to the Oseen tensor
/// I/r + x xᵀ/r³ with a relative error O(ε²/r²).
pub fn regularized_stokeslet(x: &Vector3<f64>, eps2: f64) -> Matrix3<f64> {
    let r2 = x.norm_squared();
    let re2 = r2 + eps2;
    let inv3 = 1.0 / (re2 * re2.sqrt());
    Matrix3::identity() * ((r2 + 2.0 * eps2) * inv3) + x * x.transpose() * inv3
}

/// 8πμ × the singular Stokeslet (Oseen tensor) I/r + x xᵀ/r³, for comparisons.
pub fn oseen(x: &Vector3<f64>) -> Matrix3<f64> {
    let r = x.norm();
    Matrix3::identity() / r + x * x.transpose() / (r * r * r)
}

/// 8πμ × the image part of the regularized Stokeslet above the no-slip plane x₃ = 0 (fluid in
/// x₃ > 0), in the wall's own frame: field point `x`, source `y` with height h = y₃ > 0.
///
/// This is the image system of Ainley, Durkin, Embid, Boindala & Cortez, "The method of images
/// for regularized Stokeslets", J. Comput. Phys. 227 (2008) 4600–4616, with the sign correction
/// of Smith, Proc. R. Soc. A 465 (2009) 3605–3626: with the image point y* = (y₁, y₂, −h),
/// X = x − y*, R² = |X|², R_ε² = R² + ε², Δ = diag(1, 1, −1),
///
/// ```text
/// 8πμ G_img,ij = − [δ_ij (R² + 2ε²) + X_i X_j] / R_ε³                    image Stokeslet
///                − 6h²ε² Δ_ij / R_ε⁵                                      blob term
///                + 2h² [Δ_ij / R_ε³ − 3 X_i X_j Δ_jj / R_ε⁵]               potential dipole
///                + 2h [δ_i3 X_j Δ_jj (R² + 4ε²)/R_ε⁵ − Δ_ij X₃/R_ε³
///                      + δ_j3 X_i/R_ε³ + 3 X₃ X_i X_j Δ_jj / R_ε⁵]          Stokeslet doublet
///                − 6hε² [δ_i3 X_j − δ_ij X₃] / R_ε⁵                        rotlet difference
/// ```
///
/// Added to [`regularized_stokeslet`]`(x − y)` it cancels the flow exactly on x₃ = 0 for every ε
/// (tested), it is reciprocal (G(x, y) = G(y, x)ᵀ), and as ε → 0 it becomes Blake's (1971)
/// singular image system.
pub fn wall_image(x: &Vector3<f64>, y: &Vector3<f64>, eps2: f64) -> Matrix3<f64> {
    let h = y[2];
    let big_x = Vector3::new(x[0] - y[0], x[1] - y[1], x[2] + h);
    let r2 = big_x.norm_squared();
    let re2 = r2 + eps2;
    let re = re2.sqrt();
    let inv3 = 1.0 / (re2 * re);
    let inv5 = inv3 / re2;
    let delta = [1.0, 1.0, -1.0];
    let x3 = big_x[2];
    let mut g = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let dij = if i == j { 1.0 } else { 0.0 };
            let del_ij = dij * delta[i];
            let xixj = big_x[i] * big_x[j];
            let mut v = -(dij * (r2 + 2.0 * eps2) + xixj) * inv3;
            v -= 6.0 * h * h * eps2 * del_ij * inv5;
            v += 2.0 * h * h * (del_ij * inv3 - 3.0 * xixj * delta[j] * inv5);
            let mut doublet = -del_ij * x3 * inv3 + 3.0 * x3 * xixj * delta[j] * inv5;
            if i == 2 {
                doublet += big_x[j] * delta[j] * (r2 + 4.0 * eps2) * inv5;
            }
            if j == 2 {
                doublet += big_x[i] * inv3;
            }
            v += 2.0 * h * doublet;
            let rot = if i == 2 { big_x[j] } else { 0.0 } - dij * x3;
            v -= 6.0 * h * eps2 * rot * inv5;
            g[(i, j)] = v;
        }
    }
    g
}

/// The directional derivative of [`regularized_stokeslet`] applied to a force: (d/ds) 8πμ G(x +
/// s δx) f at s = 0. With s² = r² + ε², 8πμ G = f(s²) I + g(s²) x xᵀ, f = (s² + ε²)/s³, g = 1/s³:
/// f′ ds² f + g′ ds² (x·f) x + g [(x·f) δx + (δx·f) x], ds² = 2 x·δx.
pub fn regularized_stokeslet_derivative(
    x: &Vector3<f64>,
    eps2: f64,
    dx: &Vector3<f64>,
    force: &Vector3<f64>,
) -> Vector3<f64> {
    let s2 = x.norm_squared() + eps2;
    let inv3 = 1.0 / (s2 * s2.sqrt());
    let inv5 = inv3 / s2;
    let ds2 = 2.0 * x.dot(dx);
    let fp = inv3 - 1.5 * (s2 + eps2) * inv5;
    let gp = -1.5 * inv5;
    let xf = x.dot(force);
    force * (fp * ds2) + x * (gp * ds2 * xf) + (dx * xf + x * dx.dot(force)) * inv3
}

/// [`wall_image`] in world axes, for the no-slip plane through `point` with unit normal `normal`
/// into the fluid: Qᵀ G_img(Qx, Qy) Q for any rotation Q that takes `normal` to e₃, without
/// forming Q. With h = n·(y − p), the image point y* = y − 2h n, X = x − y*, X₃ = n·X and the
/// reflection Δ = I − 2nnᵀ (ΔX = X − 2X₃n), every term of [`wall_image`] is the identity or an
/// outer product of X, ΔX and n.
pub fn wall_image_world(
    x: &Vector3<f64>,
    y: &Vector3<f64>,
    point: &Vector3<f64>,
    normal: &Vector3<f64>,
    eps2: f64,
) -> Matrix3<f64> {
    let n = normal;
    let h = n.dot(&(y - point));
    let big_x = x - y + n * (2.0 * h);
    let x3 = n.dot(&big_x);
    let dx = big_x - n * (2.0 * x3);
    let r2 = big_x.norm_squared();
    let re2 = r2 + eps2;
    let re = re2.sqrt();
    let inv3 = 1.0 / (re2 * re);
    let inv5 = inv3 / re2;
    let nn = n * n.transpose();
    let delta = Matrix3::identity() - nn * 2.0;
    // isotropic and Δ parts
    let identity = -(r2 + 2.0 * eps2) * inv3 + 6.0 * h * eps2 * x3 * inv5;
    let reflection = -6.0 * h * h * eps2 * inv5 + 2.0 * h * h * inv3 - 2.0 * h * x3 * inv3;
    let mut g = Matrix3::identity() * identity + delta * reflection;
    g -= big_x * big_x.transpose() * inv3;
    // X (ΔX)ᵀ: potential dipole and doublet
    g += big_x * dx.transpose() * ((-6.0 * h * h + 6.0 * h * x3) * inv5);
    // n (ΔX)ᵀ, X nᵀ, n Xᵀ
    g += n * dx.transpose() * (2.0 * h * (r2 + 4.0 * eps2) * inv5);
    g += big_x * n.transpose() * (2.0 * h * inv3);
    g -= n * big_x.transpose() * (6.0 * h * eps2 * inv5);
    g
}
