//! The route table and the layers every request passes: a tracing span, the request
//! metrics, the optional bearer token, the body limit, a panic guard, and CORS for the
//! configured origins.
//!
//! The table is data so that the contract test can compare it with `api/openapi.yaml`.

use axum::Router;
use axum::extract::{DefaultBodyLimit, MatchedPath, Request, State};
use axum::http::Method;
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{MethodRouter, delete, get, post, put};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::classify::StatusInRangeAsFailures;
use tower_http::trace::{DefaultOnResponse, TraceLayer};
use tracing::Level;

use super::app::App;
use super::batch;
use super::error::ApiError;
use super::handlers;
use super::page;

/// Every endpoint: path template, method, handler.
fn table() -> Vec<(&'static str, Method, MethodRouter<App>)> {
    vec![
        ("/v1/solve", Method::POST, post(handlers::solve)),
        ("/v1/batch", Method::POST, post(batch::score)),
        ("/v1/jobs", Method::POST, post(handlers::create_job)),
        ("/v1/jobs", Method::GET, get(handlers::list_jobs)),
        ("/v1/jobs/{id}", Method::GET, get(handlers::get_job)),
        (
            "/v1/jobs/{id}",
            Method::DELETE,
            delete(handlers::cancel_job),
        ),
        (
            "/v1/jobs/{id}/events",
            Method::GET,
            get(handlers::job_events),
        ),
        (
            "/v1/jobs/{id}/history",
            Method::GET,
            get(handlers::job_history),
        ),
        ("/v1/jobs/{id}/load", Method::PUT, put(handlers::put_load)),
        ("/v1/openapi.yaml", Method::GET, get(handlers::openapi)),
        ("/v1/examples", Method::GET, get(page::examples)),
        // The viewer: the page at its two addresses, and its files.
        ("/", Method::GET, get(page::index)),
        ("/jobs/{id}", Method::GET, get(page::job_page)),
        ("/assets/{*path}", Method::GET, get(page::asset)),
        ("/healthz", Method::GET, get(handlers::healthz)),
        ("/readyz", Method::GET, get(handlers::readyz)),
        ("/metrics", Method::GET, get(handlers::metrics)),
    ]
}

/// The (method, path template) of every endpoint the server answers, in OpenAPI's
/// spelling (axum's catch-all `{*path}` is the spec's `{path}`).
pub fn endpoints() -> Vec<(Method, String)> {
    table()
        .into_iter()
        .map(|(path, method, _)| (method, path.replace("{*", "{")))
        .collect()
}

pub fn router(app: App) -> Router {
    let body_limit = app.config.limits.max_body_bytes;
    let batch_limit = app.config.max_batch_bytes;
    let router = table()
        .into_iter()
        .fold(Router::new(), |router, (path, _, handler)| {
            // A batch holds many problems: its own body limit, set inside the
            // router's (the innermost limit is the one that applies).
            let handler = if path == "/v1/batch" {
                handler.layer(DefaultBodyLimit::max(batch_limit))
            } else {
                handler
            };
            router.route(path, handler)
        })
        .fallback(handlers::not_found)
        .method_not_allowed_fallback(handlers::method_not_allowed);
    let router: Router = router
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(CatchPanicLayer::custom(|_| {
            ApiError::Internal("the request handler panicked".to_owned()).into_response()
        }))
        .layer(middleware::from_fn_with_state(app.clone(), edge))
        .layer(
            // Only a 500 (a bug) is the server's failure, logged at ERROR; the one other
            // 5xx it sends, 503, is admission control doing its job, logged with every
            // other response.
            TraceLayer::new(StatusInRangeAsFailures::new(500..=500).into_make_classifier())
                .make_span_with(|request: &Request| {
                    // The access log's span, under the access log's target: a server
                    // run with `tower_http=warn` (no access log) does not build it,
                    // and its handlers' own log lines then carry no request fields.
                    tracing::info_span!(
                        target: "tower_http::trace::make_span",
                        "request",
                        method = %request.method(),
                        route = route_of(request),
                        uri = %request.uri(),
                    )
                })
                .on_response(DefaultOnResponse::new().level(Level::INFO)),
        )
        .with_state(app.clone());
    match cors(&app.config.cors_origins) {
        Some(layer) => router.layer(layer),
        None => router,
    }
}

