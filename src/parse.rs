//! JSON parsing at the edge: turns bytes into validated types, with every error (syntax,
//! wrong type, unknown field, bad value) named by its JSON path.

use serde::de::DeserializeOwned;

use crate::error::InputError;
use crate::model::{Load, LoadInput, MAX_CONTACTS, Problem, ProblemInput};
use crate::request::{Request, RequestInput};

/// Deserializes `bytes` as `T`, reporting the path of the field where it failed.
pub fn from_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, InputError> {
    let mut deserializer = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut deserializer).map_err(|error| {
        let path = error.path().to_string();
        let path = if path == "." { String::new() } else { path };
        InputError::new(path, error.inner().to_string())
    })?;
    deserializer
        .end()
        .map_err(|error| InputError::new("", error.to_string()))?;
    Ok(value)
}

/// Parses either a bare problem or a request (`{"problem": ..., "solver": ...}`).
pub fn request_or_problem(bytes: &[u8], max_contacts: usize) -> Result<Request, InputError> {
    let value: serde_json::Value = from_json(bytes)?;
    let is_request = value
        .as_object()
        .is_some_and(|object| object.contains_key("problem"));
    if is_request {
        request(bytes, max_contacts)
    } else {
        let input: ProblemInput = from_json(bytes)?;
        let problem = Problem::from_input(&input, max_contacts)?;
        Ok(Request::new(problem, Default::default()))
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
