//! Two walls at once (a corner: the bench's side wall and bottom): the error of the nearest-image
//! superposition that the regularized-Stokeslet model uses (each wall's exact image of Ainley et
//! al. 2008, added), against a boundary-element reference that keeps the first wall exact by its
//! image and resolves the second one with regularized Stokeslets on a graded grid.
//!
//! The quantity is the walls' correction to the self-mobility of a blob at distance h from both
//! walls (and at h and 2.7h). The superposition misses the reflections of each wall's image in the
//! other wall; the first of them is the image of the point reflected in both walls (the corner
//! image, at distance 2√(h_A² + h_B²)), and its size, the single-wall correction of a wall at half
//! that distance, bounds the error (tested).

use faer::linalg::solvers::Solve;
use faer::Mat;
use flagellum_core::stokeslet::kernel::{regularized_stokeslet, wall_image};
use nalgebra::{Matrix3, Vector3};

/// 8πμ × mobility with wall A (z = 0, fluid above) exact: free blob plus its image.
fn with_floor(x: &Vector3<f64>, y: &Vector3<f64>, eps2: f64) -> Matrix3<f64> {
    regularized_stokeslet(&(x - y), eps2) + wall_image(x, y, eps2)
}

/// 8πμ × the image of wall B (x = 0, fluid at x > 0) alone, through its own frame.
fn side_image(x: &Vector3<f64>, y: &Vector3<f64>, eps2: f64) -> Matrix3<f64> {
    // local axes: (y, z, x), the wall normal last
    let q = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0);
    q.transpose() * wall_image(&(q * x), &(q * y), eps2) * q
}

/// Nodes on [0, extent]: spacing `fine` up to `near`, then growing by `growth` per node.
fn graded(fine: f64, near: f64, extent: f64, growth: f64) -> Vec<f64> {
    let mut nodes = vec![0.0];
    let mut step = fine;
    while *nodes.last().unwrap() < extent {
        let last = *nodes.last().unwrap();
        if last >= near {
            step *= growth;
        }
        nodes.push(last + step);
    }
    nodes
}

/// Cell centres and widths of the nodes.
fn cells(nodes: &[f64]) -> Vec<(f64, f64)> {
    nodes.windows(2).map(|w| (0.5 * (w[0] + w[1]), w[1] - w[0])).collect()
}

/// The walls' correction to the self-mobility (8πμ units) of a blob ε at `p` by the boundary
/// elements: the floor by its image, the side wall x = 0 by regularized Stokeslets of ε = cell size
/// on a grid of spacing `fine` within 3 h_B of the foot of `p` (h_B = p.x), graded by 1.2 per cell
/// beyond, out to 15 × the larger distance.
/// With `floor` false the floor is left out (free space plus the side wall), where the side
/// wall's exact image is the reference of the method itself.
fn reference_with(p: &Vector3<f64>, eps: f64, fine: f64, floor: bool) -> Matrix3<f64> {
    let kernel = |x: &Vector3<f64>, y: &Vector3<f64>, e2: f64| {
        if floor {
            with_floor(x, y, e2)
        } else {
            regularized_stokeslet(&(x - y), e2)
        }
    };
    let extent = 15.0 * p.x.max(p.z);
    let offsets = graded(fine, 3.0 * p.x, extent, 1.2);
    let mut ys: Vec<f64> = offsets.iter().flat_map(|o| [p.y + o, p.y - o]).collect();
    let mut zs: Vec<f64> = offsets.iter().flat_map(|o| [p.z + o, p.z - o]).filter(|z| *z > 0.5 * fine).collect();
    zs.push(0.0);
    for v in [&mut ys, &mut zs] {
        v.sort_by(f64::total_cmp);
        v.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    }
    let (ys, zs) = (cells(&ys), cells(&zs));
    let points: Vec<(Vector3<f64>, f64)> = ys
        .iter()
        .flat_map(|&(y, wy)| zs.iter().map(move |&(z, wz)| (Vector3::new(0.0, y, z), (wy * wz).sqrt())))
        .collect();
    let n = points.len();
    let mut a = Mat::<f64>::zeros(3 * n, 3 * n);
    for (j, (xj, ej)) in points.iter().enumerate() {
        for (i, (xi, _)) in points.iter().enumerate().skip(j) {
            let g = kernel(xi, xj, ej * ej);
            for r in 0..3 {
                for c in 0..3 {
                    a[(3 * i + r, 3 * j + c)] = g[(r, c)];
                    a[(3 * j + c, 3 * i + r)] = g[(r, c)];
                }
            }
        }
    }
    // the velocity of each unit force at p on the side wall, cancelled by the wall's forces
    let mut b = Mat::<f64>::zeros(3 * n, 3);
    for (i, (xi, _)) in points.iter().enumerate() {
        let g = kernel(xi, p, eps * eps);
        for r in 0..3 {
            for c in 0..3 {
                b[(3 * i + r, c)] = -g[(r, c)];
            }
        }
    }
    let forces = a.partial_piv_lu().solve(&b);
    let mut correction = if floor { wall_image(p, p, eps * eps) } else { Matrix3::zeros() };
    for (j, (xj, ej)) in points.iter().enumerate() {
        let g = kernel(p, xj, ej * ej);
        for c in 0..3 {
            let f = Vector3::new(forces[(3 * j, c)], forces[(3 * j + 1, c)], forces[(3 * j + 2, c)]);
            let u = g * f;
            for r in 0..3 {
                correction[(r, c)] += u[r];
            }
        }
    }
    correction
}

