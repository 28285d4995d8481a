//! The client against a Zenoh queryable of this test's own on a free loopback port (scouting off):
//! replies, error replies, undecodable replies, no reply, timeouts and the one retry.

use std::net::TcpListener;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use prost::Message;
use qpredund_client::{Client, Error, Matrix, RobotInfo, SolveRequest, SolveResponse, Status};
use zenoh::query::Query;
use zenoh::Wait;

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Server {
    _session: zenoh::Session,
    slow_queries: Arc<AtomicUsize>,
    _held: Arc<Mutex<Vec<Query>>>,
    endpoint: String,
}

async fn server(prefix: &str) -> Server {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"peer\"").unwrap();
    config
        .insert_json5("listen/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let session = zenoh::open(config).await.unwrap();

    // Raw mode: echo seq, qdot = zeros of the Jacobian's width.
    let q = session
        .declare_queryable(format!("{prefix}/solve"))
        .complete(true)
        .callback(|query| {
            let bytes = query
                .payload()
                .map(|p| p.to_bytes().into_owned())
                .unwrap_or_default();
            match SolveRequest::decode(bytes.as_slice()) {
                Ok(req) => {
                    let cols = req.ee_jacobian.as_ref().map(|j| j.cols).unwrap_or(0) as usize;
                    let rep = SolveResponse {
                        qdot: vec![0.0; cols],
                        status: Status::Ok as i32,
                        task_scale: 1.0,
                        seq: req.seq,
                        ..Default::default()
                    };
                    query
                        .reply(query.key_expr().clone(), rep.encode_to_vec())
                        .wait()
                        .unwrap();
                }
                Err(e) => {
                    let rep = SolveResponse {
                        status: Status::InvalidRequest as i32,
                        message: format!("payload: {e}"),
                        ..Default::default()
                    };
                    query.reply_err(rep.encode_to_vec()).wait().unwrap();
                }
            }
        })
        .await
        .unwrap();
    std::mem::forget(q); // lives as long as the session
    let bad = session
        .declare_queryable(format!("{prefix}/robots/bad/solve"))
        .callback(|query| {
            let rep = SolveResponse {
                status: Status::InvalidRequest as i32,
                message: "q: has 2 values, expected 3".into(),
                seq: 5,
                ..Default::default()
            };
            query.reply_err(rep.encode_to_vec()).wait().unwrap();
        })
        .await
        .unwrap();
    std::mem::forget(bad);
    let text = session
        .declare_queryable(format!("{prefix}/robots/text/solve"))
        .callback(|query| query.reply_err("boom").wait().unwrap())
        .await
        .unwrap();
    std::mem::forget(text);
    let garbage = session
        .declare_queryable(format!("{prefix}/robots/garbage/solve"))
        .callback(|query| {
            query
                .reply(query.key_expr().clone(), vec![0xffu8])
                .wait()
                .unwrap()
        })
        .await
        .unwrap();
    std::mem::forget(garbage);
    let info = session
        .declare_queryable(format!("{prefix}/robots/arm/info"))
        .callback(|query| {
            let info = RobotInfo {
                name: "arm".into(),
                dof: 3,
                ee_task_size: 2,
                ..Default::default()
            };
            query
                .reply(query.key_expr().clone(), info.encode_to_vec())
                .wait()
                .unwrap();
        })
        .await
        .unwrap();
    std::mem::forget(info);
    // Never answers: holds every query (dropping one would finalise it, which is "no reply").
    let slow_queries = Arc::new(AtomicUsize::new(0));
    let held = Arc::new(Mutex::new(Vec::new()));
    let (count, keep) = (slow_queries.clone(), held.clone());
    let slow = session
        .declare_queryable(format!("{prefix}/robots/slow/solve"))
        .callback(move |query| {
            count.fetch_add(1, Ordering::SeqCst);
            keep.lock().unwrap().push(query);
        })
        .await
        .unwrap();
    std::mem::forget(slow);
    Server {
        _session: session,
        slow_queries,
        _held: held,
        endpoint,
    }
}

fn request(robot: &str, seq: u64) -> SolveRequest {
    SolveRequest {
        robot: robot.into(),
        ee_jacobian: Some(Matrix {
            rows: 1,
            cols: 7,
            data: vec![1.0; 7],
        }),
        ee_velocity: vec![0.1],
        seq,
        ..Default::default()
    }
}

