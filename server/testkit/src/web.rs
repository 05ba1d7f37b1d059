//! Requests through an axum router in process, as the dashboard's tests send them: each
//! addressed to `localhost:8080` (a loopback server's `Host` rule), answered by the real router
//! without a socket, the reply read whole. Also a router served on a loopback port, for the
//! clients that need one (WebSockets, plain HTTP).
//!
//! The router comes from the test (jc-web builds it): the kit depends on no project crate.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Method, Request, StatusCode, header, request};
use serde_json::Value;
use tower::ServiceExt;

/// The `Host` every in-process request carries.
pub const HOST: &str = "localhost:8080";

/// A reply read whole.
#[derive(Debug)]
pub struct Reply {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub body: Vec<u8>,
}

impl Reply {
    /// The body as JSON (fails the test, showing the body, when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }

    /// The body as JSON, `null` when it is empty or not JSON.
    pub fn json_or_null(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or(Value::Null)
    }

    /// The body as text (lossy).
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    /// Checks an error reply: its status, the JSON error shape and the field at fault; returns
    /// the message.
    pub fn error(&self, status: StatusCode, field: Option<&str>) -> String {
        let v = self.json();
        assert_eq!(self.status, status, "{v}");
        assert_eq!(v["field"].as_str(), field, "{v}");
        let message = v["error"].as_str().expect("error message").to_string();
        assert!(!message.is_empty());
        message
    }
}

/// A request to `uri` addressed to [`HOST`]; the caller adds headers and the body.
pub fn request(method: Method, uri: &str) -> request::Builder {
    Request::builder()
        .method(method)
        .uri(uri)
        .header(header::HOST, HOST)
}

/// Sends a request through the router and reads the reply.
pub async fn send(app: &Router, request: Request<Body>) -> Reply {
    let response = app
        .clone()
        .oneshot(request)
        .await
        .expect("the router answers");
    let status = response.status();
    let headers = response.headers().clone();
    let body = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("the reply body reads")
        .to_vec();
    Reply {
        status,
        headers,
        body,
    }
}

/// `method uri`, with `body` sent as JSON when given.
pub async fn call(app: &Router, method: Method, uri: &str, body: Option<&Value>) -> Reply {
    let builder = request(method, uri);
    let request = match body {
        Some(b) => builder
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(b.to_string())),
        None => builder.body(Body::empty()),
    };
    send(app, request.expect("a valid request")).await
}

/// Polls `GET /api/studies/{id}` every 100 ms until `done` holds for the study (returned), for
/// at most `limit`; fails the test with the study's last state after that.
pub async fn wait_for(
    app: &Router,
    id: i64,
    limit: Duration,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let start = Instant::now();
    loop {
        let reply = call(app, Method::GET, &format!("/api/studies/{id}"), None).await;
        assert_eq!(reply.status, StatusCode::OK, "{}", reply.text());
        let study = reply.json();
        if done(&study) {
            return study;
        }
        assert!(
            start.elapsed() < limit,
            "timed out after {limit:?}; study is {study}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Serves `app` on a free loopback port from a runtime of its own (on a background thread, so
/// that synchronous tests can use it too); returns the address. It serves until the test
/// binary ends.
pub fn serve_on_loopback(app: Router) -> SocketAddr {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("a free loopback port");
    let addr = listener.local_addr().expect("the listener's address");
    listener
        .set_nonblocking(true)
        .expect("a non-blocking listener");
    std::thread::spawn(move || {
        let rt = tokio::runtime::Runtime::new().expect("a tokio runtime");
        rt.block_on(async move {
            let listener = tokio::net::TcpListener::from_std(listener).expect("a tokio listener");
            axum::serve(listener, app).await.expect("the server runs");
        });
    });
    addr
}
