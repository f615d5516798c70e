//! What one TCP connection may cost the server, checked over raw sockets as a slow or
//! greedy client would behave: the connection limit, the header read timeout (which
//! also closes idle keep-alive connections), and the body read timeout. Long responses
//! (a slow solve, an event stream) must not be cut by the header timeout.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use std::time::Duration;

use serde_json::{Value, json};
use server_support::{PATIENCE, TestServer, large_problem, test_config};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::{Instant, timeout};

/// Reads until the server closes the connection, or `PATIENCE` passes (then panics);
/// returns what it sent.
async fn read_until_closed(stream: &mut TcpStream) -> String {
    let mut received = Vec::new();
    let outcome = timeout(PATIENCE, async {
        let mut buffer = [0u8; 4096];
        loop {
            match stream.read(&mut buffer).await {
                Ok(0) | Err(_) => return,
                Ok(read) => received.extend_from_slice(&buffer[..read]),
            }
        }
    })
    .await;
    assert!(outcome.is_ok(), "the server closes the connection");
    String::from_utf8_lossy(&received).into_owned()
}

/// A client without a connection pool, so each request opens its own connection.
fn fresh_client() -> reqwest::Client {
    reqwest::Client::builder()
        .pool_max_idle_per_host(0)
        .timeout(PATIENCE)
        .build()
        .expect("a client")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_past_the_limit_wait_until_one_closes() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        max_connections: 2,
        ..test_config()
    })
    .await;
    let mut held = Vec::new();
    for _ in 0..2 {
        let mut stream = TcpStream::connect(server.addr).await.unwrap();
        // A complete request proves the connection was accepted and holds a slot (the
        // server keeps it open for the next request).
        stream
            .write_all(b"GET /healthz HTTP/1.1\r\nhost: test\r\n\r\n")
            .await
            .unwrap();
        let mut buffer = [0u8; 1024];
        let read = timeout(PATIENCE, stream.read(&mut buffer))
            .await
            .unwrap()
            .unwrap();
        assert!(buffer[..read].starts_with(b"HTTP/1.1 200"));
        held.push(stream);
    }
    let url = server.url("/healthz");
    let third = tokio::spawn(async move { fresh_client().get(url).send().await });
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(
        !third.is_finished(),
        "a third connection is not served while two are open"
    );
    drop(held.pop());
    let answered = timeout(PATIENCE, third)
        .await
        .expect("served once a slot frees")
        .unwrap()
        .expect("a response");
    assert_eq!(answered.status(), 200);
    drop(held);
    // The gauge counts the scraping connection itself.
    server
        .wait_for_metric(
            "grasp_force_open_connections",
            |value| value <= 1.0,
            "closed connections leave the gauge",
        )
        .await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_slow_to_send_its_headers_is_cut_off() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        header_read_timeout: Duration::from_millis(300),
        ..test_config()
    })
    .await;
    let mut stream = TcpStream::connect(server.addr).await.unwrap();
    let started = Instant::now();
    // One byte every 50 ms: the whole head would take over 3 s. The limit is a deadline
    // for the head, so trickling does not extend it.
    let head =
        b"GET /healthz HTTP/1.1\r\nhost: test\r\nx-slow: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n\r\n";
    let mut cut_off = false;
    for byte in head {
        if stream.write_all(&[*byte]).await.is_err() {
            cut_off = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
        let mut probe = [0u8; 64];
        if let Ok(Ok(0)) = timeout(Duration::from_millis(1), stream.read(&mut probe)).await {
            cut_off = true;
            break;
        }
    }
    assert!(
        cut_off,
        "the connection is closed before the head is complete"
    );
    assert!(started.elapsed() >= Duration::from_millis(300));
    // A prompt client is served as usual.
    assert_eq!(server.get("/healthz").await.status(), 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_keep_alive_connection_closes_after_the_header_timeout() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        header_read_timeout: Duration::from_millis(300),
        ..test_config()
    })
    .await;
    let mut stream = TcpStream::connect(server.addr).await.unwrap();
    stream
        .write_all(b"GET /healthz HTTP/1.1\r\nhost: test\r\n\r\n")
        .await
        .unwrap();
    let started = Instant::now();
    let received = read_until_closed(&mut stream).await;
    assert!(received.starts_with("HTTP/1.1 200"), "{received}");
    assert!(
        started.elapsed() >= Duration::from_millis(300),
        "kept alive until the timeout"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_that_does_not_arrive_in_time_gets_408() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        body_read_timeout: Duration::from_millis(300),
        ..test_config()
    })
    .await;
    let mut stream = TcpStream::connect(server.addr).await.unwrap();
    stream
        .write_all(
            b"POST /v1/solve HTTP/1.1\r\nhost: test\r\ncontent-type: application/json\r\n\
              content-length: 1000\r\n\r\n{\"problem\": ",
        )
        .await
        .unwrap();
    let received = read_until_closed(&mut stream).await;
    assert!(received.starts_with("HTTP/1.1 408"), "{received}");
    assert!(received.contains("application/problem+json"), "{received}");
    assert!(
        received.contains("urn:grasp-force:problem:body-timeout"),
        "{received}"
    );
    assert!(
        received.to_ascii_lowercase().contains("connection: close"),
        "{received}"
    );
    // The gauge counts the scraping connection itself.
    server
        .wait_for_metric(
            "grasp_force_open_connections",
            |value| value <= 1.0,
            "the connection is let go",
        )
        .await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn responses_longer_than_the_header_timeout_are_not_cut() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        header_read_timeout: Duration::from_millis(200),
        ..test_config()
    })
    .await;
    // EP runs on a large grasp, held to wall-time limits well past the header timeout.
    let response = server
        .post_json(
            "/v1/solve",
            &json!({"problem": large_problem(48),
                    "solver": {"method": "ep", "encoding": "null_space", "seed": 7,
                               "time_limit_ms": 800}}),
        )
        .await;
    assert_eq!(response.status(), 200);
    let solution: Value = response.json().await.unwrap();
    assert_eq!(
        solution["status"], "time_limit",
        "ran to its wall-time limit"
    );
    assert_eq!(
        solution["contacts"].as_array().map(Vec::len),
        Some(48),
        "{solution}"
    );

    // An event stream of a job that runs for about a second.
    let id = server
        .create_job(&json!({"problem": large_problem(48),
                            "solver": {"method": "ep", "encoding": "null_space", "seed": 7,
                                       "time_limit_ms": 1000}}))
        .await;
    let events = server.watch(&id, "").await.until("done").await;
    assert_eq!(
        events.last().map(|event| event.event.as_str()),
        Some("done")
    );
    let view = server.get_json(&format!("/v1/jobs/{id}")).await;
    assert_eq!(
        view["solution"]["status"], "time_limit",
        "the stream lasted the job's wall-time limit: {view}"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streams_past_the_server_wide_limit_get_503() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        max_streams: 2,
        streams_per_job: 10,
        ..test_config()
    })
    .await;
    let online = json!({"problem": server_support::example("paper-ex1-iso"), "online": true});
    let (first_job, second_job) = (
        server.create_job(&online).await,
        server.create_job(&online).await,
    );
    let mut first = server.watch(&first_job, "").await;
    let mut second = server.watch(&second_job, "").await;
    assert_eq!(first.next().await.unwrap().event, "snapshot");
    assert_eq!(second.next().await.unwrap().event, "snapshot");
    // Either job's third stream is one too many for the server.
    let refused = server.get(&format!("/v1/jobs/{first_job}/events")).await;
    assert_eq!(refused.status(), 503);
    let problem: Value = refused.json().await.unwrap();
    assert_eq!(problem["type"], "urn:grasp-force:problem:too-many-streams");
    drop(second);
    server
        .wait_for_metric(
            "grasp_force_open_streams",
            |value| value <= 1.0,
            "the place is given back",
        )
        .await;
    let mut again = server.watch(&first_job, "").await;
    assert_eq!(again.next().await.unwrap().event, "snapshot");
    drop((first, again));
    for job in [first_job, second_job] {
        let _ = server.delete(&format!("/v1/jobs/{job}")).await;
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_heads_are_refused_before_any_handler() {
    let _alone = crate::alone().await;
    let server = TestServer::start().await;
    // hyper bounds the head it buffers (about 400 KB, 100 headers) and the URI; it
    // answers these itself, with an empty body, and closes the connection.
    let many_headers: String = (0..200).map(|index| format!("x-h{index}: 1\r\n")).collect();
    let heads = [
        format!(
            "GET /healthz HTTP/1.1\r\nhost: test\r\nx-big: {}\r\n\r\n",
            "a".repeat(1 << 20)
        ),
        format!("GET /healthz HTTP/1.1\r\nhost: test\r\n{many_headers}\r\n"),
        format!(
            "GET /{} HTTP/1.1\r\nhost: test\r\n\r\n",
            "a".repeat(100_000)
        ),
    ];
    for (index, (head, status)) in heads.iter().zip(["431", "431", "414"]).enumerate() {
        let mut stream = TcpStream::connect(server.addr).await.unwrap();
        // The server may close before the whole head is written.
        let _ = stream.write_all(head.as_bytes()).await;
        let received = read_until_closed(&mut stream).await;
        // Closing with the rest of a 1 MiB head unread makes the kernel reset the
        // connection, which may discard the 431 before it is read: for that head only,
        // the close itself is the answer.
        let may_be_reset = index == 0 && received.is_empty();
        assert!(
            may_be_reset || received.starts_with(&format!("HTTP/1.1 {status}")),
            "{status}: {}",
            received.lines().next().unwrap_or_default()
        );
    }
    assert_eq!(server.get("/healthz").await.status(), 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_watcher_that_stops_reading_is_cut_off_and_gives_its_place_back() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        write_timeout: Duration::from_millis(300),
        ..test_config()
    })
    .await;
    // A job whose every generation is an event, for long enough to fill any buffer.
    let id = server
        .create_job(&json!({"problem": large_problem(48),
                            "solver": {"method": "ep", "encoding": "normal", "seed": 7,
                                       "time_limit_ms": 30000}}))
        .await;
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    // A small receive window fills at once.
    socket.set_recv_buffer_size(4096).unwrap();
    let mut stalled = socket.connect(server.addr).await.unwrap();
    stalled
        .write_all(format!("GET /v1/jobs/{id}/events HTTP/1.1\r\nhost: test\r\n\r\n").as_bytes())
        .await
        .unwrap();
    server
        .wait_for_metric(
            "grasp_force_open_streams",
            |value| value >= 1.0,
            "the stream opens",
        )
        .await;
    // Never read again: once the buffers are full, the server cuts the connection.
    server
        .wait_for_metric(
            "grasp_force_open_streams",
            |value| value <= 0.0,
            "a watcher that reads nothing loses its stream",
        )
        .await;
    let view = server.get_json(&format!("/v1/jobs/{id}")).await;
    assert_eq!(view["state"], "running", "the job goes on: {view}");
    // A reading watcher of the same job is served as usual.
    let mut reading = server.watch(&id, "").await;
    assert_eq!(reading.next().await.unwrap().event, "snapshot");
    drop((reading, stalled));
    let _ = server.delete(&format!("/v1/jobs/{id}")).await;
    server.stop().await;
}

