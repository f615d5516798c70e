//! The durable job log (`--data-dir`): one SQLite database, `jobs.sqlite`, that keeps
//! what a job's run is a function of, so that a restarted server replays it bit for bit
//! (`super::restore`).
//!
//! A job's run is determined by its request as admitted and the generations at which its
//! loads took effect (the EP is seeded), so the log holds a few records a job, each
//! written and synced (`synchronous = FULL`, write-ahead log) before the answer that
//! acknowledges it:
//!
//! - `jobs`: the request body as sent (JSON text, never parsed here: the problem's
//!   fields are the core library's business), the limits it was admitted under and the
//!   seed it runs with, so a restart with other flags replays the same run; its id,
//!   serial, creation time, and the generation it last parked at (where a restore of a
//!   parked job stops);
//! - `loads`: each accepted load as sent, its version and certified answer (the PUT's
//!   response), and once the EP took it, the generation it took effect after;
//! - `cancels`: a DELETE and the generation the job was at;
//! - `finals`: how the job ended, its answer, history and last record, encoded in CBOR
//!   (every f64 kept to the bit; JSON text read back by serde_json's default parser may
//!   be one unit in the last place off), and the id of its `done` event.
//!
//! The schema is versioned (`PRAGMA user_version`) and the file marked as this
//! service's (`PRAGMA application_id`); a store that is not ours, is newer than this
//! server, belongs to another replica (its node id), or fails SQLite's integrity check
//! is refused at start with a message that says which ([`OpenError`]). A write that
//! finds the disk full is [`StoreError::Full`]: the request that needed it gets 503
//! with Retry-After, and nothing it would have acknowledged is lost.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use rusqlite::{Connection, OptionalExtension, params};
use serde::{Deserialize, Serialize};

use crate::ep::GenerationRecord;
use crate::intake::Limits;
use crate::solution::Solution;

use super::history::History;
use super::job_state::Best;

/// The file in the data directory.
pub const FILE_NAME: &str = "jobs.sqlite";

/// `PRAGMA application_id`: "GRFJ", grasp-force jobs.
const APPLICATION_ID: i64 = 0x4752_464A;

/// The schema this server writes and reads.
pub const SCHEMA_VERSION: i64 = 1;

const SCHEMA: &str = "
CREATE TABLE meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
) STRICT;
CREATE TABLE jobs (
    id TEXT PRIMARY KEY,
    serial INTEGER NOT NULL,
    created_unix_ms INTEGER NOT NULL,
    online INTEGER NOT NULL,
    body BLOB NOT NULL,
    limits TEXT NOT NULL,
    seed INTEGER NOT NULL,
    parked_generation INTEGER
) STRICT;
CREATE TABLE loads (
    job_id TEXT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    version INTEGER NOT NULL,
    body BLOB NOT NULL,
    optimum TEXT NOT NULL,
    generation INTEGER,
    PRIMARY KEY (job_id, version)
) STRICT;
CREATE TABLE cancels (
    job_id TEXT PRIMARY KEY REFERENCES jobs(id) ON DELETE CASCADE,
    generation INTEGER NOT NULL
) STRICT;
CREATE TABLE finals (
    job_id TEXT PRIMARY KEY REFERENCES jobs(id) ON DELETE CASCADE,
    state TEXT NOT NULL,
    finished_unix_ms INTEGER NOT NULL,
    record BLOB NOT NULL
) STRICT;
";

/// Why a data directory cannot be used; the server refuses to start with it.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error("data directory {dir}: {message}")]
    Unusable { dir: PathBuf, message: String },
    #[error(
        "{file} is not a grasp-force job store (its application id is {found:#x}); point --data-dir at a directory of its own"
    )]
    Foreign { file: PathBuf, found: i64 },
    #[error(
        "{file} has schema version {found}, and this server reads version {SCHEMA_VERSION}: it was written by a newer server; run that one, or move the directory aside"
    )]
    Newer { file: PathBuf, found: i64 },
    #[error(
        "{file} is damaged ({message}); nothing was changed: restore it from a backup or move it aside to start empty"
    )]
    Damaged { file: PathBuf, message: String },
    #[error(
        "{file} holds the jobs of replica `{found}`, not of this one (`{ours}`): each replica needs its own data directory"
    )]
    OtherReplica {
        file: PathBuf,
        found: String,
        ours: String,
    },
}

