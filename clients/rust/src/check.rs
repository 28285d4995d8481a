//! Building the benchmark's raw-mode requests and checking the replies.

use crate::pb::{Matrix, SolveRequest, SolveResponse, Status, Term};
use crate::rng::SplitMix64;

/// Joints of the raw-mode requests.
pub const RAW_DOF: usize = 7;

/// A random but well-posed 7-DoF raw-mode request: an end-effector Jacobian of 6x7 or 3x7, two
/// 3x7 reference terms, and symmetric joint-velocity bounds.
pub fn raw_request(rng: &mut SplitMix64, seq: u64) -> SolveRequest {
    let n = RAW_DOF;
    let m = if rng.unit() < 0.5 { 6 } else { 3 };
    let terms = (0..2)
        .map(|i| Term {
            point: format!("link{}", 3 + 2 * i),
            jacobian: Some(Matrix {
                rows: 3,
                cols: n as u32,
                data: rng.vec(3 * n, -0.5, 0.5),
            }),
            velocity: rng.vec(3, -0.1, 0.1),
            weight: rng.uniform(0.05, 1.0),
        })
        .collect();
    let qdot_max: Vec<f64> = (0..n).map(|_| rng.uniform(0.8, 2.0)).collect();
    SolveRequest {
        terms,
        ee_jacobian: Some(Matrix {
            rows: m as u32,
            cols: n as u32,
            data: rng.vec(m * n, -1.0, 1.0),
        }),
        ee_velocity: rng.vec(m, -0.3, 0.3),
        qdot_min: qdot_max.iter().map(|v| -v).collect(),
        qdot_max,
        seq,
        ..Default::default()
    }
}

/// Tolerances of [`check_reply`].
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    /// How far `qdot` may stray past a bound, rad/s.
    pub bound: f64,
    /// Largest `|J_n qd - s Xd_n|` (2-norm), m/s.
    pub residual: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            bound: 1e-6,
            residual: 1e-3,
        }
    }
}

/// Checks a reply against its request: status OK or SCALED, `seq` echoed, `qdot` finite, of the
/// right size and within the bounds, and (when the request carries `J_n`) `|J_n qd - s Xd_n|` small.
pub fn check_reply(req: &SolveRequest, rep: &SolveResponse, tol: Tolerance) -> Result<(), String> {
    let status = Status::try_from(rep.status).unwrap_or(Status::Unspecified);
    if status != Status::Ok && status != Status::Scaled {
        return Err(format!(
            "seq {}: status {} ({})",
            req.seq,
            status.as_str_name(),
            rep.message
        ));
    }
    if rep.seq != req.seq {
        return Err(format!("seq {}: reply carries seq {}", req.seq, rep.seq));
    }
    let dof =
        req.ee_jacobian
            .as_ref()
            .map(|j| j.cols as usize)
            .unwrap_or(if req.qdot_max.is_empty() {
                req.q.len()
            } else {
                req.qdot_max.len()
            });
    if rep.qdot.len() != dof {
        return Err(format!(
            "seq {}: qdot has {} values, expected {dof}",
            req.seq,
            rep.qdot.len()
        ));
    }
    if let Some(i) = rep.qdot.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "seq {}: qdot[{i}] = {} is not finite",
            req.seq, rep.qdot[i]
        ));
    }
    for (i, &v) in rep.qdot.iter().enumerate() {
        if let Some(&lo) = req.qdot_min.get(i) {
            if v < lo - tol.bound {
                return Err(format!(
                    "seq {}: qdot[{i}] = {v} below qdot_min {lo}",
                    req.seq
                ));
            }
        }
        if let Some(&hi) = req.qdot_max.get(i) {
            if v > hi + tol.bound {
                return Err(format!(
                    "seq {}: qdot[{i}] = {v} above qdot_max {hi}",
                    req.seq
                ));
            }
        }
    }
    let s = rep.task_scale;
    if !(s.is_finite() && (0.0..=1.0 + 1e-12).contains(&s)) {
        return Err(format!("seq {}: task_scale {s} outside [0, 1]", req.seq));
    }
    if status == Status::Ok && s < 1.0 - 1e-9 {
        return Err(format!(
            "seq {}: status OK with task_scale {s} < 1",
            req.seq
        ));
    }
    if let Some(j) = &req.ee_jacobian {
        let r = residual(j, &rep.qdot, &req.ee_velocity, s);
        if r.is_nan() || r > tol.residual {
            return Err(format!(
                "seq {}: |J_n qd - s Xd_n| = {r:.3e} exceeds {:.1e} (s = {s})",
                req.seq, tol.residual
            ));
        }
    }
    Ok(())
}

/// `|J qd - s Xd|`, 2-norm.
pub fn residual(j: &Matrix, qd: &[f64], xd: &[f64], s: f64) -> f64 {
    let (rows, cols) = (j.rows as usize, j.cols as usize);
    if j.data.len() != rows * cols || qd.len() != cols || xd.len() != rows {
        return f64::INFINITY;
    }
    (0..rows)
        .map(|r| {
            let jq: f64 = (0..cols).map(|c| j.data[r * cols + c] * qd[c]).sum();
            (jq - s * xd[r]).powi(2)
        })
        .sum::<f64>()
        .sqrt()
}