/// Sends `head` on a fresh connection and returns what the server answers within
/// `PATIENCE` (up to its first blank line and whatever came with it).
async fn first_answer(stream: &mut TcpStream, head: &[u8]) -> String {
    stream.write_all(head).await.unwrap();
    let mut received = Vec::new();
    let mut buffer = [0u8; 4096];
    timeout(PATIENCE, async {
        while !received.windows(4).any(|window| window == b"\r\n\r\n") {
            match stream.read(&mut buffer).await {
                Ok(0) | Err(_) => return,
                Ok(read) => received.extend_from_slice(&buffer[..read]),
            }
        }
    })
    .await
    .expect("the server answers");
    String::from_utf8_lossy(&received).into_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn expect_continue_with_a_length_over_the_limit_gets_413_at_once() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        limits: grasp_force::server::Limits {
            max_body_bytes: 1000,
            ..Default::default()
        },
        ..test_config()
    })
    .await;
    for path in ["/v1/solve", "/v1/jobs"] {
        let mut stream = TcpStream::connect(server.addr).await.unwrap();
        let head = format!(
            "POST {path} HTTP/1.1\r\nhost: test\r\ncontent-type: application/json\r\n\
             content-length: 1001\r\nexpect: 100-continue\r\n\r\n"
        );
        // The body is never sent: the client waits for `100 Continue`, which must not come.
        let answer = first_answer(&mut stream, head.as_bytes()).await;
        assert!(
            answer.starts_with("HTTP/1.1 413"),
            "{path}: refused before the body, not told to send it: {answer}"
        );
        assert!(!answer.contains("100 Continue"), "{answer}");
        assert!(answer.contains("application/problem+json"), "{answer}");
    }
    // Within the limit the client is told to go on, and the request is served.
    let mut stream = TcpStream::connect(server.addr).await.unwrap();
    let body = br#"{"problem": 1}"#;
    let head = format!(
        "POST /v1/solve HTTP/1.1\r\nhost: test\r\ncontent-type: application/json\r\n\
         content-length: {}\r\nexpect: 100-continue\r\nconnection: close\r\n\r\n",
        body.len()
    );
    let answer = first_answer(&mut stream, head.as_bytes()).await;
    assert!(answer.starts_with("HTTP/1.1 100 Continue"), "{answer}");
    stream.write_all(body).await.unwrap();
    let rest = read_until_closed(&mut stream).await;
    assert!(rest.contains("HTTP/1.1 422"), "{rest}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_checks_answer_on_the_probe_listener_while_clients_hold_every_connection() {
    let _alone = crate::alone().await;
    let server = TestServer::with_probes(grasp_force::server::Config {
        max_connections: 2,
        ..test_config()
    })
    .await;
    let probe_addr = server.probe_addr.expect("a probe listener");
    // Hold both of the main listener's connections (a request each proves it accepted).
    let mut held = Vec::new();
    for _ in 0..2 {
        let mut stream = TcpStream::connect(server.addr).await.unwrap();
        let answer =
            first_answer(&mut stream, b"GET /healthz HTTP/1.1\r\nhost: test\r\n\r\n").await;
        assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
        held.push(stream);
    }
    // The main listener is at its cap: a health check there waits in the backlog.
    let mut waiting = TcpStream::connect(server.addr).await.unwrap();
    waiting
        .write_all(b"GET /healthz HTTP/1.1\r\nhost: test\r\n\r\n")
        .await
        .unwrap();
    let mut buffer = [0u8; 64];
    assert!(
        timeout(Duration::from_millis(500), waiting.read(&mut buffer))
            .await
            .is_err(),
        "the main listener serves no third connection"
    );
    // The probe listener answers both checks, and nothing else.
    for (path, status, body) in [
        ("/healthz", "200", r#""status":"ok""#),
        ("/readyz", "200", r#""status":"ready""#),
        ("/v1/solve", "404", "not-found"),
        ("/metrics", "404", "not-found"),
    ] {
        let mut probe = TcpStream::connect(probe_addr).await.unwrap();
        let head = format!("GET {path} HTTP/1.1\r\nhost: test\r\nconnection: close\r\n\r\n");
        probe.write_all(head.as_bytes()).await.unwrap();
        let answer = read_until_closed(&mut probe).await;
        assert!(
            answer.starts_with(&format!("HTTP/1.1 {status}")),
            "{path}: {answer}"
        );
        assert!(answer.contains(body), "{path}: {answer}");
    }
    drop(held);
    drop(waiting);
    server.stop().await;
}