/// A write that did not happen; the request that needed it is refused (503).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StoreError {
    /// The disk is full (`SQLITE_FULL`, ENOSPC): retry once space is freed.
    Full,
    /// Any other failure of the store (an I/O error, a damaged page).
    Failed(String),
}

impl std::fmt::Display for StoreError {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StoreError::Full => formatter.write_str("the data directory's disk is full"),
            StoreError::Failed(message) => write!(formatter, "the job store failed: {message}"),
        }
    }
}

impl From<rusqlite::Error> for StoreError {
    fn from(error: rusqlite::Error) -> StoreError {
        if error.sqlite_error_code() == Some(rusqlite::ErrorCode::DiskFull) {
            StoreError::Full
        } else {
            StoreError::Failed(error.to_string())
        }
    }
}

/// The limits a job was admitted under, kept with it so that a restart with other
/// flags admits (and so runs) the same request. The other fields of [`Limits`] do not
/// change what an admitted job runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AdmittedLimits {
    pub max_contacts: usize,
    pub max_population: usize,
    pub max_generations: u64,
    pub max_run_bytes: u64,
    pub job_time_limit_ms: u64,
}

impl AdmittedLimits {
    pub fn of(limits: &Limits) -> AdmittedLimits {
        AdmittedLimits {
            max_contacts: limits.max_contacts,
            max_population: limits.max_population,
            max_generations: limits.max_generations,
            max_run_bytes: limits.max_run_bytes,
            job_time_limit_ms: u64::try_from(limits.job_time_limit.as_millis()).unwrap_or(u64::MAX),
        }
    }

    /// These limits over `current` (the fields not kept come from it).
    pub fn over(&self, current: &Limits) -> Limits {
        Limits {
            max_contacts: self.max_contacts,
            max_population: self.max_population,
            max_generations: self.max_generations,
            max_run_bytes: self.max_run_bytes,
            job_time_limit: std::time::Duration::from_millis(self.job_time_limit_ms),
            ..*current
        }
    }
}

/// A job as created: what `POST /v1/jobs` acknowledges.
#[derive(Debug, Clone)]
pub struct JobRecord {
    pub id: String,
    pub serial: u64,
    pub created_unix_ms: u64,
    pub online: bool,
    /// The body of `POST /v1/jobs` as sent.
    pub body: Vec<u8>,
    pub limits: AdmittedLimits,
    /// The seed the run uses (the request's, or the one the server chose).
    pub seed: u64,
}

/// A load as kept.
#[derive(Debug, Clone)]
pub struct LoadRecord {
    pub version: u64,
    /// The body of `PUT .../load` as sent.
    pub body: Vec<u8>,
    /// The certified answer the PUT returned, as JSON.
    pub optimum: String,
    /// The generation it took effect after; `None` while the EP had not taken it.
    pub generation: Option<u64>,
}

/// How a job ended, bit for bit.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinalRecord {
    pub solution: Option<Solution>,
    pub error: Option<String>,
    pub best: Option<Best>,
    pub history: History,
    /// The last generation's record (the view's `progress`).
    pub latest: Option<GenerationRecord>,
    /// The id of the job's `done` event.
    pub done_id: u64,
}

/// A job read back at start.
#[derive(Debug)]
pub struct StoredJob {
    pub job: JobRecord,
    pub parked_generation: Option<u64>,
    pub loads: Vec<LoadRecord>,
    pub cancel_generation: Option<u64>,
    /// Its final state's name, when it finished, and its record (or why the
    /// record could not be read).
    pub finished: Option<(String, u64, Result<FinalRecord, String>)>,
}

/// The open store; every write is one synced transaction.
pub struct Store {
    connection: Mutex<Connection>,
    file: PathBuf,
}