/// Percentile (nearest rank) of sorted values; `p` in [0, 100].
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[allow(clippy::needless_range_loop)]
    fn pinv_solution(req: &SolveRequest) -> Vec<f64> {
        // qd = J^T (J J^T)^-1 Xd for a 3x7 J, by Gaussian elimination on the 3x3 system.
        let j = req.ee_jacobian.as_ref().unwrap();
        let (m, n) = (j.rows as usize, j.cols as usize);
        let mut a = vec![vec![0.0; m + 1]; m];
        for r in 0..m {
            for c in 0..m {
                a[r][c] = (0..n).map(|k| j.data[r * n + k] * j.data[c * n + k]).sum();
            }
            a[r][m] = req.ee_velocity[r];
        }
        for p in 0..m {
            let piv = (p..m)
                .max_by(|&x, &y| a[x][p].abs().total_cmp(&a[y][p].abs()))
                .unwrap();
            a.swap(p, piv);
            for r in 0..m {
                if r != p {
                    let f = a[r][p] / a[p][p];
                    for c in p..=m {
                        a[r][c] -= f * a[p][c];
                    }
                }
            }
        }
        let y: Vec<f64> = (0..m).map(|r| a[r][m] / a[r][r]).collect();
        (0..n)
            .map(|k| (0..m).map(|r| j.data[r * n + k] * y[r]).sum())
            .collect()
    }

    #[test]
    fn requests_are_seeded_and_well_formed() {
        let a = raw_request(&mut SplitMix64::new(5), 1);
        let b = raw_request(&mut SplitMix64::new(5), 1);
        assert_eq!(a, b);
        let mut rng = SplitMix64::new(9);
        for seq in 0..50 {
            let r = raw_request(&mut rng, seq);
            let j = r.ee_jacobian.as_ref().unwrap();
            assert!(j.rows == 6 || j.rows == 3);
            assert_eq!(j.cols, 7);
            assert_eq!(j.data.len(), (j.rows * j.cols) as usize);
            assert_eq!(r.ee_velocity.len(), j.rows as usize);
            assert_eq!(r.terms.len(), 2);
            assert!(r.qdot_min.iter().zip(&r.qdot_max).all(|(lo, hi)| lo < hi));
            assert_eq!(r.seq, seq);
        }
    }

    #[test]
    fn checks() {
        let mut rng = SplitMix64::new(3);
        let mut req = raw_request(&mut rng, 11);
        while req.ee_jacobian.as_ref().unwrap().rows != 3 {
            req = raw_request(&mut rng, 11);
        }
        // Wide bounds so that the minimum-norm solution is inside them.
        req.qdot_max = vec![100.0; 7];
        req.qdot_min = vec![-100.0; 7];
        let qd = pinv_solution(&req);
        let good = SolveResponse {
            qdot: qd.clone(),
            status: Status::Ok as i32,
            task_scale: 1.0,
            seq: 11,
            ..Default::default()
        };
        let tol = Tolerance::default();
        assert_eq!(check_reply(&req, &good, tol), Ok(()));
        let bad = |f: &dyn Fn(&mut SolveResponse)| {
            let mut r = good.clone();
            f(&mut r);
            check_reply(&req, &r, tol).unwrap_err()
        };
        assert!(bad(&|r| r.seq = 12).contains("seq"));
        assert!(bad(&|r| r.status = Status::Infeasible as i32).contains("STATUS_INFEASIBLE"));
        assert!(bad(&|r| r.qdot[2] = f64::NAN).contains("not finite"));
        assert!(bad(&|r| r.qdot[2] = 101.0).contains("above qdot_max"));
        assert!(bad(&|r| r.qdot[2] = -101.0).contains("below qdot_min"));
        assert!(bad(&|r| r.qdot.pop().map(|_| ()).unwrap()).contains("expected 7"));
        assert!(bad(&|r| r.qdot[0] += 0.1).contains("|J_n qd - s Xd_n|"));
        assert!(bad(&|r| r.task_scale = 0.5).contains("task_scale"));
        // A scaled answer: J qd = s Xd with s = 0.5.
        let scaled = SolveResponse {
            qdot: qd.iter().map(|v| v * 0.5).collect(),
            status: Status::Scaled as i32,
            task_scale: 0.5,
            seq: 11,
            ..Default::default()
        };
        assert_eq!(check_reply(&req, &scaled, tol), Ok(()));
    }

    #[test]
    fn percentiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 99.0), 99.0);
        assert_eq!(percentile(&v, 100.0), 100.0);
        assert_eq!(percentile(&[7.0], 99.0), 7.0);
        assert!(percentile(&[], 50.0).is_nan());
    }
}
