//! JSON parsing at the edge: turns bytes into validated types, with every error (syntax,
//! wrong type, unknown or missing field, bad value) named by its JSON path and said in
//! the API's words (`wording`), and the fields serde's derives would read too narrowly
//! parsed by `fields`.

mod batch_body;
mod fields;
mod json_text;
mod wording;

use std::fmt;
use std::marker::PhantomData;

use serde::de::value::MapAccessDeserializer;
use serde::de::{DeserializeOwned, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};

use crate::error::InputError;
use crate::model::{Load, LoadInput, MAX_CONTACTS, Problem, ProblemInput};
use crate::request::{Request, RequestInput, SolverInput};

pub use self::batch_body::{BatchScanner, Scan, ScannedBatch};
pub(crate) use self::fields::{optional_count, optional_friction_model, optional_name};
pub use self::wording::not_json;
use self::wording::syntax_detail;

/// Deserializes `bytes`, a JSON object, as `T`, reporting the path of the field where it
/// failed (a missing field by its own path), empty for the body as a whole.
pub fn from_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, InputError> {
    // Not JSON at all is said first, with where it stops being JSON: a typed parse would
    // stop at the first field it misses (`{} trailing` is not "contacts: is required").
    if let Some(detail) = not_json(bytes) {
        return Err(InputError::new("", detail));
    }
    let mut deserializer = serde_json::Deserializer::from_slice(bytes);
    let value: Object<T> =
        serde_path_to_error::deserialize(&mut deserializer).map_err(|error| {
            let path = error.path().to_string();
            let path = if path == "." { "" } else { &path };
            let (path, message) = wording::data_error(path, error.inner());
            InputError::new(path, message)
        })?;
    deserializer
        .end()
        .map_err(|error| InputError::new("", syntax_detail(&error)))?;
    Ok(value.0)
}

/// Reads a JSON value already parsed (one candidate of a batch) as `T`, an object,
/// reporting the path of the field where it failed below `path` (`candidates[3]`), in
/// the same words as [`from_json`]. A batch parses its envelope once and each candidate
/// on its own, so that one bad candidate fails alone.
pub fn from_value<T: DeserializeOwned>(
    value: &serde_json::Value,
    path: &str,
) -> Result<T, InputError> {
    serde_path_to_error::deserialize::<_, Object<T>>(value)
        .map(|Object(value)| value)
        .map_err(|error| {
            let full = nested_path(path, &error.path().to_string());
            let (full, message) = wording::data_error(&full, error.inner());
            InputError::new(full, message)
        })
}

/// Reads `bytes`, JSON text found inside a larger body at `path` (one candidate of a
/// batch, `candidates[3]`), as `T`, an object, with every error's path below `path`, in
/// the same words as [`from_value`].
pub fn from_json_at<T: DeserializeOwned>(bytes: &[u8], path: &str) -> Result<T, InputError> {
    let mut deserializer = serde_json::Deserializer::from_slice(bytes);
    let parsed = serde_path_to_error::deserialize::<_, Object<T>>(&mut deserializer)
        .map(|Object(value)| value)
        .map_err(|error| {
            if wording::is_not_json(error.inner()) {
                return InputError::new(path, wording::element_syntax_detail(error.inner()));
            }
            let full = nested_path(path, &error.path().to_string());
            let (full, message) = wording::data_error(&full, error.inner());
            InputError::new(full, message)
        })?;
    deserializer
        .end()
        .map_err(|error| InputError::new(path, wording::element_syntax_detail(&error)))?;
    Ok(parsed)
}

/// `inner`, a path serde_path_to_error found below `path`, written from the top.
fn nested_path(path: &str, inner: &str) -> String {
    match inner {
        "." => path.to_owned(),
        inner if inner.starts_with('[') => format!("{path}{inner}"),
        inner => crate::model::join_path(path, inner),
    }
}

/// A JSON object read as `T`, and nothing else. serde's derived structs also take a
/// JSON array of their fields in order (`[[...contacts], {...load}]` as a problem), which
/// the wire format does not allow: every struct it has is an object.
pub struct Object<T>(pub T);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Object<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct ObjectVisitor<T>(PhantomData<T>);

        impl<'de, T: Deserialize<'de>> Visitor<'de> for ObjectVisitor<T> {
            type Value = T;

            fn expecting(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
                formatter.write_str("an object")
            }

            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<T, A::Error> {
                // The same map access, so a path-tracking deserializer still sees every key.
                T::deserialize(MapAccessDeserializer::new(map))
            }
        }

        deserializer
            .deserialize_map(ObjectVisitor(PhantomData))
            .map(Object)
    }
}

/// `deserialize_with` for a struct-typed field: an object only.
pub(crate) fn object<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    deserializer: D,
) -> Result<T, D::Error> {
    Object::deserialize(deserializer).map(|Object(value)| value)
}

/// `deserialize_with` for an optional struct-typed field: an object, or null (absent).
pub(crate) fn optional_object<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    deserializer: D,
) -> Result<Option<T>, D::Error> {
    Option::<Object<T>>::deserialize(deserializer).map(|value| value.map(|Object(value)| value))
}

/// `deserialize_with` for an array of structs: an array of objects.
pub(crate) fn objects<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    deserializer: D,
) -> Result<Vec<T>, D::Error> {
    Vec::<Object<T>>::deserialize(deserializer)
        .map(|values| values.into_iter().map(|Object(value)| value).collect())
}

/// Parses either a bare problem or a request (`{"problem": ..., "solver": ...}`).
pub fn request_or_problem(bytes: &[u8], max_contacts: usize) -> Result<Request, InputError> {
    request_or_problem_with_input(bytes, max_contacts).map(|(request, _)| request)
}

/// [`request_or_problem`], with the `solver` block as sent (empty for a bare problem),
/// for callers that amend it and validate it again (the CLI's flags, the fuzz target's
/// budget).
pub fn request_or_problem_with_input(
    bytes: &[u8],
    max_contacts: usize,
) -> Result<(Request, SolverInput), InputError> {
    let value: serde_json::Value = from_json(bytes)?;
    // A request missing its `problem` is still a request: it is told `problem` is
    // required, rather than that `solver` is not a field of a problem.
    let is_request = value
        .as_object()
        .is_some_and(|object| object.contains_key("problem") || object.contains_key("solver"));
    if is_request {
        let input: RequestInput = from_json(bytes)?;
        let request = Request::from_input(&input, max_contacts)?;
        Ok((request, input.solver))
    } else {
        let input: ProblemInput = from_json(bytes)?;
        let problem = Problem::from_input(&input, max_contacts)?;
        Ok((
            Request::new(problem, Default::default()),
            SolverInput::default(),
        ))
    }
}

/// Parses and validates a solve request.
pub fn request(bytes: &[u8], max_contacts: usize) -> Result<Request, InputError> {
    let input: RequestInput = from_json(bytes)?;
    Request::from_input(&input, max_contacts)
}

/// Parses and validates a bare problem with the library's contact limit.
pub fn problem(bytes: &[u8]) -> Result<Problem, InputError> {
    let input: ProblemInput = from_json(bytes)?;
    Problem::from_input(&input, MAX_CONTACTS)
}

/// Parses and validates a bare load (the body of a load update).
pub fn load(bytes: &[u8]) -> Result<Load, InputError> {
    let input: LoadInput = from_json(bytes)?;
    Load::from_input(&input, "")
}