fn damaged(file: &Path, error: impl std::fmt::Display) -> OpenError {
    OpenError::Damaged {
        file: file.to_owned(),
        message: error.to_string(),
    }
}

fn to_i64(value: u64) -> i64 {
    i64::try_from(value).unwrap_or(i64::MAX)
}

fn to_u64(value: i64) -> u64 {
    u64::try_from(value).unwrap_or(0)
}

impl Store {
    /// Opens (or creates) the store in `dir` for replica `node`, checking that it is
    /// ours, of a schema this server reads, whole, and this replica's.
    pub fn open(dir: &Path, node: &str) -> Result<Store, OpenError> {
        let unusable = |message: String| OpenError::Unusable {
            dir: dir.to_owned(),
            message,
        };
        std::fs::create_dir_all(dir).map_err(|error| unusable(error.to_string()))?;
        if !dir.is_dir() {
            return Err(unusable("is not a directory".to_owned()));
        }
        let file = dir.join(FILE_NAME);
        let existed = file.exists();
        let connection = Connection::open(&file).map_err(|error| damaged(&file, error))?;
        // The header is read here: a file that is not SQLite fails now.
        let application_id: i64 = connection
            .query_row("PRAGMA application_id", [], |row| row.get(0))
            .map_err(|error| damaged(&file, error))?;
        let version: i64 = connection
            .query_row("PRAGMA user_version", [], |row| row.get(0))
            .map_err(|error| damaged(&file, error))?;
        if existed && (application_id != 0 || version != 0) && application_id != APPLICATION_ID {
            return Err(OpenError::Foreign {
                file,
                found: application_id,
            });
        }
        let tables: i64 = connection
            .query_row("SELECT count(*) FROM sqlite_schema", [], |row| row.get(0))
            .map_err(|error| damaged(&file, error))?;
        if application_id == 0 && tables > 0 {
            // An SQLite database of something else.
            return Err(OpenError::Foreign {
                file,
                found: application_id,
            });
        }
        if version > SCHEMA_VERSION {
            return Err(OpenError::Newer {
                file,
                found: version,
            });
        }
        let check: String = connection
            .query_row("PRAGMA quick_check", [], |row| row.get(0))
            .map_err(|error| damaged(&file, error))?;
        if check != "ok" {
            return Err(damaged(&file, check));
        }
        connection
            .pragma_update(None, "journal_mode", "WAL")
            .and_then(|()| connection.pragma_update(None, "synchronous", "FULL"))
            .and_then(|()| connection.pragma_update(None, "foreign_keys", "ON"))
            .map_err(|error| damaged(&file, error))?;
        if tables == 0 {
            let create = format!(
                "BEGIN; {SCHEMA} INSERT INTO meta VALUES ('node_id', ?1); \
                 PRAGMA application_id = {APPLICATION_ID}; PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;"
            );
            // `execute_batch` takes no parameters: the node id is a DNS label (no quote).
            connection
                .execute_batch(&create.replace("?1", &format!("'{node}'")))
                .map_err(|error| unusable(format!("cannot create {FILE_NAME}: {error}")))?;
        }
        let found: Option<String> = connection
            .query_row("SELECT value FROM meta WHERE key = 'node_id'", [], |row| {
                row.get(0)
            })
            .optional()
            .map_err(|error| damaged(&file, error))?;
        match found {
            Some(found) if found == node => {}
            Some(found) => {
                return Err(OpenError::OtherReplica {
                    file,
                    found,
                    ours: node.to_owned(),
                });
            }
            None => return Err(damaged(&file, "its node id is missing")),
        }
        Ok(Store {
            connection: Mutex::new(connection),
            file,
        })
    }

    pub fn file(&self) -> &Path {
        &self.file
    }

