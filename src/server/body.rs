//! Request bodies: the JSON extractor every body-taking endpoint uses, and the parsing
//! of its bytes into the library's validated types.
//!
//! Bodies are taken as bytes and parsed with the library's path-reporting parser rather
//! than axum's `Json`, so every failure becomes an [`ApiError`] naming the field.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use axum::http::header;

use crate::error::InputError;
use crate::parse;

use super::App;
use super::error::ApiError;

/// A body sent as `application/json` (or a `+json` type), within the size limit and the
/// read timeout. The timeout is a deadline for the whole body, not per chunk: a client
/// trickling a byte at a time must not hold a connection (and its buffer) forever.
pub struct JsonBody(pub Bytes);

impl FromRequest<App> for JsonBody {
    type Rejection = ApiError;

    async fn from_request(request: Request, app: &App) -> Result<Self, ApiError> {
        read_json(request, app, app.config.limits.max_body_bytes)
            .await
            .map(JsonBody)
    }
}

/// A batch's body: as [`JsonBody`], within the batch limit (`--max-batch-bytes`)
/// instead, since it holds many problems.
pub struct BatchBody(pub Bytes);

impl FromRequest<App> for BatchBody {
    type Rejection = ApiError;

    async fn from_request(request: Request, app: &App) -> Result<Self, ApiError> {
        read_json(request, app, app.config.max_batch_bytes)
            .await
            .map(BatchBody)
    }
}

async fn read_json(request: Request, app: &App, limit: usize) -> Result<Bytes, ApiError> {
    if !is_json(request.headers().get(header::CONTENT_TYPE)) {
        return Err(ApiError::UnsupportedMediaType);
    }
    // A declared length over the limit is refused before the body is read: with
    // `Expect: 100-continue` reading it would first tell the client to send it.
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|value| value.to_str().ok())
        .and_then(|value| value.trim().parse::<u64>().ok());
    if declared.is_some_and(|length| length > limit as u64) {
        return Err(ApiError::PayloadTooLarge { limit });
    }
    let timeout = app.config.body_read_timeout;
    let read = tokio::time::timeout(timeout, Bytes::from_request(request, app));
    let read = tokio::select! {
        read = read => read,
        // The grace period of a shutdown is over: a body still arriving is abandoned.
        () = app.shutdown.expired().cancelled() => return Err(ApiError::ShuttingDown),
    };
    let bytes = read
        .map_err(|_elapsed| ApiError::BodyTimeout { limit: timeout })?
        .map_err(|rejection| {
            if rejection.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::PayloadTooLarge { limit }
            } else {
                // axum's and hyper's text ("Failed to buffer the request body: ...")
                // is about their internals, not the request.
                ApiError::UnreadableBody(
                    "the body could not be read to its end: the connection closed or \
                         sent a malformed chunk"
                        .to_owned(),
                )
            }
        })?;
    Ok(bytes)
}

fn is_json(content_type: Option<&axum::http::HeaderValue>) -> bool {
    let Some(essence) = content_type
        .and_then(|value| value.to_str().ok())
        .and_then(|value| value.split(';').next())
        .map(str::trim)
    else {
        return false;
    };
    let essence = essence.to_ascii_lowercase();
    essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
}

/// Parses JSON into `T`: not JSON at all is `malformed-json` (400); JSON of the wrong
/// shape (a wrong type, an unknown or missing field) is `invalid-request` (422) with the
/// field's path.
pub fn parse_json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    if let Some(detail) = parse::not_json(bytes) {
        return Err(ApiError::MalformedJson(detail));
    }
    parse::from_json(bytes).map_err(|error: InputError| ApiError::Invalid(error))
}
