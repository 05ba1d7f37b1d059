//! The safety rules of a local web server, applied to every request by [`guard`]:
//!
//! - Loopback by default. Then the `Host` header must name the loopback interface, so a web
//!   page whose domain resolves to 127.0.0.1 (DNS rebinding) cannot talk to the server.
//! - Any other address needs an access token, accepted from `Authorization: Bearer T`, a
//!   `?token=T` query (which also sets the `jc_token` cookie the pages' own requests carry)
//!   or that cookie.
//! - State-changing requests and WebSocket upgrades that carry an `Origin` must come from the
//!   server's own origin, so another site open in the same browser cannot start or delete
//!   studies. Requests without `Origin` (curl, scripts) pass.
//! - Request bodies are limited to [`BODY_LIMIT`].
//!
//! Static files are served only from their root by `pages` (no `..`, no links out).

use std::io::Read;
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use crate::error::ApiError;
use crate::state::AppState;

/// Largest request body accepted (64 KiB: the largest API body, a new study, is < 1 KiB).
pub const BODY_LIMIT: usize = 64 * 1024;

/// Name of the cookie holding the access token.
pub const TOKEN_COOKIE: &str = "jc_token";

/// Security settings of the server.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Security {
    /// The access token every request must carry (required off loopback).
    pub token: Option<String>,
    /// The server listens on a loopback address only: `Host` must then be a loopback name.
    pub loopback: bool,
}

impl Security {
    /// Loopback server, no token.
    pub fn loopback() -> Self {
        Self {
            token: None,
            loopback: true,
        }
    }

    /// Server reachable from other machines, protected by `token`.
    pub fn with_token(token: impl Into<String>) -> Self {
        Self {
            token: Some(token.into()),
            loopback: false,
        }
    }
}

/// A random access token: 32 hex digits (128 bits) from the operating system's generator.
pub fn generate_token() -> std::io::Result<String> {
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(jc_design::digest::hex(&bytes))
}

/// Checks a token for use on the command line: printable ASCII without separators, so it
/// survives URLs, headers and cookies unchanged.
pub fn check_token(token: &str) -> Result<(), String> {
    if token.len() < 8 {
        return Err("must be at least 8 characters".into());
    }
    if !token
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "-._~".contains(c))
    {
        return Err("may only hold letters, digits and - . _ ~".into());
    }
    Ok(())
}

/// Applies the rules above before any route runs.
pub async fn guard(State(state): State<Arc<AppState>>, request: Request, next: Next) -> Response {
    let security = &state.security;
    let headers = request.headers();
    if security.loopback
        && let Some(host) = headers.get(header::HOST)
        && !host.to_str().is_ok_and(is_loopback_host)
    {
        return ApiError::new(
            StatusCode::FORBIDDEN,
            "this server only answers requests addressed to localhost",
        )
        .field("Host")
        .into_response();
    }
    let mut set_cookie = None;
    if let Some(expected) = &security.token {
        match presented_token(&request) {
            Some((token, from_query)) if equal_in_constant_time(&token, expected) => {
                if from_query {
                    set_cookie = Some(expected.clone());
                }
            }
            Some(_) => {
                return ApiError::new(StatusCode::UNAUTHORIZED, "wrong access token")
                    .field("token")
                    .into_response();
            }
            None => {
                return ApiError::new(
                    StatusCode::UNAUTHORIZED,
                    "access token required: open the URL the server printed (with ?token=...) or send Authorization: Bearer TOKEN",
                )
                .field("token")
                .into_response();
            }
        }
    }
    let changes_state = !matches!(
        *request.method(),
        Method::GET | Method::HEAD | Method::OPTIONS
    );
    if (changes_state || is_websocket_upgrade(headers)) && !same_origin(headers) {
        return ApiError::new(StatusCode::FORBIDDEN, "cross-origin request refused")
            .field("Origin")
            .into_response();
    }
    if let Some(length) = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
        && length > BODY_LIMIT as u64
    {
        return body_too_large().into_response();
    }
    let mut response = next.run(request).await;
    if let Some(token) = set_cookie {
        let cookie = format!("{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict");
        if let Ok(value) = HeaderValue::from_str(&cookie) {
            response.headers_mut().append(header::SET_COOKIE, value);
        }
    }
    response
}

/// 413 with the JSON error body.
pub fn body_too_large() -> ApiError {
    ApiError::new(
        StatusCode::PAYLOAD_TOO_LARGE,
        format!("request body larger than {} KiB", BODY_LIMIT / 1024),
    )
}

/// `localhost`, `127.0.0.1`, `[::1]` (or any `*.localhost`, any 127.x.y.z), with or without a port.
fn is_loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        // [v6]:port
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(name, _port)| name)
    };
    let name = name.to_ascii_lowercase();
    if name == "localhost" || name.ends_with(".localhost") {
        return true;
    }
    name.parse::<std::net::IpAddr>()
        .is_ok_and(|ip| ip.is_loopback())
}

/// The token a request carries and whether it came from the `?token=` query.
fn presented_token(request: &Request) -> Option<(String, bool)> {
    let headers = request.headers();
    if let Some(auth) = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        && let Some(token) = auth.strip_prefix("Bearer ")
    {
        return Some((token.trim().to_string(), false));
    }
    if let Some(query) = request.uri().query() {
        for pair in query.split('&') {
            if let Some(token) = pair.strip_prefix("token=") {
                return Some((token.to_string(), true));
            }
        }
    }
    for cookies in headers.get_all(header::COOKIE) {
        let Ok(cookies) = cookies.to_str() else {
            continue;
        };
        for cookie in cookies.split(';') {
            if let Some((name, value)) = cookie.trim().split_once('=')
                && name == TOKEN_COOKIE
            {
                return Some((value.to_string(), false));
            }
        }
    }
    None
}

/// Compares without an early exit, so response times do not reveal how much of a guess matched.
fn equal_in_constant_time(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

fn is_websocket_upgrade(headers: &HeaderMap) -> bool {
    headers
        .get(header::UPGRADE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.eq_ignore_ascii_case("websocket"))
}

/// No `Origin`, or `Origin` = `http://<Host>`.
fn same_origin(headers: &HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return true;
    };
    let (Ok(origin), Some(Ok(host))) = (
        origin.to_str(),
        headers.get(header::HOST).map(|h| h.to_str()),
    ) else {
        return false;
    };
    origin.eq_ignore_ascii_case(&format!("http://{host}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_hosts() {
        for h in [
            "localhost",
            "localhost:8080",
            "127.0.0.1:1",
            "[::1]:8080",
            "a.localhost:3",
        ] {
            assert!(is_loopback_host(h), "{h}");
        }
        for h in [
            "evil.example:8080",
            "192.168.1.2:8080",
            "localhost.evil.example",
            "[::2]:1",
        ] {
            assert!(!is_loopback_host(h), "{h}");
        }
    }

    #[test]
    fn token_rules() {
        assert!(check_token("abcdefgh").is_ok());
        assert!(check_token("short").is_err());
        assert!(check_token("has space in it").is_err());
        let t = generate_token().unwrap();
        assert_eq!(t.len(), 32);
        assert!(check_token(&t).is_ok());
        assert_ne!(t, generate_token().unwrap());
        assert!(equal_in_constant_time("abc", "abc"));
        assert!(!equal_in_constant_time("abc", "abd"));
        assert!(!equal_in_constant_time("abc", "abcd"));
    }
}
