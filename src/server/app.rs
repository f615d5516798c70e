//! The state every handler shares ([`App`]): the configuration, the workers, the jobs
//! and their streams, the batch capacity and buffers, the metrics and the shutdown.

use std::sync::Arc;

use super::batch_capacity::BatchCapacity;
use super::buffers::BodyBuffers;
use super::config::Config;
use super::events::Streams;
use super::jobs::Jobs;
use super::metrics::Metrics;
use super::shutdown::Shutdown;
use super::store::{OpenError, Store};
use super::workers::Workers;

/// What every handler shares.
#[derive(Clone)]
pub struct App(Arc<Shared>);

pub struct Shared {
    pub(super) config: Config,
    pub(super) workers: Workers,
    pub(super) jobs: Arc<Jobs>,
    pub(super) streams: Streams,
    pub(super) batches: BatchCapacity,
    /// Batch bodies' buffers, kept for the next batch.
    pub(super) body_buffers: Arc<BodyBuffers>,
    pub(super) metrics: Arc<Metrics>,
    pub(super) shutdown: Shutdown,
}

impl std::ops::Deref for App {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl App {
    /// The shared state, with the job store of `config.data_dir` opened (refused when
    /// it is not usable: see [`OpenError`]).
    pub(super) fn new(config: Config) -> Result<App, OpenError> {
        let store = match &config.data_dir {
            Some(dir) => Some(Arc::new(Store::open(dir, config.node_id.as_str())?)),
            None => None,
        };
        let metrics = Arc::new(Metrics::new());
        let workers = Workers::with_fairness(config.workers, config.queue, config.fairness)
            .counting_yields(metrics.worker_yields());
        #[cfg(feature = "test-hooks")]
        let workers = workers.with_stall(config.debug_stall);
        Ok(App(Arc::new(Shared {
            workers,
            jobs: Arc::new(Jobs::new(&config, store)),
            streams: Streams::new(config.max_streams),
            batches: BatchCapacity::new(config.batch_capacity),
            body_buffers: Arc::new(BodyBuffers::new(config.max_batch_bytes)),
            metrics,
            shutdown: Shutdown::default(),
            config,
        })))
    }
}
