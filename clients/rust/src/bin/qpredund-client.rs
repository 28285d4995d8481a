//! `qpredund-client`: checks a qpredund server from native code and measures its round trip.
//!
//! Raw mode (default): N seeded random 7-DoF requests, every reply checked, p50/p99/max printed.
//! Model mode (`--robot NAME --rate HZ`): a fixed-rate control loop that integrates the served
//! robot's joint positions with the returned velocities and commands zero when a reply is late.
//! The loop leaves the whole algorithm to the server: each request carries `q`, the end-effector
//! velocity, one obstacle and `references.from_obstacles` (the server computes every reference
//! velocity from its model at `q`); it sends no precomputed terms.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use qpredund_client::args::{self, Command, Options};
use qpredund_client::check::{self, Tolerance};
use qpredund_client::rng::SplitMix64;
use qpredund_client::{
    ball_obstacle, references_from_obstacles, Client, Error, RobotInfo, SolveRequest,
};

/// Consecutive timeouts or transport errors after which a run gives up (the server is gone).
const GIVE_UP_AFTER: u32 = 3;
/// Failures printed one by one; the rest are only counted.
const SHOW_FAILURES: u32 = 10;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    match args::parse(std::env::args().skip(1)) {
        Ok(Command::Help) => {
            print!("{}", args::USAGE);
            ExitCode::SUCCESS
        }
        Ok(Command::Run(options)) => run(options).await,
        Err(message) => {
            eprintln!("qpredund-client: {message}\n(see qpredund-client --help)");
            ExitCode::from(2)
        }
    }
}

