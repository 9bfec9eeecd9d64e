//! The dense solve behind [`super::resistance`]: R = Kᵀ M⁻¹ K = Yᵀ Y with M = L Lᵀ (Cholesky,
//! faer) and Y = L⁻¹ K, and the reuse of leading blocks of L between evaluations.
//!
//! # Order and reuse
//! The points are factored piece by piece, surface pieces (spheres) first, then the filament
//! pieces in their given order. The leading block of a Cholesky factor is the factor of the
//! leading block of the matrix, so when the first p pieces of a new evaluation are bitwise the
//! same as those of an earlier one (same points, ε, reference points and boundaries), their
//! block of L (and of Y) is taken from it, and only the rest is computed, as a Schur
//! complement:
//!
//! ```text
//! L₂₁ = M₂₁ L₁₁⁻ᵀ,   L₂₂ L₂₂ᵀ = M₂₂ − L₂₁ L₂₁ᵀ,   Y₂ = L₂₂⁻¹ (K₂ − L₂₁ Y₁),   R = Y₁ᵀY₁ + Y₂ᵀY₂
//! ```
//!
//! This is the same math as one factor of the whole matrix (equal to round-off, tested). In the
//! tail frame the body never moves, so its block is factored once; a joint that moves keeps every
//! piece before it; a finite-difference Jacobian column keeps the pieces before its joint.
//! Each thread keeps the last [`CACHE_ENTRIES`] factors within [`CACHE_BYTES`] (least recently
//! used out).
//!
//! # Threads
//! Called from a rayon worker (a sweep's pool, which already runs one point per thread) faer
//! runs sequentially (`Par::Seq`); called from any other thread it uses rayon's global pool.
//! The matrix assembly is a rayon parallel loop in both cases (on the pool of the caller).

use super::{kernel, Boundaries, Discretisation};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{matmul as tri_matmul, BlockStructure};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::prelude::{Reborrow, ReborrowMut};
use faer::{Accum, MatMut, MatRef, Par};
use nalgebra::{DMatrix, Vector3};
use rayon::prelude::*;
use std::cell::{Cell, RefCell};

/// Factors kept per thread.
pub const CACHE_ENTRIES: usize = 4;

/// Memory the kept factors of one thread may take [bytes] (a factor larger than this is not
/// kept: 3N × 3N doubles, 21 MB for the thesis tail with its 400-point body, 1.2 GB at
/// [`super::MAX_POINTS`]).
pub const CACHE_BYTES: usize = 256 << 20;

/// A factor of an earlier evaluation.
struct Entry {
    /// Boundaries the matrix was built with (bitwise key).
    boundaries: Vec<u64>,
    /// Per piece, in factor order: reference point, then (x, y, z, ε) of every point, as bits.
    pieces: Vec<Vec<u64>>,
    /// Point offset of each piece in factor order (pieces + 1 entries).
    offsets: Vec<usize>,
    /// Lower triangle of L (3N × 3N, column-major).
    l: Vec<f64>,
    /// Y = L⁻¹K (3N × 6n, column-major, pieces in factor order).
    y: Vec<f64>,
    /// R = YᵀY (6n × 6n, pieces in factor order).
    r: faer::Mat<f64>,
    /// Last use (for least-recently-used replacement).
    used: u64,
}

#[derive(Default)]
struct Cache {
    entries: Vec<Entry>,
    clock: u64,
}

thread_local! {
    static CACHE: RefCell<Cache> = RefCell::new(Cache::default());
    static LAST_REUSE: Cell<usize> = const { Cell::new(0) };
}

/// Points whose block of the factor the calling thread's last Cholesky evaluation took from an
/// earlier one (0: factored from scratch).
pub fn last_reuse() -> usize {
    LAST_REUSE.with(|c| c.get())
}

/// Forget the factors kept on the calling thread (the next evaluation starts from scratch).
pub fn clear_factor_cache() {
    CACHE.with(|c| *c.borrow_mut() = Cache::default());
}

/// Orders 3N of the grand mobility below which its factor is computed on the calling thread
/// alone: the threads' synchronisation costs more than they save there.
pub const SEQUENTIAL_BELOW: usize = 1200;

/// faer's parallelism for the calling thread (module docs).
pub fn parallelism() -> Par {
    if rayon::current_thread_index().is_some() {
        Par::Seq
    } else {
        Par::rayon(0)
    }
}

