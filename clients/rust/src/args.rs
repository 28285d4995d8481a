//! The command line of `qpredund-client`, parsed by hand to keep the dependency set lean.

use std::path::PathBuf;
use std::time::Duration;

use crate::{Mode, Solver};

pub const USAGE: &str = "\
usage: qpredund-client --connect ENDPOINT --requests N [options]

Sends N raw-mode 7-DoF requests built from seeded random Jacobians, checks every reply and prints
the p50/p99/max round trip in microseconds. With --robot NAME --rate HZ it runs a control loop of
N steps in model mode against the served robot instead, commanding zero velocity when a reply is
late. Exits 0 when every reply passed, 1 on any failure or timeout, 2 on a usage error.

options:
  --connect ENDPOINT     Zenoh endpoint of the server, e.g. tcp/127.0.0.1:7447 (repeatable)
  --zenoh-config FILE    Zenoh JSON5 configuration (TLS, user/password); --connect overrides its endpoints
  --mode client|peer     Zenoh mode of this client (default client; the config file's with --zenoh-config)
  --prefix PREFIX        key prefix of the service (default qpredund)
  --requests N           number of requests (control-loop steps with --robot)
  --robot NAME           model mode: control loop against this served robot (needs --rate)
  --rate HZ              control-loop rate (needs --robot)
  --seed S               seed of the random requests (default 1)
  --timeout-ms T         timeout of one request, ms (default 1000; the control loop uses 1/rate)
  --warmup W             unmeasured requests before the measured ones (default 5)
  --tol X                largest |J_n qd - s Xd_n| accepted, m/s (default 1e-3)
  --solver NAME          daqp|proxsuite|osqp (default: the server's, DAQP unless configured)
  -h, --help             this text
";

/// What the command line asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    Help,
    Run(Options),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub connect: Vec<String>,
    pub zenoh_config: Option<PathBuf>,
    pub mode: Option<Mode>,
    pub prefix: String,
    pub requests: u64,
    pub robot: Option<String>,
    pub rate: Option<f64>,
    pub seed: u64,
    pub timeout: Duration,
    pub warmup: u64,
    pub tol: f64,
    /// The QP solver asked for (`Unspecified`: the server's default).
    pub solver: Solver,
}

/// Largest number of requests of one run (a bounded loop).
pub const MAX_REQUESTS: u64 = 10_000_000;
/// Largest control-loop rate, Hz.
pub const MAX_RATE: f64 = 10_000.0;

/// Parses the arguments after the program name.
pub fn parse<I, S>(args: I) -> Result<Command, String>
where
    I: IntoIterator<Item = S>,
    S: AsRef<str>,
{
    let mut connect = Vec::new();
    let mut zenoh_config = None;
    let mut mode = None;
    let mut prefix = None;
    let mut requests = None;
    let mut robot = None;
    let mut rate = None;
    let mut seed = None;
    let mut timeout_ms = None;
    let mut warmup = None;
    let mut tol = None;
    let mut solver = None;

    let args: Vec<String> = args.into_iter().map(|a| a.as_ref().to_string()).collect();
    if args.iter().any(|a| a == "-h" || a == "--help") {
        return Ok(Command::Help);
    }
    let mut it = args.into_iter();
    while let Some(arg) = it.next() {
        let (flag, inline) = match arg.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => (arg.clone(), None),
        };
        if !flag.starts_with("--") {
            return Err(format!("unexpected argument {arg:?}"));
        }
        let known = [
            "--connect",
            "--zenoh-config",
            "--mode",
            "--prefix",
            "--requests",
            "--robot",
            "--rate",
            "--seed",
            "--timeout-ms",
            "--warmup",
            "--tol",
            "--solver",
        ];
        if !known.contains(&flag.as_str()) {
            return Err(format!("unknown option {flag}"));
        }
        let value = match inline {
            Some(v) => v,
            None => it.next().ok_or_else(|| format!("{flag} needs a value"))?,
        };
        fn once<T>(slot: &mut Option<T>, flag: &str, v: T) -> Result<(), String> {
            if slot.is_some() {
                return Err(format!("{flag} given twice"));
            }
            *slot = Some(v);
            Ok(())
        }
        match flag.as_str() {
            "--connect" => {
                if value.is_empty() {
                    return Err("--connect: empty endpoint".into());
                }
                connect.push(value)
            }
            "--zenoh-config" => once(&mut zenoh_config, &flag, PathBuf::from(value))?,
            "--mode" => once(
                &mut mode,
                &flag,
                value.parse::<Mode>().map_err(|e| format!("--mode: {e}"))?,
            )?,
            "--prefix" => once(&mut prefix, &flag, value)?,
            "--requests" => once(&mut requests, &flag, int(&flag, &value)?)?,
            "--robot" => once(&mut robot, &flag, value)?,
            "--rate" => once(&mut rate, &flag, float(&flag, &value)?)?,
            "--seed" => once(&mut seed, &flag, int(&flag, &value)?)?,
            "--timeout-ms" => once(&mut timeout_ms, &flag, int(&flag, &value)?)?,
            "--warmup" => once(&mut warmup, &flag, int(&flag, &value)?)?,
            "--tol" => once(&mut tol, &flag, float(&flag, &value)?)?,
            "--solver" => once(&mut solver, &flag, solver_named(&value)?)?,
            _ => unreachable!(),
        }
    }

    if connect.is_empty() && zenoh_config.is_none() {
        return Err("--connect ENDPOINT (or --zenoh-config FILE) is required".into());
    }
    let requests = requests.ok_or("--requests N is required")?;
    if requests == 0 || requests > MAX_REQUESTS {
        return Err(format!(
            "--requests: {requests} is not in 1..={MAX_REQUESTS}"
        ));
    }
    if let Some(r) = &robot {
        crate::validate_robot(r).map_err(|e| format!("--robot: {e}"))?;
    }
    match (&robot, rate) {
        (Some(_), None) => return Err("--robot needs --rate HZ (the control-loop rate)".into()),
        (None, Some(_)) => {
            return Err("--rate needs --robot NAME (it paces the control loop)".into())
        }
        _ => {}
    }
    if let Some(r) = rate {
        if !(r.is_finite() && r > 0.0 && r <= MAX_RATE) {
            return Err(format!("--rate: {r} is not in (0, {MAX_RATE}] Hz"));
        }
    }
    let timeout_ms = timeout_ms.unwrap_or(1000);
    if timeout_ms == 0 || timeout_ms > 600_000 {
        return Err(format!("--timeout-ms: {timeout_ms} is not in 1..=600000"));
    }
    let warmup = warmup.unwrap_or(5);
    if warmup > 10_000 {
        return Err(format!("--warmup: {warmup} is more than 10000"));
    }
    let tol = tol.unwrap_or(1e-3);
    if !(tol.is_finite() && tol > 0.0) {
        return Err(format!("--tol: {tol} must be finite and > 0"));
    }
    let prefix = prefix.unwrap_or_else(|| crate::DEFAULT_PREFIX.to_string());
    crate::validate_prefix(&prefix).map_err(|e| format!("--prefix: {e}"))?;
    Ok(Command::Run(Options {
        connect,
        zenoh_config,
        mode,
        prefix,
        requests,
        robot,
        rate,
        seed: seed.unwrap_or(1),
        timeout: Duration::from_millis(timeout_ms),
        warmup,
        tol,
        solver: solver.unwrap_or(Solver::Unspecified),
    }))
}

