//! Request bodies: the JSON extractor every body-taking endpoint uses, and the parsing
//! of its bytes into the library's validated types.
//!
//! Bodies are taken as bytes and parsed with the library's path-reporting parser rather
//! than axum's `Json`, so every failure becomes an [`ApiError`] naming the field.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use axum::http::header;
use futures::StreamExt;

use crate::error::InputError;
use crate::parse;

use super::app::App;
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
/// instead, since it holds many problems, and scanned as it arrives
/// ([`parse::BatchScanner`]): when its last byte is in, its candidates are already
/// found, so the first one is solving microseconds later, not after a parse of the
/// whole body. `scanned` is `None` for a body of another shape (then it is parsed
/// whole, in the ordinary way, with its errors).
pub struct BatchBody {
    pub bytes: Bytes,
    pub scanned: Option<parse::ScannedBatch>,
}

impl FromRequest<App> for BatchBody {
    type Rejection = ApiError;

    async fn from_request(request: Request, app: &App) -> Result<Self, ApiError> {
        let limit = app.config.max_batch_bytes;
        let declared = declared_length(&request, limit)?;
        let mut buffer = app
            .body_buffers
            .take(declared.map_or(64 * 1024, |length| length as usize));
        let mut scanner = parse::BatchScanner::default();
        let mut mapped = 0;
        let mut body = request.into_body().into_data_stream();
        let read = async {
            while let Some(chunk) = body.next().await {
                let chunk = chunk.map_err(|_| unreadable())?;
                if buffer.len() + chunk.len() > limit {
                    return Err(ApiError::PayloadTooLarge { limit });
                }
                super::buffers::append(&mut buffer, &mut mapped, &chunk);
                scanner.feed(&buffer);
                // More candidates than a batch may hold: refused without reading on.
                if scanner.candidates_found() > app.config.max_batch {
                    return Err(too_many_candidates(scanner.candidates_found(), app).into());
                }
            }
            Ok(())
        };
        if let Err(error) = within_read_limits(app, read).await.and_then(|read| read) {
            app.body_buffers.give_back(buffer.freeze());
            return Err(error);
        }
        let bytes = buffer.freeze();
        let scanned = scanner.finish(&bytes);
        Ok(BatchBody { bytes, scanned })
    }
}

/// The error for a batch of `count` candidates, more than this server takes.
pub fn too_many_candidates(count: usize, app: &App) -> InputError {
    InputError::new(
        "candidates",
        format!(
            "holds {count} candidates{}; this server takes at most {} in one batch",
            if count > app.config.max_batch {
                " or more"
            } else {
                ""
            },
            app.config.max_batch
        ),
    )
}

/// The body's declared length, refused when over `limit` before the body is read:
/// with `Expect: 100-continue` reading it would first tell the client to send it.
fn declared_length(request: &Request, limit: usize) -> Result<Option<u64>, ApiError> {
    if !is_json(request.headers().get(header::CONTENT_TYPE)) {
        return Err(ApiError::UnsupportedMediaType);
    }
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|value| value.to_str().ok())
        .and_then(|value| value.trim().parse::<u64>().ok());
    if declared.is_some_and(|length| length > limit as u64) {
        return Err(ApiError::PayloadTooLarge { limit });
    }
    Ok(declared)
}

/// `read` within the body read timeout, abandoned when the grace of a shutdown is over.
async fn within_read_limits<T>(
    app: &App,
    read: impl std::future::Future<Output = T>,
) -> Result<T, ApiError> {
    let timeout = app.config.body_read_timeout;
    tokio::select! {
        read = tokio::time::timeout(timeout, read) => {
            read.map_err(|_elapsed| ApiError::BodyTimeout { limit: timeout })
        }
        // The grace period of a shutdown is over: a body still arriving is abandoned.
        () = app.shutdown.expired().cancelled() => Err(ApiError::ShuttingDown),
    }
}

fn unreadable() -> ApiError {
    // axum's and hyper's text ("Failed to buffer the request body: ...") is about their
    // internals, not the request.
    ApiError::UnreadableBody(
        "the body could not be read to its end: the connection closed or sent a \
         malformed chunk"
            .to_owned(),
    )
}

async fn read_json(request: Request, app: &App, limit: usize) -> Result<Bytes, ApiError> {
    declared_length(&request, limit)?;
    let read = within_read_limits(app, Bytes::from_request(request, app)).await?;
    read.map_err(|rejection| {
        if rejection.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::PayloadTooLarge { limit }
        } else {
            unreadable()
        }
    })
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