/// The probe listener's routes (`--probe-addr`): the health checks only, which need no
/// token; every other path is 404.
pub fn probe_router(app: App) -> Router {
    Router::new()
        .route("/healthz", get(handlers::healthz))
        .route("/readyz", get(handlers::readyz))
        .fallback(handlers::not_found)
        .method_not_allowed_fallback(handlers::method_not_allowed)
        .layer(CatchPanicLayer::custom(|_| {
            ApiError::Internal("the request handler panicked".to_owned()).into_response()
        }))
        .layer(middleware::from_fn_with_state(app.clone(), count_request))
        .with_state(app)
}

/// CORS for the configured origins only; with none, no layer at all (no
/// `Access-Control-*` header is ever sent, so browsers keep the same-origin policy).
fn cors(origins: &[axum::http::HeaderValue]) -> Option<tower_http::cors::CorsLayer> {
    use axum::http::header;
    if origins.is_empty() {
        return None;
    }
    let layer = tower_http::cors::CorsLayer::new()
        .allow_origin(tower_http::cors::AllowOrigin::list(origins.iter().cloned()))
        .allow_methods([Method::GET, Method::POST, Method::PUT, Method::DELETE])
        .allow_headers([header::CONTENT_TYPE, header::AUTHORIZATION])
        .expose_headers([header::LOCATION, header::RETRY_AFTER]);
    Some(layer)
}

fn route_of(request: &Request) -> &str {
    request
        .extensions()
        .get::<MatchedPath>()
        .map_or("unmatched", MatchedPath::as_str)
}

/// The edge of every request: the token checked ([`super::auth::refusal`]), then the
/// request counted by route template (never the raw path: bounded label values),
/// method and status, and each refusal of work by its reason. One middleware rather
/// than two: each layer costs every request (BENCHMARKS.md, "Batches over HTTP").
async fn edge(State(app): State<App>, request: Request, next: Next) -> Response {
    count(&app, request, |request| async {
        match super::auth::refusal(&app, &request) {
            Some(refused) => refused,
            None => next.run(request).await,
        }
    })
    .await
}

/// The probe listener's edge: counted, no token.
async fn count_request(State(app): State<App>, request: Request, next: Next) -> Response {
    count(&app, request, |request| next.run(request)).await
}

async fn count<F, Fut>(app: &App, request: Request, run: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: std::future::Future<Output = Response>,
{
    let route = static_route(route_of(&request));
    let method = match *request.method() {
        Method::GET => "GET",
        Method::HEAD => "HEAD",
        Method::POST => "POST",
        Method::PUT => "PUT",
        Method::DELETE => "DELETE",
        Method::PATCH => "PATCH",
        Method::OPTIONS => "OPTIONS",
        _ => "other",
    };
    let response = run(request).await;
    app.metrics
        .request(route, method, response.status().as_u16());
    if let Some(error) = response.extensions().get::<ApiError>()
        && error.status() == axum::http::StatusCode::SERVICE_UNAVAILABLE
    {
        app.metrics.rejected(error.slug());
    }
    response
}

/// The route template as the table spells it (so the metric's label needs no copy);
/// `unmatched` for a path no route took.
fn static_route(matched: &str) -> &'static str {
    static ROUTES: std::sync::LazyLock<Vec<&'static str>> =
        std::sync::LazyLock::new(|| table().into_iter().map(|(path, _, _)| path).collect());
    ROUTES
        .iter()
        .find(|route| **route == matched)
        .copied()
        .unwrap_or("unmatched")
}