/// `daqp`, `proxsuite` or `osqp` (the proto's `SOLVER_*` names, lower case, without the prefix).
fn solver_named(v: &str) -> Result<Solver, String> {
    match v {
        "daqp" => Ok(Solver::Daqp),
        "proxsuite" => Ok(Solver::Proxsuite),
        "osqp" => Ok(Solver::Osqp),
        _ => Err(format!("--solver: {v:?} is not one of daqp, proxsuite, osqp")),
    }
}

fn int(flag: &str, v: &str) -> Result<u64, String> {
    v.parse::<u64>()
        .map_err(|_| format!("{flag}: {v:?} is not a non-negative integer"))
}

fn float(flag: &str, v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .map_err(|_| format!("{flag}: {v:?} is not a number"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(args: &[&str]) -> Options {
        match parse(args) {
            Ok(Command::Run(o)) => o,
            other => panic!("{args:?}: {other:?}"),
        }
    }

    fn err(args: &[&str]) -> String {
        match parse(args) {
            Err(e) => e,
            ok => panic!("{args:?} should fail, got {ok:?}"),
        }
    }

    #[test]
    fn defaults() {
        let o = run(&["--connect", "tcp/127.0.0.1:7447", "--requests", "10"]);
        assert_eq!(o.connect, vec!["tcp/127.0.0.1:7447"]);
        assert_eq!(o.requests, 10);
        assert_eq!(o.prefix, "qpredund");
        assert_eq!(o.robot, None);
        assert_eq!(o.rate, None);
        assert_eq!(o.seed, 1);
        assert_eq!(o.timeout, Duration::from_millis(1000));
        assert_eq!(o.warmup, 5);
        assert_eq!(o.mode, None);
        assert_eq!(o.solver, Solver::Unspecified);
    }

    #[test]
    fn every_option() {
        let o = run(&[
            "--connect=tcp/127.0.0.1:1",
            "--connect",
            "tcp/127.0.0.1:2",
            "--requests",
            "3",
            "--robot",
            "planar3",
            "--rate",
            "250.5",
            "--seed",
            "42",
            "--timeout-ms",
            "20",
            "--prefix",
            "lab/qp",
            "--mode",
            "peer",
            "--warmup",
            "0",
            "--tol",
            "1e-6",
            "--zenoh-config",
            "z.json5",
            "--solver",
            "daqp",
        ]);
        assert_eq!(o.connect, vec!["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"]);
        assert_eq!(o.robot.as_deref(), Some("planar3"));
        assert_eq!(o.rate, Some(250.5));
        assert_eq!(o.seed, 42);
        assert_eq!(o.timeout, Duration::from_millis(20));
        assert_eq!(o.prefix, "lab/qp");
        assert_eq!(o.mode, Some(Mode::Peer));
        assert_eq!(o.warmup, 0);
        assert_eq!(o.tol, 1e-6);
        assert_eq!(o.zenoh_config, Some(PathBuf::from("z.json5")));
        assert_eq!(o.solver, Solver::Daqp);
        for (name, solver) in [("proxsuite", Solver::Proxsuite), ("osqp", Solver::Osqp)] {
            let o = run(&["--connect", "tcp/127.0.0.1:1", "--requests", "1", "--solver", name]);
            assert_eq!(o.solver, solver);
        }
        assert!(err(&["--connect", "a", "--requests", "1", "--solver", "gurobi"])
            .contains("--solver"));
        // A config file alone is enough to find the server.
        let o = run(&["--zenoh-config", "z.json5", "--requests", "1"]);
        assert!(o.connect.is_empty());
    }

    #[test]
    fn help() {
        assert_eq!(parse(["--help"]), Ok(Command::Help));
        assert_eq!(parse(["--requests", "x", "-h"]), Ok(Command::Help));
        assert!(USAGE.contains("--connect ENDPOINT"));
    }

    #[test]
    fn rejected() {
        let c = ["--connect", "tcp/127.0.0.1:7447"];
        let with = |extra: &[&'static str]| -> Vec<&'static str> {
            c.iter().copied().chain(extra.iter().copied()).collect()
        };
        assert!(err(&["--requests", "1"]).contains("--connect"));
        assert!(err(&c).contains("--requests N is required"));
        assert!(err(&with(&["--requests", "0"])).contains("--requests"));
        assert!(err(&with(&["--requests", "-3"])).contains("not a non-negative integer"));
        assert!(err(&with(&["--requests", "ten"])).contains("not a non-negative integer"));
        assert!(err(&with(&["--requests", "99999999999"])).contains("--requests"));
        assert!(err(&with(&["--requests"])).contains("needs a value"));
        assert!(err(&with(&["--requests", "1", "--requests", "2"])).contains("given twice"));
        assert!(err(&with(&["--requests", "1", "--bogus", "2"])).contains("unknown option --bogus"));
        assert!(err(&with(&["--requests", "1", "stray"])).contains("unexpected argument"));
        assert!(err(&with(&["--requests", "1", "--robot", "planar3"])).contains("needs --rate"));
        assert!(err(&with(&["--requests", "1", "--rate", "100"])).contains("needs --robot"));
        for bad_rate in ["0", "-5", "nan", "inf", "1e9", "fast"] {
            let e = err(&with(&[
                "--requests",
                "1",
                "--robot",
                "p",
                "--rate",
                bad_rate,
            ]));
            assert!(e.contains("--rate"), "{bad_rate}: {e}");
        }
        assert!(err(&with(&[
            "--requests",
            "1",
            "--robot",
            "a/b",
            "--rate",
            "10"
        ]))
        .contains("--robot"));
        assert!(
            err(&with(&["--requests", "1", "--robot", "*", "--rate", "10"])).contains("--robot")
        );
        assert!(err(&with(&["--requests", "1", "--timeout-ms", "0"])).contains("--timeout-ms"));
        assert!(err(&with(&["--requests", "1", "--seed", "-1"])).contains("--seed"));
        assert!(err(&with(&["--requests", "1", "--mode", "router"])).contains("--mode"));
        assert!(err(&with(&["--requests", "1", "--prefix", "q/*"])).contains("--prefix"));
        assert!(err(&with(&["--requests", "1", "--tol", "0"])).contains("--tol"));
        assert!(err(&with(&["--requests", "1", "--warmup", "100000"])).contains("--warmup"));
        assert!(err(&["--connect", "", "--requests", "1"]).contains("empty endpoint"));
    }
}
