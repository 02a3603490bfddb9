//! Levenberg-Marquardt for reprojection problems: a sum of 2-vector residual blocks, each
//! depending on a few of the parameters (one camera's intrinsics, one view's pose, the
//! stereo extrinsics).
//!
//! Written here rather than taken from the `levenberg-marquardt` crate (a MINPACK port) because
//! that crate wants the whole dense Jacobian, `2 x points` rows by every parameter, while a
//! calibration's Jacobian is block-sparse: each point touches at most 21 of the `18 + 6 n`
//! parameters. Here the normal equations `J^T J` and `J^T r` are accumulated block by block,
//! which keeps memory and time linear in the number of views.
//!
//! Each step solves `(J^T J + lambda diag(J^T J)) delta = -J^T r` (Marquardt's scaling, so that
//! focal lengths in pixels and distortion coefficients near 0.1 are damped alike) by Cholesky,
//! accepts it when the cost `sum |r|^2` falls (then `lambda /= 10`) and otherwise retries with
//! `lambda *= 10`. Derivatives are central differences with a step relative to each value:
//! the models are smooth and their analytic Jacobians (rotation vectors through distortion)
//! would add much code for no measurable gain at this size. Block Jacobians are computed in
//! parallel and summed in block order, so the result is the same at any thread count.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// A least-squares problem of 2-vector residual blocks.
pub trait Problem: Sync {
    /// Number of residual blocks (image points).
    fn blocks(&self) -> usize;
    /// Indices into the parameter vector that block `b` depends on.
    fn block_params(&self, b: usize) -> &[usize];
    /// Residual of block `b`, given the values of its parameters in `block_params` order.
    fn residual(&self, b: usize, local: &[f64]) -> [f64; 2];
}

/// Stopping rules and damping.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub cost_tolerance: f64,
    pub initial_lambda: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iterations: 200,
            cost_tolerance: 1e-13,
            initial_lambda: 1e-3,
        }
    }
}

/// The minimiser and what is known about it.
#[derive(Clone, Debug)]
pub struct Solution {
    pub x: Vec<f64>,
    /// `sum |r|^2` at `x`.
    pub cost: f64,
    pub iterations: usize,
    /// `J^T J` at `x` (for the covariance `sigma^2 (J^T J)^-1`); fixed parameters have a unit
    /// diagonal and no coupling.
    pub normal: DMatrix<f64>,
}

fn local_values(x: &[f64], idx: &[usize]) -> Vec<f64> {
    idx.iter().map(|&i| x[i]).collect()
}

/// Total cost `sum |r|^2`; `None` when a residual is not finite.
pub fn cost<P: Problem>(p: &P, x: &[f64]) -> Option<f64> {
    let parts: Vec<f64> = (0..p.blocks())
        .into_par_iter()
        .map(|b| {
            let r = p.residual(b, &local_values(x, p.block_params(b)));
            r[0] * r[0] + r[1] * r[1]
        })
        .collect();
    let c: f64 = parts.iter().sum();
    c.is_finite().then_some(c)
}

/// Residual and its Jacobian (2 x k, row-major) of one block, by central differences.
fn block_jacobian<P: Problem>(p: &P, b: usize, x: &[f64]) -> ([f64; 2], Vec<[f64; 2]>) {
    let idx = p.block_params(b);
    let mut local = local_values(x, idx);
    let r = p.residual(b, &local);
    let mut cols = Vec::with_capacity(idx.len());
    for k in 0..local.len() {
        let v = local[k];
        let h = 1e-6 * v.abs().max(1e-3);
        local[k] = v + h;
        let rp = p.residual(b, &local);
        local[k] = v - h;
        let rm = p.residual(b, &local);
        local[k] = v;
        cols.push([(rp[0] - rm[0]) / (2.0 * h), (rp[1] - rm[1]) / (2.0 * h)]);
    }
    (r, cols)
}