fn max_abs(m: &Matrix3<f64>) -> f64 {
    m.iter().fold(0.0_f64, |a, v| a.max(v.abs()))
}

/// [`reference_with`] at spacings 2s and s (s = `spacing` × h_B), extrapolated linearly to zero
/// spacing (a regularized-Stokeslet wall converges at first order in its spacing).
fn extrapolated(p: &Vector3<f64>, eps: f64, floor: bool, spacing: f64) -> Matrix3<f64> {
    let coarse = reference_with(p, eps, 2.0 * spacing * p.x, floor);
    let fine = reference_with(p, eps, spacing * p.x, floor);
    2.0 * fine - coarse
}

/// The spacing of the fine grid, in units of h_B: 0.25 in the suite;
/// `FLAGELLUM_TWO_WALLS_SPACING=0.125` for the figures of docs/stokeslet.md (minutes).
fn spacing() -> f64 {
    std::env::var("FLAGELLUM_TWO_WALLS_SPACING").ok().and_then(|v| v.parse().ok()).unwrap_or(0.25)
}

#[test]
fn the_boundary_elements_reproduce_one_wall() {
    // the side wall alone, where its image is exact: the reference is within 3 %
    let eps = 0.2;
    let p = Vector3::new(1.0, 0.0, 3.0);
    let exact = side_image(&p, &p, eps * eps);
    let reference = extrapolated(&p, eps, false, spacing());
    let error = max_abs(&(reference - exact)) / max_abs(&exact);
    eprintln!("one wall: boundary elements against the exact image, {:.2} %", 100.0 * error);
    assert!(error < 0.03, "{error}");
}

#[test]
fn the_superposition_of_two_wall_images_errs_by_at_most_the_corner_image() {
    let eps = 0.2;
    let free = 2.0 / eps; // 8πμ × the free blob's self-mobility
    for (hx, hz) in [(1.0, 1.0), (1.0, 2.7)] {
        let p = Vector3::new(hx, 0.0, hz);
        let superposed = wall_image(&p, &p, eps * eps) + side_image(&p, &p, eps * eps);
        let reference = extrapolated(&p, eps, true, spacing());
        let error = max_abs(&(superposed - reference));
        // the bound: a single wall's correction at half the corner image's distance
        let d = (hx * hx + hz * hz).sqrt();
        let corner = Vector3::new(0.0, 0.0, d);
        let bound = max_abs(&wall_image(&corner, &corner, eps * eps));
        let walls = max_abs(&reference);
        eprintln!(
            "h = ({hx}, {hz}) (blob radius 1.5ε = {:.2}): the walls change the self-mobility by {:.1} %, \
             the superposition errs by {:.1} % of the free value ({:.0} % of the change), the corner \
             image's bound {:.1} %",
            1.5 * eps,
            100.0 * walls / free,
            100.0 * error / free,
            100.0 * error / walls,
            100.0 * bound / free,
        );
        assert!(error <= bound, "error {error} above the corner-image bound {bound}");
    }
}
