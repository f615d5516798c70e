//! The viewer page: `GET /` and `GET /jobs/{id}` (the same page, which reads the job id
//! from its URL, so a running job's link can be shared), its files under `/assets/`,
//! and the shipped example problems it offers (`GET /v1/examples`).
//!
//! Every file of `web/` is embedded at build time (`build.rs`), so the binary serves the
//! page offline, with no CDN. The page and its assets need no token: they hold nothing
//! of the server's, and the page asks the user for the token before its first API call.
//! Every page response carries a strict Content-Security-Policy: the page runs only
//! the scripts and styles served here, with no inline code.

use std::path::{Component, Path as FsPath, PathBuf};
use std::sync::OnceLock;

use axum::extract::{Path, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use super::app::App;
use super::error::ApiError;

/// Every file under `web/`: its path there (`/`-separated) and its bytes.
const ASSETS: &[(&str, &[u8])] = include!(concat!(env!("OUT_DIR"), "/web_assets.rs"));

/// The page's policy: scripts, styles, images and connections from this origin only;
/// no plugins, no framing, no `<base>` rewriting. `default-src 'self'` forbids inline
/// scripts and styles and `eval` too.
pub const CONTENT_SECURITY_POLICY: &str = "default-src 'self'; base-uri 'none'; \
     form-action 'self'; frame-ancestors 'none'; object-src 'none'";

/// The paths the page owns, which need no token (see [`super::auth`]).
pub fn is_page_path(path: &str) -> bool {
    path == "/" || path.starts_with("/jobs/") || path.starts_with("/assets/")
}

/// `GET /`: the viewer.
pub async fn index(State(app): State<App>) -> Response {
    serve(&app, "index.html").await
}

/// `GET /jobs/{id}`: the viewer, opened on a job (the page reads the id from the URL
/// and asks the API for it; an unknown id shows the API's 404 there).
pub async fn job_page(State(app): State<App>, Path(_id): Path<String>) -> Response {
    serve(&app, "index.html").await
}

/// `GET /assets/{*path}`: one of the page's files.
pub async fn asset(State(app): State<App>, Path(path): Path<String>) -> Response {
    serve(&app, &path).await
}

async fn serve(app: &App, path: &str) -> Response {
    let bytes = match &app.config.web_dir {
        Some(dir) => from_disk(dir, path).await,
        None => embedded(path).map(<[u8]>::to_vec),
    };
    match bytes {
        Some(bytes) => (
            [
                (
                    header::CONTENT_TYPE,
                    HeaderValue::from_static(media_type(path)),
                ),
                // Revalidated on every load: a new binary's page is never mixed with
                // the old one's scripts.
                (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
                (
                    header::CONTENT_SECURITY_POLICY,
                    HeaderValue::from_static(CONTENT_SECURITY_POLICY),
                ),
                (
                    header::X_CONTENT_TYPE_OPTIONS,
                    HeaderValue::from_static("nosniff"),
                ),
                (
                    header::REFERRER_POLICY,
                    HeaderValue::from_static("no-referrer"),
                ),
            ],
            bytes,
        )
            .into_response(),
        None => ApiError::AssetNotFound.into_response(),
    }
}

fn embedded(path: &str) -> Option<&'static [u8]> {
    ASSETS
        .iter()
        .find(|(name, _)| *name == path)
        .map(|(_, bytes)| *bytes)
}

/// `--web-dir` (a development hook): the file at `path` under `dir`, read now, so the
/// page can be edited without a rebuild. Only plain relative paths resolve: no `..`,
/// no root, no hidden files, so nothing outside `dir` is ever read.
async fn from_disk(dir: &FsPath, path: &str) -> Option<Vec<u8>> {
    let relative = PathBuf::from(path);
    let plain = relative.components().all(
        |part| matches!(part, Component::Normal(name) if !name.to_string_lossy().starts_with('.')),
    );
    if !plain || path.is_empty() {
        return None;
    }
    let file = dir.join(relative);
    tokio::fs::read(file).await.ok()
}

/// The media type of a page file, by its extension.
fn media_type(path: &str) -> &'static str {
    let extension = path.rsplit_once('.').map_or("", |(_, extension)| extension);
    match extension {
        "html" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "json" => "application/json",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "ico" => "image/x-icon",
        "txt" | "md" => "text/plain; charset=utf-8",
        "woff2" => "font/woff2",
        _ => "application/octet-stream",
    }
}