async fn client_for(server: &Server, prefix: &str, retry: bool) -> Client {
    // Bounded: the server's listener is up once zenoh::open returned, but allow a few tries.
    let mut last = None;
    for _ in 0..20 {
        match Client::builder()
            .connect(&server.endpoint)
            .prefix(prefix)
            .retry(retry)
            .build()
            .await
        {
            Ok(c) => return c,
            Err(e) => last = Some(e),
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("cannot connect to {}: {last:?}", server.endpoint);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replies_errors_and_timeouts() {
    let server = server("t").await;
    let client = client_for(&server, "t", true).await;
    let t = Duration::from_millis(300);

    let rep = client.solve(&request("", 77), t).await.unwrap();
    assert_eq!((rep.seq, rep.status(), rep.qdot.len()), (77, Status::Ok, 7));

    let info = client.info("arm").await.unwrap();
    assert_eq!(
        (info.name.as_str(), info.dof, info.ee_task_size),
        ("arm", 3, 2)
    );

    match client.solve(&request("bad", 1), t).await {
        Err(Error::ErrorReply { message, status }) => {
            assert_eq!(message, "q: has 2 values, expected 3");
            assert_eq!(status, Some(Status::InvalidRequest));
        }
        other => panic!("expected an error reply, got {other:?}"),
    }
    match client.solve(&request("text", 1), t).await {
        Err(Error::ErrorReply {
            message,
            status: None,
        }) => assert_eq!(message, "boom"),
        other => panic!("expected a text error reply, got {other:?}"),
    }
    assert!(matches!(
        client.solve(&request("garbage", 1), t).await,
        Err(Error::Decode(_))
    ));

    // Nothing serves the key: no reply, quickly (the one retry included).
    let started = Instant::now();
    match client.solve(&request("nobody", 1), t).await {
        Err(Error::NoReply(key)) => assert_eq!(key, "t/robots/nobody/solve"),
        other => panic!("expected no reply, got {other:?}"),
    }
    assert!(
        started.elapsed() < t,
        "no reply took {:?}",
        started.elapsed()
    );
    assert!(matches!(
        client.info("nobody").await,
        Err(Error::NoReply(_))
    ));

    // A server that never answers: a timeout, after one retry.
    let started = Instant::now();
    let outcome = client.solve(&request("slow", 1), t).await;
    let elapsed = started.elapsed();
    assert_eq!(outcome, Err(Error::Timeout(t)));
    assert!(
        elapsed >= 2 * t && elapsed < 2 * t + Duration::from_secs(1),
        "{elapsed:?}"
    );
    assert_eq!(
        server.slow_queries.load(Ordering::SeqCst),
        2,
        "one query and one retry"
    );

    // Bad names never reach the network.
    assert!(matches!(
        client.solve(&request("a/b", 1), t).await,
        Err(Error::Config(_))
    ));
    assert!(matches!(client.info("*").await, Err(Error::Config(_))));
    client.close().await.unwrap();

    // Without retry: one query, one timeout.
    let client = client_for(&server, "t", false).await;
    let started = Instant::now();
    assert_eq!(
        client.solve(&request("slow", 2), t).await,
        Err(Error::Timeout(t))
    );
    assert!(started.elapsed() < 2 * t);
    assert_eq!(server.slow_queries.load(Ordering::SeqCst), 3);
    client.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unreachable_endpoint_is_a_transport_error() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()); // nothing listens there
    match Client::builder().connect(endpoint).build().await {
        Err(Error::Transport(_)) => {}
        Err(other) => panic!("expected a transport error, got {other}"),
        Ok(_) => panic!("expected a transport error, got a client"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_requests_are_matched_by_seq() {
    let server = server("c").await;
    let client = Arc::new(client_for(&server, "c", true).await);
    let mut tasks = Vec::new();
    for seq in 1..=64u64 {
        let client = client.clone();
        tasks.push(tokio::spawn(async move {
            client
                .solve(&request("", seq), Duration::from_secs(2))
                .await
                .map(|r| (seq, r.seq))
        }));
    }
    for task in tasks {
        let (sent, got) = task.await.unwrap().unwrap();
        assert_eq!(sent, got);
    }
}