    fn lock(&self) -> MutexGuard<'_, Connection> {
        // A panic while writing leaves SQLite's own transaction to roll back.
        self.connection
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    pub fn create_job(&self, record: &JobRecord) -> Result<(), StoreError> {
        let limits =
            serde_json::to_string(&record.limits).map_err(|e| StoreError::Failed(e.to_string()))?;
        self.lock().execute(
            "INSERT INTO jobs (id, serial, created_unix_ms, online, body, limits, seed) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![
                record.id,
                to_i64(record.serial),
                to_i64(record.created_unix_ms),
                record.online,
                record.body,
                limits,
                // A seed is any u64: kept as its bit pattern.
                record.seed as i64,
            ],
        )?;
        Ok(())
    }

    pub fn accept_load(&self, id: &str, load: &LoadRecord) -> Result<(), StoreError> {
        self.lock().execute(
            "INSERT INTO loads (job_id, version, body, optimum) VALUES (?1, ?2, ?3, ?4)",
            params![id, to_i64(load.version), load.body, load.optimum],
        )?;
        Ok(())
    }

    pub fn load_taken(&self, id: &str, version: u64, generation: u64) -> Result<(), StoreError> {
        self.lock().execute(
            "UPDATE loads SET generation = ?3 WHERE job_id = ?1 AND version = ?2",
            params![id, to_i64(version), to_i64(generation)],
        )?;
        Ok(())
    }

    pub fn parked(&self, id: &str, generation: u64) -> Result<(), StoreError> {
        self.lock().execute(
            "UPDATE jobs SET parked_generation = ?2 WHERE id = ?1",
            params![id, to_i64(generation)],
        )?;
        Ok(())
    }

    pub fn cancel(&self, id: &str, generation: u64) -> Result<(), StoreError> {
        self.lock().execute(
            "INSERT OR IGNORE INTO cancels (job_id, generation) VALUES (?1, ?2)",
            params![id, to_i64(generation)],
        )?;
        Ok(())
    }

    pub fn finish(
        &self,
        id: &str,
        state: &str,
        finished_unix_ms: u64,
        record: &FinalRecord,
    ) -> Result<(), StoreError> {
        let mut blob = Vec::new();
        ciborium::into_writer(record, &mut blob)
            .map_err(|error| StoreError::Failed(error.to_string()))?;
        self.lock().execute(
            "INSERT OR REPLACE INTO finals (job_id, state, finished_unix_ms, record) \
             VALUES (?1, ?2, ?3, ?4)",
            params![id, state, to_i64(finished_unix_ms), blob],
        )?;
        Ok(())
    }

    /// Deletes a job whose retention has passed (its loads, cancel and final go with it).
    pub fn forget(&self, id: &str) -> Result<(), StoreError> {
        self.lock()
            .execute("DELETE FROM jobs WHERE id = ?1", params![id])?;
        Ok(())
    }

    /// Every job kept, by serial.
    pub fn read_all(&self) -> Result<Vec<StoredJob>, StoreError> {
        let connection = self.lock();
        let mut jobs = Vec::new();
        let mut statement = connection.prepare(
            "SELECT id, serial, created_unix_ms, online, body, limits, seed, parked_generation \
             FROM jobs ORDER BY serial",
        )?;
        let rows = statement.query_map([], |row| {
            Ok((
                row.get::<_, String>(0)?,
                row.get::<_, i64>(1)?,
                row.get::<_, i64>(2)?,
                row.get::<_, bool>(3)?,
                row.get::<_, Vec<u8>>(4)?,
                row.get::<_, String>(5)?,
                row.get::<_, i64>(6)?,
                row.get::<_, Option<i64>>(7)?,
            ))
        })?;
        for row in rows {
            let (id, serial, created, online, body, limits, seed, parked) = row?;
            let limits: AdmittedLimits = serde_json::from_str(&limits)
                .map_err(|error| StoreError::Failed(format!("job {id}'s limits: {error}")))?;
            jobs.push(StoredJob {
                job: JobRecord {
                    id,
                    serial: to_u64(serial),
                    created_unix_ms: to_u64(created),
                    online,
                    body,
                    limits,
                    seed: seed as u64,
                },
                parked_generation: parked.map(to_u64),
                loads: Vec::new(),
                cancel_generation: None,
                finished: None,
            });
        }
        drop(statement);
        for stored in &mut jobs {
            let id = stored.job.id.clone();
            let mut loads = connection.prepare_cached(
                "SELECT version, body, optimum, generation FROM loads WHERE job_id = ?1 \
                 ORDER BY version",
            )?;
            stored.loads = loads
                .query_map(params![id], |row| {
                    Ok(LoadRecord {
                        version: to_u64(row.get(0)?),
                        body: row.get(1)?,
                        optimum: row.get(2)?,
                        generation: row.get::<_, Option<i64>>(3)?.map(to_u64),
                    })
                })?
                .collect::<Result<_, _>>()?;
            stored.cancel_generation = connection
                .query_row(
                    "SELECT generation FROM cancels WHERE job_id = ?1",
                    params![id],
                    |row| row.get::<_, i64>(0),
                )
                .optional()?
                .map(to_u64);
            stored.finished = connection
                .query_row(
                    "SELECT state, finished_unix_ms, record FROM finals WHERE job_id = ?1",
                    params![id],
                    |row| {
                        Ok((
                            row.get::<_, String>(0)?,
                            row.get::<_, i64>(1)?,
                            row.get::<_, Vec<u8>>(2)?,
                        ))
                    },
                )
                .optional()?
                .map(|(state, finished, blob)| {
                    let record = ciborium::from_reader::<FinalRecord, _>(blob.as_slice())
                        .map_err(|error| error.to_string());
                    (state, to_u64(finished), record)
                });
        }
        Ok(jobs)
    }

    /// Bytes the store's files take on disk (the database and its write-ahead log).
    pub fn bytes_on_disk(&self) -> u64 {
        let size = |path: PathBuf| std::fs::metadata(path).map_or(0, |meta| meta.len());
        let mut wal = self.file.clone().into_os_string();
        wal.push("-wal");
        size(self.file.clone()) + size(PathBuf::from(wal))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(id: &str, serial: u64) -> JobRecord {
        JobRecord {
            id: id.to_owned(),
            serial,
            created_unix_ms: 1,
            online: true,
            body: br#"{"problem": {}}"#.to_vec(),
            limits: AdmittedLimits::of(&Limits::default()),
            seed: u64::MAX,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("grasp-store-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn records_come_back_as_written_and_a_forgotten_job_takes_its_records_along() {
        let dir = scratch("roundtrip");
        let store = Store::open(&dir, "node-a").unwrap();
        store.create_job(&record("node-a.1", 1)).unwrap();
        store.create_job(&record("node-a.2", 2)).unwrap();
        let load = LoadRecord {
            version: 1,
            body: b"{}".to_vec(),
            optimum: "{}".to_owned(),
            generation: None,
        };
        store.accept_load("node-a.1", &load).unwrap();
        store.load_taken("node-a.1", 1, 41).unwrap();
        store.parked("node-a.1", 77).unwrap();
        store.cancel("node-a.1", 80).unwrap();
        store.forget("node-a.2").unwrap();
        drop(store);
        let store = Store::open(&dir, "node-a").unwrap();
        let jobs = store.read_all().unwrap();
        assert_eq!(jobs.len(), 1);
        assert_eq!(jobs[0].job.seed, u64::MAX, "a seed keeps all 64 bits");
        assert_eq!(jobs[0].loads[0].generation, Some(41));
        assert_eq!(jobs[0].parked_generation, Some(77));
        assert_eq!(jobs[0].cancel_generation, Some(80));
        assert!(
            matches!(
                Store::open(&dir, "node-b"),
                Err(OpenError::OtherReplica { .. })
            ),
            "another replica's directory is refused"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_file_that_is_not_ours_is_refused() {
        let dir = scratch("foreign");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(FILE_NAME), b"not a database at all, just text").unwrap();
        let error = Store::open(&dir, "node-a").err().expect("refused");
        assert!(error.to_string().contains("damaged"), "{error}");
        std::fs::remove_file(dir.join(FILE_NAME)).unwrap();
        let other = Connection::open(dir.join(FILE_NAME)).unwrap();
        other.execute_batch("CREATE TABLE t (x);").unwrap();
        drop(other);
        let error = Store::open(&dir, "node-a").err().expect("refused");
        assert!(matches!(error, OpenError::Foreign { .. }), "{error}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
