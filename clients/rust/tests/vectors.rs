//! The wire test vectors of `tests/vectors/` (written by `tools/make_vectors.py` from the Python
//! generated code): every binary decodes to the fields of its JSON twin and encodes back to the
//! same bytes.

use std::path::PathBuf;

use prost::Message;
use qpredund_client::pb::{
    Matrix, Method, RobotInfo, SolveRequest, SolveResponse, Solver, Status, Term,
};
use serde_json::{json, Map, Value};

// Read at run time (cargo sets it when it runs a test): `env!` would bake in the path of the clone
// the test was compiled in, which a target folder shared across clones may outlive.
fn dir() -> PathBuf {
    let manifest_dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    PathBuf::from(manifest_dir).join("../../tests/vectors")
}

fn bin(name: &str) -> Vec<u8> {
    let path = dir().join(format!("{name}.bin"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn json_file(name: &str) -> Value {
    let path = dir().join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

// --- The message as protobuf's JSON mapping (json_format.MessageToDict, proto field names):
// --- default values left out, 64-bit integers as strings, enums by name.

struct Obj(Map<String, Value>);

impl Obj {
    fn new() -> Self {
        Obj(Map::new())
    }
    fn str(mut self, k: &str, v: &str) -> Self {
        if !v.is_empty() {
            self.0.insert(k.into(), json!(v));
        }
        self
    }
    fn f64(mut self, k: &str, v: f64) -> Self {
        if v != 0.0 {
            self.0.insert(k.into(), json!(v));
        }
        self
    }
    fn u32(mut self, k: &str, v: u32) -> Self {
        if v != 0 {
            self.0.insert(k.into(), json!(v));
        }
        self
    }
    fn u64(mut self, k: &str, v: u64) -> Self {
        if v != 0 {
            self.0.insert(k.into(), json!(v.to_string()));
        }
        self
    }
    fn bool(mut self, k: &str, v: bool) -> Self {
        if v {
            self.0.insert(k.into(), json!(true));
        }
        self
    }
    fn enm(mut self, k: &str, v: i32, name: Option<&str>) -> Self {
        if v != 0 {
            self.0
                .insert(k.into(), name.map(|n| json!(n)).unwrap_or(json!(v)));
        }
        self
    }
    fn list<T: Into<Value> + Clone>(mut self, k: &str, v: &[T]) -> Self {
        if !v.is_empty() {
            self.0.insert(
                k.into(),
                Value::Array(v.iter().cloned().map(Into::into).collect()),
            );
        }
        self
    }
    /// Doubles as protobuf's JSON mapping writes them: infinities as "Infinity"/"-Infinity".
    fn floats(mut self, k: &str, v: &[f64]) -> Self {
        if !v.is_empty() {
            let as_json = |x: &f64| match *x {
                x if x == f64::INFINITY => json!("Infinity"),
                x if x == f64::NEG_INFINITY => json!("-Infinity"),
                x => json!(x),
            };
            self.0
                .insert(k.into(), Value::Array(v.iter().map(as_json).collect()));
        }
        self
    }
    fn msg(mut self, k: &str, v: Option<Value>) -> Self {
        if let Some(v) = v {
            self.0.insert(k.into(), v);
        }
        self
    }
    fn done(self) -> Value {
        Value::Object(self.0)
    }
}

fn matrix_json(m: &Matrix) -> Value {
    Obj::new()
        .u32("rows", m.rows)
        .u32("cols", m.cols)
        .list("data", &m.data)
        .done()
}

fn term_json(t: &Term) -> Value {
    Obj::new()
        .str("point", &t.point)
        .msg("jacobian", t.jacobian.as_ref().map(matrix_json))
        .list("velocity", &t.velocity)
        .f64("weight", t.weight)
        .done()
}

fn request_json(r: &SolveRequest) -> Value {
    Obj::new()
        .str("robot", &r.robot)
        .list("q", &r.q)
        .list("terms", &r.terms.iter().map(term_json).collect::<Vec<_>>())
        .msg("ee_jacobian", r.ee_jacobian.as_ref().map(matrix_json))
        .list("ee_velocity", &r.ee_velocity)
        .list("qdot_min", &r.qdot_min)
        .list("qdot_max", &r.qdot_max)
        .enm(
            "method",
            r.method,
            Method::try_from(r.method).ok().map(|m| m.as_str_name()),
        )
        .enm(
            "solver",
            r.solver,
            Solver::try_from(r.solver).ok().map(|s| s.as_str_name()),
        )
        .bool("strict", r.strict)
        .bool("cross_check", r.cross_check)
        .f64("ee_weight", r.ee_weight)
        .str("client_id", &r.client_id)
        .u64("seq", r.seq)
        .done()
}

fn response_json(r: &SolveResponse) -> Value {
    Obj::new()
        .list("qdot", &r.qdot)
        .enm(
            "status",
            r.status,
            Status::try_from(r.status).ok().map(|s| s.as_str_name()),
        )
        .str("message", &r.message)
        .f64("task_scale", r.task_scale)
        .f64("ee_residual", r.ee_residual)
        .f64("cost", r.cost)
        .f64("solve_time_us", r.solve_time_us)
        .f64("cross_check_max_diff", r.cross_check_max_diff)
        .list("active_bounds", &r.active_bounds)
        .u64("seq", r.seq)
        .done()
}

fn info_json(r: &RobotInfo) -> Value {
    Obj::new()
        .str("name", &r.name)
        .u32("dof", r.dof)
        .list("joint_names", &r.joint_names)
        .floats("q_min", &r.q_min)
        .floats("q_max", &r.q_max)
        .list("qdot_max", &r.qdot_max)
        .list("control_points", &r.control_points)
        .u32("ee_task_size", r.ee_task_size)
        .str("ee_point", &r.ee_point)
        .list("continuous", &r.continuous)
        .list(
            "locked_joints",
            &r.locked_joints
                .iter()
                .map(|j| {
                    Obj::new()
                        .str("name", &j.name)
                        .f64("position", j.position)
                        .done()
                })
                .collect::<Vec<_>>(),
        )
        .list("segments", &r.segments)
        .done()
}

/// Equal JSON values; numbers within a few ulps (JSON text round-trips through two parsers). The
/// byte-for-byte re-encoding checks the exact values.
fn same(a: &Value, b: &Value, path: &str) -> Result<(), String> {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            if x == y || (x - y).abs() <= 4.0 * f64::EPSILON * x.abs().max(y.abs()) {
                Ok(())
            } else {
                Err(format!("{path}: {x} != {y}"))
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                return Err(format!("{path}: {} items != {}", x.len(), y.len()));
            }
            x.iter()
                .zip(y)
                .enumerate()
                .try_for_each(|(i, (x, y))| same(x, y, &format!("{path}[{i}]")))
        }
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter()
                .try_for_each(|k| match (x.get(k), y.get(k)) {
                    (Some(x), Some(y)) => same(x, y, &format!("{path}.{k}")),
                    (Some(_), None) => Err(format!("{path}.{k}: only in the Rust decoding")),
                    _ => Err(format!("{path}.{k}: only in the Python JSON")),
                })
        }
        _ if a == b => Ok(()),
        _ => Err(format!("{path}: {a} != {b}")),
    }
}

fn round_trip<M: Message + Default>(name: &str, to_json: fn(&M) -> Value) -> M {
    let bytes = bin(name);
    let message = M::decode(bytes.as_slice()).unwrap_or_else(|e| panic!("{name}: {e}"));
    if let Err(why) = same(&to_json(&message), &json_file(name), name) {
        panic!("{name}: the Rust decoding differs from the Python JSON: {why}");
    }
    assert_eq!(
        message.encode_to_vec(),
        bytes,
        "{name}: re-encoding differs"
    );
    message
}

#[test]
fn every_indexed_vector_round_trips() {
    let index = json_file("index");
    let entries = index.as_array().expect("index.json is a list");
    assert!(entries.len() >= 6, "too few vectors: {}", entries.len());
    for entry in entries {
        let name = entry["name"].as_str().unwrap();
        match entry["type"].as_str().unwrap() {
            "qpredund.v1.SolveRequest" => drop(round_trip(name, request_json)),
            "qpredund.v1.SolveResponse" => drop(round_trip(name, response_json)),
            "qpredund.v1.RobotInfo" => drop(round_trip(name, info_json)),
            other => panic!("{name}: unknown type {other}"),
        }
    }
}

#[test]
fn raw_request_fields() {
    let r: SolveRequest = round_trip("solve_request_raw", request_json);
    assert!(r.robot.is_empty(), "raw mode");
    let j = r.ee_jacobian.as_ref().unwrap();
    assert_eq!((j.rows, j.cols, j.data.len()), (6, 7, 42));
    assert_eq!(r.ee_velocity, vec![0.1, -0.05, 0.02, 0.0, 0.3, -0.25]);
    assert_eq!(r.terms.len(), 2);
    assert_eq!(r.terms[0].point, "link3");
    assert_eq!(r.terms[0].velocity, vec![0.01, -0.02, 0.03]);
    assert_eq!(r.terms[0].weight, 0.5);
    assert_eq!(r.terms[1].jacobian.as_ref().unwrap().rows, 3);
    assert_eq!(r.qdot_min, vec![-1.5, -1.5, -2.0, -2.0, -2.5, -2.5, -3.0]);
    assert_eq!(r.qdot_max, vec![1.5, 1.5, 2.0, 2.0, 2.5, 2.5, 3.0]);
    assert_eq!(r.method(), Method::Qp);
    assert_eq!(r.solver(), Solver::Proxsuite);
    assert!(r.cross_check && !r.strict);
    assert_eq!(r.ee_weight, 1.0);
    assert_eq!(r.client_id, "rust-vectors");
    assert_eq!(r.seq, 42);
}

#[test]
fn model_request_fields() {
    let r: SolveRequest = round_trip("solve_request_model", request_json);
    assert_eq!(r.robot, "planar3");
    assert_eq!(r.q, vec![0.3, -0.7, 1.2]);
    assert!(r.ee_jacobian.is_none());
    assert_eq!(r.terms.len(), 1);
    assert_eq!(r.terms[0].point, "link2");
    assert!(r.terms[0].jacobian.is_none(), "model mode: no jacobian");
    assert_eq!(r.method(), Method::ClosedForm);
    assert_eq!(r.solver(), Solver::Unspecified);
    assert!(r.strict);
    assert_eq!(r.seq, u64::MAX);
}

#[test]
fn rust_encodes_the_same_bytes_as_python() {
    // Built here from scratch, not decoded: the encoder alone must give Python's bytes.
    let minimal = SolveRequest {
        ee_jacobian: Some(Matrix {
            rows: 3,
            cols: 7,
            data: (0..21).map(|i| f64::from(i + 1) / 8.0).collect(),
        }),
        ee_velocity: vec![0.1, 0.2, 0.3],
        seq: 1,
        ..Default::default()
    };
    assert_eq!(minimal.encode_to_vec(), bin("solve_request_minimal"));
    assert_eq!(
        SolveRequest::default().encode_to_vec(),
        bin("solve_request_empty")
    );
    assert!(bin("solve_request_empty").is_empty());
    let invalid = SolveResponse {
        status: Status::InvalidRequest as i32,
        message: "ee_jacobian: rows*cols = 42 but data has 41 values (ünïcode ok)".into(),
        seq: 9,
        ..Default::default()
    };
    assert_eq!(invalid.encode_to_vec(), bin("solve_response_invalid"));
}

#[test]
fn responses_and_info_fields() {
    let ok: SolveResponse = round_trip("solve_response_ok", response_json);
    assert_eq!(ok.status(), Status::Ok);
    assert_eq!(ok.qdot.len(), 7);
    assert_eq!(ok.qdot[3], -1.25e-3);
    assert_eq!(ok.active_bounds, vec![4, 5]);
    assert_eq!((ok.task_scale, ok.solve_time_us, ok.seq), (1.0, 87.5, 42));
    let scaled: SolveResponse = round_trip("solve_response_scaled", response_json);
    assert_eq!(scaled.status(), Status::Scaled);
    assert_eq!(scaled.task_scale, 0.62);
    assert!(scaled.message.contains("scaled"));
    let invalid: SolveResponse = round_trip("solve_response_invalid", response_json);
    assert_eq!(invalid.status(), Status::InvalidRequest);
    assert!(invalid.qdot.is_empty());
    assert!(invalid.message.starts_with("ee_jacobian:") && invalid.message.contains('ü'));
    let info: RobotInfo = round_trip("robot_info_planar3", info_json);
    assert_eq!(info.dof, 3);
    assert_eq!(info.joint_names, vec!["joint1", "joint2", "joint3"]);
    assert_eq!(info.control_points.last().map(String::as_str), Some("ee"));
    assert_eq!((info.ee_task_size, info.ee_point.as_str()), (2, "ee"));
    assert_eq!(info.qdot_max, vec![1.0, 1.5, 2.0]);
    assert!(info.continuous.is_empty() && info.locked_joints.is_empty());
}

#[test]
fn robot_info_with_continuous_and_locked_joints() {
    let info: RobotInfo = round_trip("robot_info_continuous", info_json);
    assert_eq!(info.continuous, vec![true, false, true]);
    assert_eq!(info.q_min[0], f64::NEG_INFINITY);
    assert_eq!(info.q_max[2], f64::INFINITY);
    assert_eq!(info.q_min[1], -1.5);
    let locked: Vec<(&str, f64)> = info
        .locked_joints
        .iter()
        .map(|j| (j.name.as_str(), j.position))
        .collect();
    assert_eq!(locked, vec![("finger1", 0.04), ("finger2", 0.5)]);
    assert_eq!(info.segments, vec!["link_1", "link_2", "link_3"]);
}
