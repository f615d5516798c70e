//! The bearer token's shared secret ([`Token`]), part of the configuration and checked by
//! `auth`.

use std::sync::Arc;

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
    pub(super) fn matches(&self, presented: &[u8]) -> bool {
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
