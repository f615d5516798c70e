//! Optional bearer-token authentication: when the server has a token, every endpoint
//! but the health checks (`/healthz`, `/readyz`, which orchestrators probe without
//! credentials) and the viewer page's files (which hold nothing of the server's; the
//! page asks for the token before its first API call) requires
//! `Authorization: Bearer <token>`; anything else is 401.

use axum::extract::Request;
use axum::http::header;
use axum::response::{IntoResponse, Response};

use super::app::App;
use super::error::ApiError;
// The token is the configuration's too: it lives in its own file, named here as before.
pub use super::token::Token;

const OPEN_PATHS: [&str; 2] = ["/healthz", "/readyz"];

/// The refusal of a request that needs the token and does not present it, `None` when
/// it may go on (no token configured, an open path, or the right token). Called by the
/// request-counting middleware ([`super::routes`]), so that a refusal is counted and
/// the edge is one layer, not two.
pub fn refusal(app: &App, request: &Request) -> Option<Response> {
    let token = app.config.token.as_ref()?;
    let path = request.uri().path();
    if OPEN_PATHS.contains(&path) || super::page::is_page_path(path) {
        return None;
    }
    let presented = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|value| bearer_credentials(value.as_bytes()));
    match presented {
        Some(presented) if token.matches(presented) => None,
        _ => Some(ApiError::Unauthorized.into_response()),
    }
}

/// The credentials of an `Authorization: Bearer <token>` header. The scheme is matched
/// case-insensitively (RFC 7235 section 2.1: `bearer`, `BEARER`) and may be followed by
/// more than one space; anything else is no bearer credentials at all.
fn bearer_credentials(value: &[u8]) -> Option<&[u8]> {
    const SCHEME: &[u8] = b"bearer";
    let (scheme, rest) = value.split_at_checked(SCHEME.len())?;
    if !scheme.eq_ignore_ascii_case(SCHEME) || rest.first() != Some(&b' ') {
        return None;
    }
    let start = rest.iter().position(|&byte| byte != b' ')?;
    Some(&rest[start..])
}

#[cfg(test)]
mod tests {
    use super::{Token, bearer_credentials};

    #[test]
    fn the_bearer_scheme_is_case_insensitive() {
        for header in [
            &b"Bearer tok"[..],
            b"bearer tok",
            b"BEARER tok",
            b"bEaReR tok",
            b"Bearer   tok",
        ] {
            assert_eq!(bearer_credentials(header), Some(&b"tok"[..]), "{header:?}");
        }
        for header in [
            &b"Bearertok"[..],
            b"Basic tok",
            b"Bearer",
            b"Bearer ",
            b"Bear tok",
        ] {
            assert_eq!(bearer_credentials(header), None, "{header:?}");
        }
    }

    #[test]
    fn only_the_exact_secret_matches() {
        let token = Token::new("s3cret").expect("non-empty");
        assert!(token.matches(b"s3cret"));
        assert!(!token.matches(b"s3creT"));
        assert!(!token.matches(b"s3cre"));
        assert!(!token.matches(b"s3crett"));
        assert!(Token::new("").is_none());
        assert_eq!(format!("{token:?}"), "Token(<redacted>)");
    }
}