/// One shipped example problem.
#[derive(Debug, Serialize)]
struct Example {
    name: &'static str,
    title: &'static str,
    contacts: usize,
    problem: serde_json::Value,
}

#[derive(Debug, Serialize)]
struct Examples {
    examples: Vec<Example>,
}

/// The problems of `examples/`, shipped in the binary: (name, title, JSON).
const EXAMPLES: [(&str, &str, &str); 6] = [
    (
        "paper-ex1-iso",
        "Paper example 1: three fingers, isotropic friction",
        include_str!("../../examples/paper-ex1-iso.json"),
    ),
    (
        "paper-ex1-ortho",
        "Paper example 1: three fingers, orthotropic friction",
        include_str!("../../examples/paper-ex1-ortho.json"),
    ),
    (
        "paper-ex2-iso",
        "Paper example 2: isotropic friction",
        include_str!("../../examples/paper-ex2-iso.json"),
    ),
    (
        "paper-ex2-ortho",
        "Paper example 2: orthotropic friction",
        include_str!("../../examples/paper-ex2-ortho.json"),
    ),
    (
        "grasp-16",
        "Sixteen contacts (takes seconds to converge: good to watch)",
        include_str!("../../examples/grasp-16.json"),
    ),
    (
        "soft-pinch",
        "Soft pinch: two soft fingers hold a twist about their axis (point contacts cannot)",
        include_str!("../../examples/soft-pinch.json"),
    ),
];

/// `GET /v1/examples`: the shipped example problems, each ready to send as a request's
/// `problem`. Built once: the files are part of the binary.
pub async fn examples() -> Response {
    static BODY: OnceLock<String> = OnceLock::new();
    let body = BODY.get_or_init(|| {
        let examples = EXAMPLES
            .iter()
            .map(|(name, title, text)| {
                // The files are checked by the tests to be valid problems; one that is
                // not would show as `null` rather than take the server down.
                let problem: serde_json::Value =
                    serde_json::from_str(text).unwrap_or(serde_json::Value::Null);
                let contacts = problem["contacts"].as_array().map_or(0, Vec::len);
                Example {
                    name,
                    title,
                    contacts,
                    problem,
                }
            })
            .collect();
        serde_json::to_string(&Examples { examples }).unwrap_or_default()
    });
    (
        StatusCode::OK,
        [(header::CONTENT_TYPE, "application/json")],
        body.as_str(),
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_is_embedded() {
        assert!(embedded("index.html").is_some());
        assert!(embedded("../Cargo.toml").is_none());
    }

    #[test]
    fn only_page_paths_are_open() {
        for open in ["/", "/jobs/0123", "/assets/app.js"] {
            assert!(is_page_path(open), "{open}");
        }
        for closed in ["/v1/jobs", "/v1/examples", "/jobs", "/metrics", "/assets"] {
            assert!(!is_page_path(closed), "{closed}");
        }
    }

    #[tokio::test]
    async fn the_disk_hook_reads_nothing_outside_its_directory() {
        let dir = std::env::temp_dir().join(format!("grasp-force-web-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("sub/a.js"), b"ok").unwrap();
        assert_eq!(
            from_disk(&dir, "sub/a.js").await.as_deref(),
            Some(&b"ok"[..])
        );
        for escape in ["../x", "/etc/passwd", "sub/../../x", ".hidden", ""] {
            assert!(from_disk(&dir, escape).await.is_none(), "{escape}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn every_example_is_a_valid_problem() {
        for (name, _, text) in EXAMPLES {
            let input: crate::model::ProblemInput =
                serde_json::from_str(text).unwrap_or_else(|error| panic!("{name}: {error}"));
            crate::model::Problem::from_input(&input, crate::model::MAX_CONTACTS)
                .unwrap_or_else(|error| panic!("{name}: {error}"));
        }
    }
}