fn boundaries_key(b: &Boundaries) -> Vec<u64> {
    let mut key = Vec::new();
    for (p, q) in &b.walls {
        key.extend(p.iter().chain(q.iter()).map(|v| v.to_bits()));
    }
    key.push(u64::MAX);
    if let Some((c, a, r)) = &b.cylinder {
        key.extend(c.iter().chain(a.iter()).map(|v| v.to_bits()));
        key.push(r.to_bits());
    }
    key
}

/// Lower triangle of `m` ← the scaled grand mobility of the points from point `start` on: the
/// columns of the points before `start` below row `start`, and the lower triangle of the rest.
///
/// Free space and plane walls: the kernel is reciprocal (G(x, y) = G(y, x)ᵀ), so each pair is
/// evaluated once (the wall images in world axes, [`kernel::wall_image_world`]). With the
/// container, whose nearest-plane images are not reciprocal, (G(x, y) + G(y, x)ᵀ)/2 as in
/// [`super::scaled_grand_mobility`].
fn assemble(m: &mut [f64], n3: usize, pts: &[Vector3<f64>], eps: &[f64], start: usize, b: &Boundaries) {
    let normals: Vec<Vector3<f64>> = b.walls.iter().map(|(_, q)| q.row(2).transpose()).collect();
    let kernel = |i: usize, j: usize, eps2: f64| {
        let mut g = kernel::regularized_stokeslet(&(pts[i] - pts[j]), eps2);
        for ((p, _), n) in b.walls.iter().zip(&normals) {
            g += kernel::wall_image_world(&pts[i], &pts[j], p, n, eps2);
        }
        g
    };
    m.par_chunks_mut(3 * n3).enumerate().for_each(|(j, chunk)| {
        let ej2 = eps[j] * eps[j];
        for i in j.max(start)..pts.len() {
            let eps2 = 0.5 * (ej2 + eps[i] * eps[i]);
            let g = if b.cylinder.is_some() {
                (b.kernel(&pts[i], &pts[j], eps2) + b.kernel(&pts[j], &pts[i], eps2).transpose()) * 0.5
            } else {
                kernel(i, j, eps2)
            };
            for c in 0..3 {
                for a in 0..3 {
                    chunk[c * n3 + 3 * i + a] = g[(a, c)];
                }
            }
        }
    });
}

/// Rows of K (rigid-body kinematics about the reference point) for point `x` of a piece with
/// reference `r`, written into column block `col` of the column-major `y` (n3 rows) at row `row`.
fn write_kinematics(y: &mut [f64], n3: usize, row: usize, col: usize, x: &Vector3<f64>, r: &Vector3<f64>) {
    let d = x - r;
    // Ω × d = −[d]× Ω.
    let skew = [[0.0, d[2], -d[1]], [-d[2], 0.0, d[0]], [d[1], -d[0], 0.0]];
    for a in 0..3 {
        y[(col + a) * n3 + row + a] = 1.0;
        for c in 0..3 {
            y[(col + 3 + c) * n3 + row + a] = skew[a][c];
        }
    }
}

/// The points of a discretisation in factor order (surface pieces first, then the filament
/// pieces in their given order) and the bitwise key of each piece.
struct Layout {
    /// Pieces (indices of the discretisation) in factor order.
    order: Vec<usize>,
    /// Point offset of each piece in factor order (pieces + 1 entries).
    offsets: Vec<usize>,
    pts: Vec<Vector3<f64>>,
    eps: Vec<f64>,
    keys: Vec<Vec<u64>>,
}

fn layout(d: &Discretisation) -> Layout {
    let np = d.pieces();
    // Points of each piece, surface pieces first.
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); np];
    for (i, &p) in d.piece.iter().enumerate() {
        members[p].push(i);
    }
    let surface = |p: usize| members[p].iter().all(|&i| d.spin[i] == 0.0 && d.tangents[i] == [0.0; 3]);
    let mut order: Vec<usize> = (0..np).filter(|&p| !members[p].is_empty() && surface(p)).collect();
    order.extend((0..np).filter(|&p| !members[p].is_empty() && !surface(p)));
    let mut offsets = vec![0usize];
    let mut pts = Vec::with_capacity(d.len());
    let mut eps = Vec::with_capacity(d.len());
    let mut keys = Vec::with_capacity(order.len());
    for &p in &order {
        let r = d.references[p];
        let mut key: Vec<u64> = r.iter().map(|v| v.to_bits()).collect();
        for &i in &members[p] {
            let x = d.points[i];
            key.extend(x.iter().map(|v| v.to_bits()));
            key.push(d.epsilon[i].to_bits());
            pts.push(Vector3::new(x[0], x[1], x[2]));
            eps.push(d.epsilon[i]);
        }
        keys.push(key);
        offsets.push(pts.len());
    }
    Layout { order, offsets, pts, eps, keys }
}

