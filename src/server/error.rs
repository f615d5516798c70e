//! Every error the service answers with, and its one mapping to an RFC 9457
//! `application/problem+json` response.
//!
//! Handlers return [`ApiError`]; nothing else in the server builds an error response, so
//! every failure a client can see has a `type`, `title`, `status` and `detail`, plus the
//! offending field's JSON path for validation errors.

use std::time::Duration;

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::error::{InputError, SolveError};

/// The media type of every error body.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// How long an overloaded server asks clients to wait before retrying.
const RETRY_AFTER: Duration = Duration::from_secs(1);

/// An error a client sees.
#[derive(Debug, Clone, PartialEq)]
pub enum ApiError {
    /// The body is not JSON at all.
    MalformedJson(String),
    /// The JSON does not make a valid request: wrong type, unknown field, bad value.
    Invalid(InputError),
    /// A query parameter is malformed.
    BadQuery(String),
    UnsupportedMediaType,
    PayloadTooLarge {
        limit: usize,
    },
    /// The body could not be read (the client went away, a broken chunk).
    UnreadableBody(String),
    /// The body did not arrive within the read timeout.
    BodyTimeout {
        limit: Duration,
    },
    RouteNotFound,
    MethodNotAllowed,
    JobNotFound(String),
    /// A viewer asset (`/assets/...`) the page does not have.
    AssetNotFound,
    /// The job has finished; it takes no more loads or cancellations.
    JobFinished {
        id: String,
        state: &'static str,
    },
    /// Every worker is busy and the queue is full (or too many jobs are alive).
    Overloaded(&'static str),
    TooManyStreams(&'static str),
    ShuttingDown,
    /// Not ready for work yet (`/readyz` during a start that restores jobs).
    NotReady(&'static str),
    /// The job is being restored from the store after a restart.
    Restoring(String),
    /// The job store could not write what the request needs acknowledged.
    Storage(super::store::StoreError),
    /// A token is configured and the request did not present it.
    Unauthorized,
    /// The solver failed: a bug, never the client's fault.
    Internal(String),
}

impl ApiError {
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::MalformedJson(_) | ApiError::BadQuery(_) | ApiError::UnreadableBody(_) => {
                StatusCode::BAD_REQUEST
            }
            ApiError::Invalid(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::BodyTimeout { .. } => StatusCode::REQUEST_TIMEOUT,
            ApiError::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::PayloadTooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::RouteNotFound | ApiError::JobNotFound(_) | ApiError::AssetNotFound => {
                StatusCode::NOT_FOUND
            }
            ApiError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::JobFinished { .. } => StatusCode::CONFLICT,
            ApiError::Overloaded(_)
            | ApiError::TooManyStreams(_)
            | ApiError::ShuttingDown
            | ApiError::NotReady(_)
            | ApiError::Restoring(_)
            | ApiError::Storage(_) => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// The last segment of the problem `type` URI; the OpenAPI spec lists them all.
    pub fn slug(&self) -> &'static str {
        match self {
            ApiError::MalformedJson(_) => "malformed-json",
            ApiError::Invalid(_) => "invalid-request",
            ApiError::BadQuery(_) => "invalid-query",
            ApiError::UnsupportedMediaType => "unsupported-media-type",
            ApiError::PayloadTooLarge { .. } => "payload-too-large",
            ApiError::UnreadableBody(_) => "unreadable-body",
            ApiError::BodyTimeout { .. } => "body-timeout",
            ApiError::RouteNotFound => "not-found",
            ApiError::MethodNotAllowed => "method-not-allowed",
            ApiError::JobNotFound(_) => "job-not-found",
            ApiError::AssetNotFound => "asset-not-found",
            ApiError::JobFinished { .. } => "job-finished",
            ApiError::Overloaded(_) => "overloaded",
            ApiError::TooManyStreams(_) => "too-many-streams",
            ApiError::ShuttingDown => "shutting-down",
            ApiError::NotReady(_) => "not-ready",
            ApiError::Restoring(_) => "job-restoring",
            ApiError::Storage(super::store::StoreError::Full) => "storage-full",
            ApiError::Storage(_) => "storage-failed",
            ApiError::Unauthorized => "unauthorized",
            ApiError::Internal(_) => "internal",
        }
    }

    fn title(&self) -> &'static str {
        match self {
            ApiError::MalformedJson(_) => "The body is not valid JSON",
            ApiError::Invalid(_) => "The request is invalid",
            ApiError::BadQuery(_) => "The query string is invalid",
            ApiError::UnsupportedMediaType => "The body must be application/json",
            ApiError::PayloadTooLarge { .. } => "The body is too large",
            ApiError::UnreadableBody(_) => "The body could not be read",
            ApiError::BodyTimeout { .. } => "The body took too long to arrive",
            ApiError::RouteNotFound => "No such resource",
            ApiError::MethodNotAllowed => "Method not allowed on this resource",
            ApiError::JobNotFound(_) => "No such job",
            ApiError::AssetNotFound => "No such asset",
            ApiError::JobFinished { .. } => "The job has finished",
            ApiError::Overloaded(_) => "The server is at capacity",
            ApiError::TooManyStreams(_) => "Too many event streams",
            ApiError::ShuttingDown => "The server is shutting down",
            ApiError::NotReady(_) => "The server is not ready yet",
            ApiError::Restoring(_) => "The job is being restored after a restart",
            ApiError::Storage(super::store::StoreError::Full) => "The server's disk is full",
            ApiError::Storage(_) => "The server could not store the change",
            ApiError::Unauthorized => "Authentication required",
            ApiError::Internal(_) => "Internal error",
        }
    }

    fn detail(&self) -> String {
        match self {
            ApiError::MalformedJson(detail)
            | ApiError::BadQuery(detail)
            | ApiError::UnreadableBody(detail)
            | ApiError::Internal(detail) => detail.clone(),
            ApiError::Invalid(error) => error.to_string(),
            ApiError::UnsupportedMediaType => {
                "send the body with `Content-Type: application/json`".to_owned()
            }
            ApiError::PayloadTooLarge { limit } => {
                format!("this server accepts bodies of at most {limit} bytes")
            }
            ApiError::BodyTimeout { limit } => format!(
                "this server waits at most {} ms for a body once its headers are in",
                limit.as_millis()
            ),
            ApiError::RouteNotFound => "see /v1/openapi.yaml for the endpoints".to_owned(),
            ApiError::MethodNotAllowed => "the Allow header lists the methods".to_owned(),
            ApiError::AssetNotFound => {
                "the viewer page has no such file; it is served at /".to_owned()
            }
            ApiError::JobNotFound(id) => match echoable(id) {
                Some(id) => format!("no job `{id}`: it never existed or its retention has passed"),
                // Not the shape of an id this server gives: not echoed (it could be
                // kilobytes long).
                None => "no such job: it never existed or its retention has passed".to_owned(),
            },
            ApiError::JobFinished { id, state } => format!("job `{id}` is {state}"),
            ApiError::Overloaded(what)
            | ApiError::TooManyStreams(what)
            | ApiError::NotReady(what) => {
                format!("{what}; retry later")
            }
            ApiError::Restoring(id) => match echoable(id) {
                Some(id) => format!(
                    "job `{id}` is being replayed to where it stood before the server restarted; retry shortly"
                ),
                None => "the jobs are being replayed to where they stood before the server restarted; retry shortly".to_owned(),
            },
            ApiError::Storage(error) => format!(
                "{error}: nothing was changed (the change is acknowledged only once it is stored); retry later"
            ),
            ApiError::ShuttingDown => {
                "the server is shutting down: it takes no new work, and work still running \
                 when its grace period ends is abandoned; retry (on another instance)"
                    .to_owned()
            }
            ApiError::Unauthorized => {
                "send the server's token as `Authorization: Bearer <token>`".to_owned()
            }
        }
    }

    fn retry_after(&self) -> Option<Duration> {
        matches!(
            self,
            ApiError::Overloaded(_)
                | ApiError::TooManyStreams(_)
                | ApiError::ShuttingDown
                | ApiError::NotReady(_)
                | ApiError::Restoring(_)
                | ApiError::Storage(_)
        )
        .then_some(RETRY_AFTER)
    }
}

/// The longest job id a problem's detail repeats: the server's ids are a node id (at
/// most 63 characters), a `.` and 16 hex digits.
const MAX_ECHOED_ID: usize = super::node::MAX_NODE_ID + 17;

/// `id` if it is short and plain enough to repeat back to the client.
fn echoable(id: &str) -> Option<&str> {
    (id.len() <= MAX_ECHOED_ID
        && id
            .bytes()
            .all(|byte| byte.is_ascii_alphanumeric() || byte == b'-' || byte == b'.'))
    .then_some(id)
}

impl From<super::store::StoreError> for ApiError {
    fn from(error: super::store::StoreError) -> ApiError {
        ApiError::Storage(error)
    }
}

impl From<InputError> for ApiError {
    fn from(error: InputError) -> ApiError {
        ApiError::Invalid(error)
    }
}

impl From<SolveError> for ApiError {
    fn from(error: SolveError) -> ApiError {
        match error {
            SolveError::Input(error) => ApiError::Invalid(error),
            SolveError::Solver(message) => ApiError::Internal(message),
            // Only budgeted work is stopped, and the service's budgeted work (an EP's
            // exact reference) answers without the reference instead: reaching here is
            // a bug.
            SolveError::Stopped(reason) => {
                ApiError::Internal(format!("the solve was stopped: {reason}"))
            }
        }
    }
}

/// The RFC 9457 body.
#[derive(Debug, Serialize)]
struct ProblemDetails {
    #[serde(rename = "type")]
    kind: String,
    title: &'static str,
    status: u16,
    detail: String,
    /// The JSON path of the offending field (validation errors only; empty for the
    /// document as a whole).
    #[serde(skip_serializing_if = "Option::is_none")]
    field: Option<String>,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        let body = ProblemDetails {
            kind: format!("urn:grasp-force:problem:{}", self.slug()),
            title: self.title(),
            status: status.as_u16(),
            detail: self.detail(),
            field: match &self {
                ApiError::Invalid(error) => Some(error.path.clone()),
                _ => None,
            },
        };
        let json = serde_json::to_vec(&body).unwrap_or_default();
        let mut response = (status, json).into_response();
        let headers = response.headers_mut();
        headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
        if matches!(self, ApiError::BodyTimeout { .. }) {
            // The rest of the body may still be on its way; the connection cannot carry
            // another request after it.
            headers.insert(header::CONNECTION, HeaderValue::from_static("close"));
        }
        if matches!(self, ApiError::Unauthorized) {
            headers.insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"grasp-force\""),
            );
        }
        if let Some(after) = self.retry_after() {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(after.as_secs()));
        }
        response.extensions_mut().insert(self);
        response
    }
}
