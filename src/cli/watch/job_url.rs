//! Where a job lives on its server, from the URL a user has at hand: the API's
//! `http://HOST:PORT/v1/jobs/{id}` (what `POST /v1/jobs` answers in `Location`), the
//! viewer's page `http://HOST:PORT/jobs/{id}`, or either's `/events` or `/history`. A
//! path prefix before them (a reverse proxy's) is kept.

use reqwest::Url;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobUrl {
    /// `…/v1/jobs/{id}`, without query or fragment.
    job: Url,
    id: String,
}

/// The resources under a job's URL that a user might paste instead of the job's.
const JOB_SUBRESOURCES: [&str; 2] = ["events", "history"];

impl JobUrl {
    pub fn parse(text: &str) -> Result<JobUrl, String> {
        let url = Url::parse(text).map_err(|error| format!("`{text}` is not a URL: {error}"))?;
        if url.scheme() != "http" {
            return Err(format!(
                "`{text}`: only http:// URLs can be watched (the service speaks plain HTTP)"
            ));
        }
        let not_a_job = || {
            format!(
                "`{text}` is not a job's URL: expected http://HOST:PORT/v1/jobs/ID or \
                 http://HOST:PORT/jobs/ID"
            )
        };
        let segments: Vec<&str> = url
            .path_segments()
            .ok_or_else(not_a_job)?
            .filter(|segment| !segment.is_empty())
            .collect();
        let jobs = segments
            .iter()
            .rposition(|segment| *segment == "jobs")
            .ok_or_else(not_a_job)?;
        let (id, rest) = match &segments[jobs + 1..] {
            [id] => (*id, None),
            [id, rest] => (*id, Some(*rest)),
            _ => return Err(not_a_job()),
        };
        if rest.is_some_and(|rest| !JOB_SUBRESOURCES.contains(&rest)) {
            return Err(not_a_job());
        }
        // The viewer's page and the API share a prefix; the API adds `v1`.
        let prefix = match segments[..jobs] {
            [ref prefix @ .., "v1"] => prefix,
            ref prefix => prefix,
        };
        let mut path: String = prefix.iter().map(|segment| format!("/{segment}")).collect();
        path.push_str(&format!("/v1/jobs/{id}"));
        let mut job = url.clone();
        job.set_path(&path);
        job.set_query(None);
        job.set_fragment(None);
        Ok(JobUrl {
            job,
            id: id.to_owned(),
        })
    }

    pub fn id(&self) -> &str {
        &self.id
    }

    pub fn job(&self) -> &Url {
        &self.job
    }

    /// The event stream, its `progress` thinned to every `every`-th generation.
    pub fn events(&self, every: u64) -> Url {
        let mut url = self.under("events");
        if every > 1 {
            url.set_query(Some(&format!("every={every}")));
        }
        url
    }

    pub fn history(&self) -> Url {
        self.under("history")
    }

    fn under(&self, resource: &str) -> Url {
        let mut url = self.job.clone();
        url.set_path(&format!("{}/{resource}", self.job.path()));
        url
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(text: &str) -> Result<String, String> {
        JobUrl::parse(text).map(|url| url.job().to_string())
    }

    #[test]
    fn the_api_url_the_page_and_the_streams_name_the_same_job() {
        let api = "http://127.0.0.1:8080/v1/jobs/61bdab4852729152";
        for text in [
            api,
            "http://127.0.0.1:8080/v1/jobs/61bdab4852729152/",
            "http://127.0.0.1:8080/jobs/61bdab4852729152",
            "http://127.0.0.1:8080/jobs/61bdab4852729152#chart",
            "http://127.0.0.1:8080/v1/jobs/61bdab4852729152/events?every=100",
            "http://127.0.0.1:8080/v1/jobs/61bdab4852729152/history",
        ] {
            assert_eq!(job(text).as_deref(), Ok(api), "{text}");
        }
        assert_eq!(
            job("http://planner.example/grasp/jobs/abc").as_deref(),
            Ok("http://planner.example/grasp/v1/jobs/abc")
        );
        let url = JobUrl::parse(api).unwrap();
        assert_eq!(url.id(), "61bdab4852729152");
        assert_eq!(url.events(1).as_str(), format!("{api}/events"));
        assert_eq!(url.events(50).as_str(), format!("{api}/events?every=50"));
        assert_eq!(url.history().as_str(), format!("{api}/history"));
    }

    #[test]
    fn other_urls_are_refused_with_the_expected_form() {
        for text in [
            "127.0.0.1:8080/v1/jobs/1",
            "https://127.0.0.1:8080/v1/jobs/1",
            "http://127.0.0.1:8080/v1/jobs",
            "http://127.0.0.1:8080/v1/jobs/1/load",
            "http://127.0.0.1:8080/",
        ] {
            assert!(job(text).is_err(), "{text}");
        }
        assert!(
            job("http://127.0.0.1:8080/")
                .unwrap_err()
                .contains("/v1/jobs/ID"),
            "the error shows the form"
        );
    }
}
