//! A UR5 lowers its tool past a rigid branch under its forearm, kept off it by the server's
//! collision rows: the Rust twin of `clients/python/avoid_branch.py`, in model mode.
//!
//! ```text
//! qpredund serve --config configs/serve_ur5.toml &
//! cargo run --release --example avoid_branch -- --connect tcp/127.0.0.1:7447
//! ```
//!
//! The scene is `configs/ur5_branch.toml`: from q0 = (0, -90, 90, -90, -90, 0) deg the tool goes
//! from where it is (asked of the server: `robots/ur5/fk`) to (0.45, 0.109, 0.30) m in 3 s on a
//! quintic; a branch (capsule of 1.5 cm radius from (0.22, -0.4, 0.42) to (0.22, 0.5, 0.42) m) runs
//! under the forearm; links are capsules of 4 cm radius. Every 10 ms the client asks the server
//! where the tool and the links are (`fk`), sends `q`, the tracking velocity `xdot_d + K (x_d - x)`
//! (K = 20 1/s), zero ("keep still") references on the control points, as the scene's reference
//! law gives them away from the branch, the branch and
//! `constraints { collision, position_limits, link_radius, dt }` with
//! its previous command as `qdot_previous`, and integrates the `qdot` it gets back (zero velocity
//! when a reply carries none). The client holds no model of the arm: the server's is used for both.
//!
//! The loop runs without and with the constraints and prints the closest approach of a link to the
//! branch (from the `fk` segments): without them the forearm goes into the branch; with them it
//! stays at the safety distance (2 cm), the task is scaled down and the tool stops short of its
//! goal. Exit code 0 when the constrained run never touches the branch, 1 otherwise, 2 on errors.

use std::process::ExitCode;
use std::time::Duration;

use qpredund_client::{pb, Client};

const Q0_DEG: [f64; 6] = [0.0, -90.0, 90.0, -90.0, -90.0, 0.0];
const GOAL: [f64; 3] = [0.45, 0.109, 0.30];
const MOVE_S: f64 = 3.0;
const DURATION_S: f64 = 4.0;
const DT: f64 = 0.01;
const GAIN: f64 = 20.0;
const BRANCH_A: [f64; 3] = [0.22, -0.4, 0.42];
const BRANCH_B: [f64; 3] = [0.22, 0.5, 0.42];
const BRANCH_RADIUS: f64 = 0.015;
const LINK_RADIUS: f64 = 0.04;
const TIMEOUT: Duration = Duration::from_secs(2);
/// Control points of `configs/serve_ur5.toml` and their weights `k_i` (the scene's `[weights]`).
const KEEP_STILL: [(&str, f64); 5] = [
    ("forearm_link", 1.0),
    ("wrist_1_link", 1.0),
    ("wrist_2_link", 1.0),
    ("wrist_3_link", 1.0),
    ("tool_tip", 0.1),
];

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn along(a: V3, d: V3, s: f64) -> V3 {
    [a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]]
}
fn v3(values: &[f64]) -> V3 {
    [values[0], values[1], values[2]]
}