/// R = Kᵀ M⁻¹ K / (8πμ)⁻¹ (6n × 6n, pieces in the order of `d`, before the 8πμ factor, the spin
/// drag and the symmetrisation) by Cholesky; `None` when the grand mobility is not positive
/// definite.
pub(super) fn scaled_resistance(d: &Discretisation, b: &Boundaries) -> Option<DMatrix<f64>> {
    let np = d.pieces();
    let Layout { order, offsets, pts, eps, keys } = layout(d);
    let nf = order.len();
    let n = pts.len();
    let n3 = 3 * n;
    let m6 = 6 * nf;
    let bkey = boundaries_key(b);
    let par = if n3 < SEQUENTIAL_BELOW { Par::Seq } else { parallelism() };

    // The earlier factor sharing the most leading points (cache taken out of the thread-local
    // while rayon runs: a stolen task on this thread may evaluate a resistance too).
    let mut cache = CACHE.with(|c| std::mem::take(&mut *c.borrow_mut()));
    let mut best: Option<(usize, usize)> = None; // (entry, pieces)
    for (e, entry) in cache.entries.iter().enumerate() {
        if entry.boundaries != bkey {
            continue;
        }
        let p = entry.pieces.iter().zip(&keys).take_while(|(a, b)| a == b).count();
        if p > 0
            && best.map_or(true, |(be, bp)| {
                offsets[p] > offsets[bp] || (offsets[p] == offsets[bp] && entry.used > cache.entries[be].used)
            })
        {
            best = Some((e, p));
        }
    }
    let p = best.map_or(0, |(_, p)| p);
    let s = 3 * offsets[p];
    let c6 = 6 * p;
    LAST_REUSE.with(|c| c.set(s / 3));
    let permuted = |rf: &faer::Mat<f64>| {
        let mut r = DMatrix::zeros(6 * np, 6 * np);
        for (a, &pa) in order.iter().enumerate() {
            for (c, &pc) in order.iter().enumerate() {
                for u in 0..6 {
                    for v in 0..6 {
                        r[(6 * pa + u, 6 * pc + v)] = rf[(6 * a + u, 6 * c + v)];
                    }
                }
            }
        }
        r
    };
    if let Some((e, _)) = best.filter(|&(e, p)| p == nf && cache.entries[e].pieces.len() == nf) {
        // the same configuration again
        cache.clock += 1;
        cache.entries[e].used = cache.clock;
        let r = permuted(&cache.entries[e].r);
        CACHE.with(|c| *c.borrow_mut() = cache);
        return Some(r);
    }

    // The buffers of the factor that this one will replace (no fresh pages for L; the part of
    // L above the diagonal is never read).
    let evict = if cache.entries.len() < CACHE_ENTRIES {
        None
    } else {
        let keep = best.map(|(e, _)| e);
        (0..cache.entries.len()).filter(|&e| Some(e) != keep).min_by_key(|&e| cache.entries[e].used)
    };
    let (mut l, mut y) = match evict {
        Some(e) => {
            let old = cache.entries.swap_remove(e);
            if best.is_some_and(|(b, _)| b == cache.entries.len()) {
                // swap_remove moved the best match into slot e
                best = best.map(|(_, p)| (e, p));
            }
            (old.l, old.y)
        }
        None => (Vec::new(), Vec::new()),
    };
    l.resize(n3 * n3, 0.0);
    y.clear();
    y.resize(n3 * m6, 0.0);
    if let Some((e, _)) = best {
        let old = &cache.entries[e];
        let on3 = 3 * old.offsets[old.offsets.len() - 1];
        for j in 0..s {
            l[j * n3 + j..j * n3 + s].copy_from_slice(&old.l[j * on3 + j..j * on3 + s]);
        }
        for j in 0..c6 {
            y[j * n3..j * n3 + s].copy_from_slice(&old.y[j * on3..j * on3 + s]);
        }
        cache.clock += 1;
        cache.entries[e].used = cache.clock;
    }
    assemble(&mut l, n3, &pts, &eps, s / 3, b);
    for (q, &pc) in order.iter().enumerate().skip(p) {
        let r = Vector3::from(d.references[pc]);
        for i in offsets[q]..offsets[q + 1] {
            write_kinematics(&mut y, n3, 3 * i, 6 * q, &pts[i], &r);
        }
    }

    {
        let lm = MatMut::from_column_major_slice_mut(&mut l, n3, n3);
        let (l11, _, mut l21, mut l22) = lm.split_at_mut(s, s);
        let ym = MatMut::from_column_major_slice_mut(&mut y, n3, m6);
        let (y1, _, mut y2a, mut y2b) = ym.split_at_mut(s, c6);
        if s > 0 {
            // L₂₁ᵀ = L₁₁⁻¹ M₂₁ᵀ; M₂₂ − L₂₁ L₂₁ᵀ (lower); −L₂₁ Y₁
            solve_lower_triangular_in_place(l11.rb(), l21.rb_mut().transpose_mut(), par);
            tri_matmul(
                l22.rb_mut(),
                BlockStructure::TriangularLower,
                Accum::Add,
                l21.rb(),
                BlockStructure::Rectangular,
                l21.rb().transpose(),
                BlockStructure::Rectangular,
                -1.0,
                par,
            );
            matmul(y2a.rb_mut(), Accum::Replace, l21.rb(), y1.rb(), -1.0, par);
        }
        let t = n3 - s;
        let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(t, par, Default::default()));
        let stack = MemStack::new(&mut mem);
        if cholesky_in_place(l22.rb_mut(), Default::default(), par, stack, Default::default()).is_err() {
            CACHE.with(|c| *c.borrow_mut() = cache);
            return None;
        }
        if c6 > 0 {
            solve_lower_triangular_in_place(l22.rb(), y2a.rb_mut(), par);
        }
        // each later piece's columns of K are zero above its own rows
        for q in p..nf {
            let r0 = 3 * offsets[q] - s;
            let c0 = 6 * (q - p);
            let lq = l22.rb().submatrix(r0, r0, t - r0, t - r0);
            solve_lower_triangular_in_place(lq, y2b.rb_mut().submatrix_mut(r0, c0, t - r0, 6), par);
        }
    }
    let ym = MatRef::from_column_major_slice(&y, n3, m6);
    let mut rf = faer::Mat::<f64>::zeros(m6, m6);
    matmul(rf.as_mut(), Accum::Replace, ym.transpose(), ym, 1.0, par);
    let r = permuted(&rf);

    // Keep this factor, replacing the least recently used one.
    cache.clock += 1;
    let entry = Entry { boundaries: bkey, pieces: keys, offsets, l, y, r: rf, used: cache.clock };
    let bytes = |e: &Entry| 8 * (e.l.capacity() + e.y.capacity());
    if bytes(&entry) <= CACHE_BYTES {
        while cache.entries.len() >= CACHE_ENTRIES
            || cache.entries.iter().map(bytes).sum::<usize>() + bytes(&entry) > CACHE_BYTES
        {
            let Some(lru) = (0..cache.entries.len()).min_by_key(|&e| cache.entries[e].used) else { break };
            cache.entries.swap_remove(lru);
        }
        cache.entries.push(entry);
    }
    CACHE.with(|c| *c.borrow_mut() = cache);
    Some(r)
}