async fn run(o: Options) -> ExitCode {
    let mut builder = Client::builder()
        .endpoints(o.connect.iter().cloned())
        .prefix(o.prefix.clone())
        .timeout(o.timeout.max(Duration::from_secs(1)));
    if let Some(path) = &o.zenoh_config {
        builder = builder.config_file(path);
    }
    if let Some(mode) = o.mode {
        builder = builder.mode(mode);
    }
    let client = match builder.build().await {
        Ok(c) => c,
        Err(e) => {
            eprintln!("qpredund-client: cannot open the Zenoh session: {e}");
            return ExitCode::from(1);
        }
    };
    let passed = match (&o.robot, o.rate) {
        (Some(robot), Some(rate)) => control_loop(&client, &o, robot, rate).await,
        _ => raw_benchmark(&client, &o).await,
    };
    let _ = client.close().await;
    if passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

#[derive(Default)]
struct Tally {
    ok: u64,
    scaled: u64,
    failed: u64,
    timed_out: u64,
    shown: u32,
    consecutive_lost: u32,
}

impl Tally {
    fn fail(&mut self, what: &str) {
        self.failed += 1;
        self.show(what);
    }

    fn show(&mut self, what: &str) {
        if self.shown < SHOW_FAILURES {
            eprintln!("qpredund-client: FAIL {what}");
        } else if self.shown == SHOW_FAILURES {
            eprintln!("qpredund-client: (further failures only counted)");
        }
        self.shown += 1;
    }
}

fn print_rtt(label: &str, rtts_us: &mut [f64]) {
    if rtts_us.is_empty() {
        println!("{label} (us): no replies");
        return;
    }
    rtts_us.sort_by(f64::total_cmp);
    let mean = rtts_us.iter().sum::<f64>() / rtts_us.len() as f64;
    println!(
        "{label} (us): p50 {:.1}  p99 {:.1}  max {:.1}  mean {:.1}  (n = {})",
        check::percentile(rtts_us, 50.0),
        check::percentile(rtts_us, 99.0),
        rtts_us[rtts_us.len() - 1],
        mean,
        rtts_us.len()
    );
}

async fn raw_benchmark(client: &Client, o: &Options) -> bool {
    let tol = Tolerance {
        residual: o.tol,
        ..Tolerance::default()
    };
    let mut rng = SplitMix64::new(o.seed);
    let mut tally = Tally::default();
    let mut rtts = Vec::with_capacity(o.requests as usize);
    let mut server_us = Vec::with_capacity(o.requests as usize);
    let total = o.warmup + o.requests;
    for i in 0..total {
        let measured = i >= o.warmup;
        let mut request = check::raw_request(&mut rng, i + 1);
        request.solver = o.solver as i32;
        let started = Instant::now();
        let outcome = client.solve(&request, o.timeout).await;
        let rtt = started.elapsed();
        match outcome {
            Ok(reply) => {
                tally.consecutive_lost = 0;
                match check::check_reply(&request, &reply, tol) {
                    Ok(()) => {
                        if reply.status == qpredund_client::Status::Scaled as i32 {
                            tally.scaled += 1;
                        }
                        tally.ok += 1;
                        if measured {
                            rtts.push(rtt.as_secs_f64() * 1e6);
                            server_us.push(reply.solve_time_us);
                        }
                    }
                    Err(why) => tally.fail(&why),
                }
            }
            Err(e @ (Error::Timeout(_) | Error::NoReply(_) | Error::Transport(_))) => {
                tally.timed_out += u64::from(!matches!(e, Error::Transport(_)));
                tally.fail(&format!("seq {}: {e}", request.seq));
                tally.consecutive_lost += 1;
                if tally.consecutive_lost >= GIVE_UP_AFTER {
                    eprintln!(
                        "qpredund-client: giving up after {GIVE_UP_AFTER} lost requests in a row"
                    );
                    break;
                }
            }
            Err(e) => tally.fail(&format!("seq {}: {e}", request.seq)),
        }
    }
    let sent = tally.ok + tally.failed;
    println!(
        "qpredund-client: raw mode, {} DoF, {} requests (+{} warm-up, seed {}) on {}: {} ok ({} scaled), {} failed ({} without reply), {} not sent",
        check::RAW_DOF,
        o.requests,
        o.warmup,
        o.seed,
        client.prefix(),
        tally.ok,
        tally.scaled,
        tally.failed,
        tally.timed_out,
        total - sent
    );
    print_rtt("round trip", &mut rtts);
    print_rtt("server solve time", &mut server_us);
    tally.failed == 0 && sent == total
}

/// The start configuration: inside the position limits, away from the straight (singular) pose.
fn start_q(info: &RobotInfo) -> Vec<f64> {
    (0..info.dof as usize)
        .map(|i| {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            let (lo, hi) = (info.q_min.get(i).copied(), info.q_max.get(i).copied());
            match (lo, hi) {
                (Some(lo), Some(hi)) if lo.is_finite() && hi.is_finite() => {
                    let mid = 0.5 * (lo + hi);
                    mid + sign * 0.2 * (hi - lo) * 0.5
                }
                _ => sign * 0.4,
            }
        })
        .collect()
}

fn check_info(info: &RobotInfo, robot: &str) -> Result<(), String> {
    let n = info.dof as usize;
    if n == 0 {
        return Err(format!("{robot}: RobotInfo has dof 0"));
    }
    for (name, len) in [
        ("q_min", info.q_min.len()),
        ("q_max", info.q_max.len()),
        ("qdot_max", info.qdot_max.len()),
    ] {
        if len != n {
            return Err(format!(
                "{robot}: RobotInfo.{name} has {len} values, dof is {n}"
            ));
        }
    }
    if info.ee_task_size == 0 {
        return Err(format!("{robot}: RobotInfo has ee_task_size 0"));
    }
    if info.qdot_max.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(format!(
            "{robot}: RobotInfo.qdot_max must be finite and > 0"
        ));
    }
    Ok(())
}

