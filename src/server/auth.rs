//! Optional bearer-token authentication: when the server has a token, every endpoint
//! but the health checks (`/healthz`, `/readyz`, which orchestrators probe without
//! credentials) requires `Authorization: Bearer <token>`; anything else is 401.

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::App;
use super::error::ApiError;

/// The shared secret. Its `Debug` never shows it, so configs can be logged.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(Arc<[u8]>);

impl Token {
    /// `None` for an empty token: an empty secret would authenticate nothing.
    pub fn new(secret: &str) -> Option<Token> {
        (!secret.is_empty()).then(|| Token(Arc::from(secret.as_bytes())))
    }

    /// Compares in time that depends only on the lengths, never on where the first
    /// differing byte is, so response timing does not leak the secret byte by byte.
    fn matches(&self, presented: &[u8]) -> bool {
        let secret = &self.0;
        if presented.len() != secret.len() {
            return false;
        }
        let difference = secret
            .iter()
            .zip(presented)
            .fold(0u8, |acc, (a, b)| acc | (a ^ b));
        difference == 0
    }
}

impl std::fmt::Debug for Token {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter.write_str("Token(<redacted>)")
    }
}

const OPEN_PATHS: [&str; 2] = ["/healthz", "/readyz"];

/// The middleware: passes the request on when no token is configured, the path is a
/// health check, or the request presents the token.
pub async fn require_token(State(app): State<App>, request: Request, next: Next) -> Response {
    let Some(token) = &app.config.token else {
        return next.run(request).await;
    };
    if OPEN_PATHS.contains(&request.uri().path()) {
        return next.run(request).await;
    }
    let presented = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|value| value.as_bytes().strip_prefix(b"Bearer "));
    match presented {
        Some(presented) if token.matches(presented) => next.run(request).await,
        _ => ApiError::Unauthorized.into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::Token;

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