/// (∂R̃/∂α) v for each of `rotations` (R̃ = Kᵀ M⁻¹ K of [`scaled_resistance`], before the 8πμ
/// factor and the spin drag; `v` and the results in the piece order of `d`), in free space,
/// from the factor of this very configuration: a kept one, or one computed (and kept) here.
/// `None` with boundaries or when the grand mobility is not positive definite.
///
/// With w = M⁻¹ K v (the point forces of the motion v), ∂(Kᵀ M⁻¹ K) v = ∂Kᵀ w + Kᵀ M⁻¹ (∂K v −
/// ∂M w), and Kᵀ M⁻¹ b = Yᵀ L⁻¹ b: per rotation one product of ∂M with w (the kernel's
/// directional derivative over the pairs with a moved point), and for all of them together one
/// triangular solve and one product with Yᵀ.
pub(super) fn scaled_derivative(
    d: &Discretisation,
    b: &Boundaries,
    v: &[f64],
    rotations: &[super::PieceRotation],
) -> Option<Vec<Vec<f64>>> {
    if !b.walls.is_empty() || b.cylinder.is_some() {
        return None;
    }
    let lay = layout(d);
    let bkey = boundaries_key(b);
    let find = |cache: &Cache| {
        cache
            .entries
            .iter()
            .position(|e| e.boundaries == bkey && e.pieces.len() == lay.keys.len() && e.pieces == lay.keys)
    };
    if CACHE.with(|c| find(&c.borrow())).is_none() {
        scaled_resistance(d, b)?;
    }
    let mut cache = CACHE.with(|c| std::mem::take(&mut *c.borrow_mut()));
    let result = find(&cache).map(|e| {
        cache.clock += 1;
        cache.entries[e].used = cache.clock;
        derivative_with(&cache.entries[e], &lay, d, v, rotations)
    });
    CACHE.with(|c| *c.borrow_mut() = cache);
    result
}