/// Distance between segments p1-q1 and p2-q2 (closest points by clamped parameters, Ericson's
/// "Real-Time Collision Detection" 5.1.9), m.
fn segment_distance(p1: V3, q1: V3, p2: V3, q2: V3) -> f64 {
    let (d1, d2, r) = (sub(q1, p1), sub(q2, p2), sub(p1, p2));
    let (a, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    let tiny = 1e-12;
    let (s, t);
    if a <= tiny && e <= tiny {
        return dot(r, r).sqrt();
    }
    if a <= tiny {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = dot(d1, r);
        if e <= tiny {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = dot(d1, d2);
            let denom = a * e - b * b;
            let s0 = if denom > tiny { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    let gap = sub(along(p1, d1, s), along(p2, d2, t));
    dot(gap, gap).sqrt()
}

/// Position and velocity of the quintic rest-to-rest path at `t`.
fn path(start: V3, t: f64) -> (V3, V3) {
    let tau = (t / MOVE_S).clamp(0.0, 1.0);
    let s = tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = if t < MOVE_S { 30.0 * tau * tau * (1.0 - tau).powi(2) / MOVE_S } else { 0.0 };
    let delta = sub(GOAL, start);
    (along(start, delta, s), [ds * delta[0], ds * delta[1], ds * delta[2]])
}

struct Outcome {
    closest_m: f64,
    segment: String,
    scaled: usize,
    unanswered: usize,
    short_m: f64,
}

async fn run(client: &Client, robot: &str, constrained: bool) -> Result<Outcome, qpredund_client::Error> {
    let mut q: Vec<f64> = Q0_DEG.iter().map(|d| d.to_radians()).collect();
    let mut previous = vec![0.0; q.len()];
    let ee = |reply: &pb::FkResponse| -> V3 { v3(&reply.ee_pose) };
    let start = ee(&client.fk(robot, &q, TIMEOUT).await?);
    let branch = pb::Obstacle {
        id: "branch".into(),
        geometry: Some(pb::obstacle::Geometry::Capsule(pb::Capsule {
            a: BRANCH_A.to_vec(),
            b: BRANCH_B.to_vec(),
            radius: BRANCH_RADIUS,
        })),
        ..Default::default()
    };
    let mut out = Outcome { closest_m: f64::INFINITY, segment: String::new(), scaled: 0, unanswered: 0, short_m: 0.0 };
    let steps = (DURATION_S / DT).round() as usize;
    for k in 0..=steps {
        let where_now = client.fk(robot, &q, TIMEOUT).await?;
        for segment in &where_now.segments {
            let d = segment_distance(v3(&segment.start), v3(&segment.end), BRANCH_A, BRANCH_B)
                - BRANCH_RADIUS - LINK_RADIUS;
            if d < out.closest_m {
                out.closest_m = d;
                out.segment = segment.name.clone();
            }
        }
        let x = ee(&where_now);
        if k == steps {
            let gap = sub(GOAL, x);
            out.short_m = dot(gap, gap).sqrt();
            break;
        }
        let (x_d, xdot_d) = path(start, k as f64 * DT);
        let ee_velocity: Vec<f64> = (0..3).map(|i| xdot_d[i] + GAIN * (x_d[i] - x[i])).collect();
        // "keep still" references (zero velocity) on the control points, as the scene's reference
        // law gives them away from the branch: they fix the null space that the task leaves free
        let terms = KEEP_STILL
            .iter()
            .map(|(point, weight)| pb::Term {
                point: point.to_string(),
                velocity: vec![0.0; 3],
                weight: *weight,
                ..Default::default()
            })
            .collect();
        let mut request = pb::SolveRequest {
            robot: robot.into(),
            q: q.clone(),
            ee_velocity,
            terms,
            client_id: format!("rust-branch-{constrained}"),
            seq: k as u64 + 1,
            ..Default::default()
        };
        if constrained {
            request.obstacles = vec![branch.clone()];
            request.constraints = Some(pb::Constraints {
                collision: true,
                position_limits: true,
                link_radius: Some(LINK_RADIUS),
                dt: Some(DT),
                qdot_previous: previous.clone(),
                ..Default::default()
            });
        }
        let reply = client.solve(&request, TIMEOUT).await?;
        let answered = reply.status == pb::Status::Ok as i32 || reply.status == pb::Status::Scaled as i32;
        let qdot = if answered && reply.qdot.len() == q.len() {
            if reply.status == pb::Status::Scaled as i32 {
                out.scaled += 1;
            }
            reply.qdot
        } else {
            out.unanswered += 1;
            vec![0.0; q.len()] // no command: hold still this cycle
        };
        for (qj, vj) in q.iter_mut().zip(&qdot) {
            *qj += vj * DT;
        }
        previous = qdot;
    }
    Ok(out)
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    let mut endpoint = "tcp/127.0.0.1:7447".to_string();
    let mut robot = "ur5".to_string();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match (arg.as_str(), args.next()) {
            ("--connect", Some(value)) => endpoint = value,
            ("--robot", Some(value)) => robot = value,
            (other, _) => {
                eprintln!("avoid_branch: unknown or incomplete argument {other:?} (--connect ENDPOINT, --robot NAME)");
                return ExitCode::from(2);
            }
        }
    }
    let client = match Client::builder().connect(endpoint.clone()).build().await {
        Ok(client) => client,
        Err(e) => {
            eprintln!("avoid_branch: cannot connect to {endpoint}: {e}");
            return ExitCode::from(2);
        }
    };
    let mut clear = false;
    for constrained in [false, true] {
        match run(&client, &robot, constrained).await {
            Ok(o) => {
                let label = if constrained { "with the collision rows" } else { "without constraints" };
                let verdict = if o.closest_m <= 0.0 { "TOUCHES the branch" } else { "clear of the branch" };
                println!(
                    "{label:24} closest approach {:6.1} mm ({}): {verdict}; tool {:.1} mm from its goal at the end; {} steps scaled, {} without a command",
                    o.closest_m * 1e3, o.segment, o.short_m * 1e3, o.scaled, o.unanswered
                );
                if constrained {
                    clear = o.closest_m > 0.0;
                }
            }
            Err(e) => {
                eprintln!("avoid_branch: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let _ = client.close().await;
    if clear { ExitCode::SUCCESS } else { ExitCode::from(1) }
}