#[allow(clippy::needless_range_loop)] // parallel arrays indexed by joint
async fn control_loop(client: &Client, o: &Options, robot: &str, rate: f64) -> bool {
    let info = match client.info(robot).await {
        Ok(info) => info,
        Err(e) => {
            eprintln!("qpredund-client: FAIL info of {robot}: {e}");
            return false;
        }
    };
    if let Err(why) = check_info(&info, robot) {
        eprintln!("qpredund-client: FAIL {why}");
        return false;
    }
    let n = info.dof as usize;
    let m = info.ee_task_size as usize;
    let period = Duration::from_secs_f64(1.0 / rate);
    let dt = period.as_secs_f64();
    // The scene: one rigid ball in the workspace (a circle for planar robots), and the reference
    // law on the server: points within 1 m are pushed away from it at up to 5 cm/s.
    let obstacle = if m == 2 {
        ball_obstacle("example_branch", &[0.8, 0.5], 0.1)
    } else {
        ball_obstacle("example_branch", &[0.5, 0.0, 0.5], 0.05)
    };
    let references = references_from_obstacles(1.0, 0.05, 0.05, "smoothstep");
    let mut fastest_reference = 0.0f64;
    let mut referenced_points = 0usize;
    let client_id = format!("qpredund-client-{}", std::process::id());
    let mut q = start_q(&info);
    let mut tally = Tally::default();
    let mut late = 0u64;
    let mut rtts = Vec::with_capacity(o.requests as usize);
    let mut worst_limit = 0.0f64;
    let mut answering = String::new(); // SolveResponse.server_id of the latest reply
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    println!(
        "qpredund-client: control loop on {}/robots/{robot}: {n} DoF, ee task {m}, {rate} Hz, {} steps",
        client.prefix(),
        o.requests
    );
    // The circle's clock: it advances by s dt, s the reply's task scale (0 without a command),
    // so a scaled step slows the circle down instead of leaving the arm behind it (issue 11).
    let mut clock = 0.0f64;
    for k in 0..o.requests {
        ticker.tick().await;
        let t = clock;
        // A circle of 5 cm/s in the task's first two rows; zero in the others.
        let w = std::f64::consts::TAU * 0.25;
        let mut ee_velocity = vec![0.0; m];
        ee_velocity[0] = -0.05 * (w * t).sin();
        if m > 1 {
            ee_velocity[1] = 0.05 * (w * t).cos();
        }
        // Velocity bounds that also keep q inside its position limits over one step.
        let mut qdot_min = Vec::with_capacity(n);
        let mut qdot_max = Vec::with_capacity(n);
        for i in 0..n {
            let v = info.qdot_max[i];
            let lo = (-v).max((info.q_min[i] - q[i]) / dt).min(0.0);
            let hi = v.min((info.q_max[i] - q[i]) / dt).max(0.0);
            qdot_min.push(lo);
            qdot_max.push(hi);
        }
        let request = SolveRequest {
            robot: robot.to_string(),
            q: q.clone(),
            obstacles: vec![obstacle.clone()],
            references: Some(references.clone()),
            ee_velocity,
            qdot_min,
            qdot_max,
            client_id: client_id.clone(),
            seq: k + 1,
            solver: o.solver as i32,
            ..Default::default()
        };
        let started = Instant::now();
        let outcome = tokio::time::timeout(period, client.solve(&request, period)).await;
        let rtt = started.elapsed();
        let mut qdot = vec![0.0; n]; // what is commanded unless a good reply came in time
        let mut scale = 0.0f64;
        match outcome {
            Err(_) | Ok(Err(Error::Timeout(_))) => late += 1,
            Ok(Err(e)) => tally.fail(&format!("step {}: {e}", k + 1)),
            Ok(Ok(reply)) => match check::check_reply(&request, &reply, Tolerance::default()) {
                Ok(()) => {
                    if reply.server_id != answering {
                        // The first reply, or another replica took over: say which, once.
                        println!(
                            "qpredund-client: answered by {} from step {}",
                            reply.server_id,
                            k + 1
                        );
                        answering = reply.server_id.clone();
                    }
                    rtts.push(rtt.as_secs_f64() * 1e6);
                    if rtt > period {
                        // tokio's timers fire on a 1 ms wheel, so `timeout(period)` lets a reply
                        // of up to about period + 1 ms through: one that came after the period
                        // is late all the same (the step's command was due at its end).
                        late += 1;
                        continue; // zero commanded: q and the circle's clock stay
                    }
                    tally.ok += 1;
                    if reply.status == qpredund_client::Status::Scaled as i32 {
                        tally.scaled += 1;
                    }
                    scale = reply.task_scale.clamp(0.0, 1.0);
                    referenced_points = reply.references.len();
                    for term in &reply.references {
                        let speed = term.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
                        fastest_reference = fastest_reference.max(speed);
                    }
                    qdot = reply.qdot;
                }
                Err(why) => tally.fail(&format!("step {}: {why}", k + 1)),
            },
        }
        clock += scale * dt;
        for i in 0..n {
            q[i] += qdot[i] * dt;
            let over = (info.q_min[i] - q[i]).max(q[i] - info.q_max[i]);
            worst_limit = worst_limit.max(over);
        }
    }
    println!(
        "qpredund-client: {} steps: {} ok ({} scaled), {} late (zero velocity commanded), {} failed",
        o.requests, tally.ok, tally.scaled, late, tally.failed
    );
    println!(
        "final q: [{}]  worst position-limit overshoot: {:.2e} rad",
        q.iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(", "),
        worst_limit.max(0.0)
    );
    println!(
        "server-side references: {referenced_points} points, fastest |Xd_i| {fastest_reference:.4} m/s \
         (from obstacle {:?})",
        obstacle.id
    );
    print_rtt("round trip", &mut rtts);
    let mut ok = tally.failed == 0;
    if tally.ok > 0 && referenced_points == 0 {
        eprintln!("qpredund-client: FAIL the server reported no server-side references");
        ok = false;
    }
    if late == o.requests {
        eprintln!("qpredund-client: FAIL every reply was late");
        ok = false;
    }
    if worst_limit > 1e-6 {
        eprintln!("qpredund-client: FAIL q left its position limits by {worst_limit:.2e} rad");
        ok = false;
    }
    ok
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> RobotInfo {
        RobotInfo {
            name: "planar3".into(),
            dof: 3,
            joint_names: vec!["j1".into(), "j2".into(), "j3".into()],
            q_min: vec![-2.0, -2.0, -2.0],
            q_max: vec![2.0, 2.0, 2.0],
            qdot_max: vec![1.0, 1.0, 1.0],
            control_points: vec!["link2".into(), "ee".into()],
            ee_task_size: 2,
            ee_point: "ee".into(),
            ..Default::default()
        }
    }

    #[test]
    fn continuous_joints_start_bent_without_limits() {
        let mut continuous = info();
        continuous.continuous = vec![true, false, true];
        continuous.q_min = vec![f64::NEG_INFINITY, -2.0, f64::NEG_INFINITY];
        continuous.q_max = vec![f64::INFINITY, 2.0, f64::INFINITY];
        assert_eq!(start_q(&continuous), vec![0.4, -0.4, 0.4]);
    }

    #[test]
    fn start_inside_limits_and_bent() {
        let q = start_q(&info());
        assert_eq!(q, vec![0.4, -0.4, 0.4]);
        let mut unbounded = info();
        unbounded.q_min = vec![f64::NEG_INFINITY; 3];
        unbounded.q_max = vec![f64::INFINITY; 3];
        assert_eq!(start_q(&unbounded), vec![0.4, -0.4, 0.4]);
    }

    #[test]
    fn info_is_checked() {
        assert!(check_info(&info(), "p").is_ok());
        let mut bad = info();
        bad.q_max.pop();
        assert!(check_info(&bad, "p").unwrap_err().contains("q_max"));
        let mut bad = info();
        bad.dof = 0;
        assert!(check_info(&bad, "p").is_err());
        let mut bad = info();
        bad.qdot_max[1] = 0.0;
        assert!(check_info(&bad, "p").unwrap_err().contains("qdot_max"));
        let mut bad = info();
        bad.ee_task_size = 0;
        assert!(check_info(&bad, "p").is_err());
    }
}