fn derivative_with(
    entry: &Entry,
    lay: &Layout,
    d: &Discretisation,
    v: &[f64],
    rotations: &[super::PieceRotation],
) -> Vec<Vec<f64>> {
    let n = lay.pts.len();
    let n3 = 3 * n;
    let nf = lay.order.len();
    let m6 = 6 * nf;
    let nr = rotations.len();
    let par = parallelism();
    let l = MatRef::from_column_major_slice(&entry.l, n3, n3);
    let y = MatRef::from_column_major_slice(&entry.y, n3, m6);
    let mut owner = vec![0usize; n];
    for a in 0..nf {
        owner[lay.offsets[a]..lay.offsets[a + 1]].iter_mut().for_each(|o| *o = a);
    }
    let vf: Vec<f64> = (0..m6).map(|k| v[6 * lay.order[k / 6] + k % 6]).collect();
    // w = M⁻¹ K v = L⁻ᵀ (Y v)
    let mut w = faer::Mat::<f64>::zeros(n3, 1);
    matmul(w.as_mut(), Accum::Replace, y, MatRef::from_column_major_slice(&vf, m6, 1), 1.0, par);
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(l.transpose(), w.as_mut(), par);
    let wv: Vec<Vector3<f64>> =
        (0..n).map(|i| Vector3::new(w[(3 * i, 0)], w[(3 * i + 1, 0)], w[(3 * i + 2, 0)])).collect();
    let centre = |a: usize| {
        let r = d.references[lay.order[a]];
        Vector3::new(r[0], r[1], r[2])
    };
    let omega = |a: usize| Vector3::new(vf[6 * a + 3], vf[6 * a + 4], vf[6 * a + 5]);
    let mut bmat = faer::Mat::<f64>::zeros(n3, nr);
    let mut torques = vec![vec![0.0; m6]; nr];
    for (c, rot) in rotations.iter().enumerate() {
        let axis = Vector3::from(rot.axis);
        let p = Vector3::from(rot.point);
        let moved: Vec<bool> = lay.order.iter().map(|&pc| rot.moved[pc]).collect();
        let dx: Vec<Vector3<f64>> =
            (0..n).map(|i| if moved[owner[i]] { axis.cross(&(lay.pts[i] - p)) } else { Vector3::zeros() }).collect();
        // b = ∂K v − ∂M w
        let rows: Vec<Vector3<f64>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mi = moved[owner[i]];
                let mut acc = Vector3::zeros();
                if mi {
                    let a = owner[i];
                    acc += omega(a).cross(&axis.cross(&(lay.pts[i] - centre(a))));
                }
                let ei2 = lay.eps[i] * lay.eps[i];
                for j in 0..n {
                    if !mi && !moved[owner[j]] {
                        continue;
                    }
                    let eps2 = 0.5 * (ei2 + lay.eps[j] * lay.eps[j]);
                    let del = dx[i] - dx[j];
                    acc -= kernel::regularized_stokeslet_derivative(&(lay.pts[i] - lay.pts[j]), eps2, &del, &wv[j]);
                }
                acc
            })
            .collect();
        for (i, r) in rows.iter().enumerate() {
            for k in 0..3 {
                bmat[(3 * i + k, c)] = r[k];
            }
        }
        // ∂Kᵀ w: the moments of the point forces about the centre turn with the piece
        for i in 0..n {
            let a = owner[i];
            if moved[a] {
                let m = axis.cross(&(lay.pts[i] - centre(a))).cross(&wv[i]);
                for k in 0..3 {
                    torques[c][6 * a + 3 + k] += m[k];
                }
            }
        }
    }
    solve_lower_triangular_in_place(l, bmat.as_mut(), par);
    let mut out = faer::Mat::<f64>::zeros(m6, nr);
    matmul(out.as_mut(), Accum::Replace, y.transpose(), bmat.as_ref(), 1.0, par);
    let np = d.pieces();
    (0..nr)
        .map(|c| {
            let mut r = vec![0.0; 6 * np];
            for (a, &pa) in lay.order.iter().enumerate() {
                for u in 0..6 {
                    r[6 * pa + u] = out[(6 * a + u, c)] + torques[c][6 * a + u];
                }
            }
            r
        })
        .collect()
}