/// Normal equations `J^T J`, `J^T r` and the cost at `x`, with `fixed` parameters left out.
fn normal_equations<P: Problem>(
    p: &P,
    x: &[f64],
    fixed: &[bool],
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let n = x.len();
    let jac: Vec<([f64; 2], Vec<[f64; 2]>)> = (0..p.blocks())
        .into_par_iter()
        .map(|b| block_jacobian(p, b, x))
        .collect();
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut g = DVector::<f64>::zeros(n);
    let mut c = 0.0;
    for (b, (r, cols)) in jac.iter().enumerate() {
        let idx = p.block_params(b);
        c += r[0] * r[0] + r[1] * r[1];
        for (ka, &ia) in idx.iter().enumerate() {
            if fixed[ia] {
                continue;
            }
            let ja = cols[ka];
            g[ia] += ja[0] * r[0] + ja[1] * r[1];
            for (kb, &ib) in idx.iter().enumerate() {
                if fixed[ib] {
                    continue;
                }
                let jb = cols[kb];
                a[(ia, ib)] += ja[0] * jb[0] + ja[1] * jb[1];
            }
        }
    }
    for i in 0..n {
        if fixed[i] {
            a[(i, i)] = 1.0;
        }
    }
    (a, g, c)
}

/// Minimises the problem's cost from `x0`, keeping parameters with `fixed[i]` at their value.
/// `None` when the start is not finite.
pub fn solve<P: Problem>(p: &P, x0: Vec<f64>, fixed: &[bool], opts: Options) -> Option<Solution> {
    assert_eq!(fixed.len(), x0.len(), "one fixed flag per parameter");
    let mut x = x0;
    let mut lambda = opts.initial_lambda;
    let (mut a, mut g, mut c) = normal_equations(p, &x, fixed);
    if !c.is_finite() {
        return None;
    }
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        iterations += 1;
        let mut improved = false;
        // Up to 10 damping increases per iteration before giving up.
        for _ in 0..10 {
            let mut m = a.clone();
            for i in 0..x.len() {
                m[(i, i)] += lambda * a[(i, i)].max(1e-12);
            }
            let Some(ch) = m.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = ch.solve(&(-&g));
            let trial: Vec<f64> = x.iter().zip(delta.iter()).map(|(v, d)| v + d).collect();
            match cost(p, &trial) {
                Some(ct) if ct < c => {
                    let gain = (c - ct) / c.max(f64::MIN_POSITIVE);
                    x = trial;
                    lambda = (lambda / 10.0).max(1e-12);
                    let (na, ng, nc) = normal_equations(p, &x, fixed);
                    a = na;
                    g = ng;
                    c = nc;
                    improved = gain > opts.cost_tolerance;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    Some(Solution {
        x,
        cost: c,
        iterations,
        normal: a,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fit of a circle's centre and radius to points: residual (distance - radius) in x and 0.
    struct Circle {
        pts: Vec<[f64; 2]>,
        idx: Vec<usize>,
    }

    impl Problem for Circle {
        fn blocks(&self) -> usize {
            self.pts.len()
        }
        fn block_params(&self, _b: usize) -> &[usize] {
            &self.idx
        }
        fn residual(&self, b: usize, l: &[f64]) -> [f64; 2] {
            let p = self.pts[b];
            [(p[0] - l[0]).hypot(p[1] - l[1]) - l[2], 0.0]
        }
    }

    #[test]
    fn recovers_a_circle_exactly_and_respects_fixed_parameters() {
        let (cx, cy, r) = (3.0, -2.0, 5.0);
        let pts: Vec<[f64; 2]> = (0..12)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 12.0;
                [cx + r * a.cos(), cy + r * a.sin()]
            })
            .collect();
        let p = Circle {
            pts,
            idx: vec![0, 1, 2],
        };
        let s = solve(&p, vec![0.0, 0.0, 1.0], &[false; 3], Options::default()).unwrap();
        assert!((s.x[0] - cx).abs() < 1e-7 && (s.x[1] - cy).abs() < 1e-7);
        assert!((s.x[2] - r).abs() < 1e-7 && s.cost < 1e-12);
        // With the radius held at 4 the centre of these evenly spread points still comes out
        // right (by symmetry) and the radius is untouched.
        let s = solve(
            &p,
            vec![0.5, 0.5, 4.0],
            &[false, false, true],
            Options::default(),
        )
        .unwrap();
        assert_eq!(s.x[2], 4.0);
        assert!((s.x[0] - cx).abs() < 1e-5 && (s.x[1] - cy).abs() < 1e-5);
    }
}
