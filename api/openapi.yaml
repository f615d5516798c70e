openapi: 3.1.0
info:
  title: grasp-force
  version: 0.1.0
  summary: Contact forces a multi-fingered gripper must apply to hold an object.
  description: |
    Solve grasp problems exactly (a certified second-order cone solve) or with the
    paper's Evolutionary Programming (EP) solver, run EP jobs whose progress streams as
    server-sent events, and change a running job's load online.

    Every error is `application/problem+json` (RFC 9457). Its `type` is
    `urn:grasp-force:problem:<slug>`; the slugs are listed in `ProblemDetails`.
    Validation errors carry `field`, the JSON path of the offending field
    (`problem.contacts[2].normal`; a missing field is named itself, e.g. `problem`), and a
    `detail` that repeats it and says what is expected in the API's terms ("expected a
    whole number >= 0; got 1.5"). A body that is not JSON (`malformed-json`) has no
    `field`: its `detail` gives the line and column where it stops being JSON.

    Integer fields take any JSON number with an integral value (`1e9`, `1000.0`, as JSON
    Schema counts integers); a fraction, a negative value or one beyond the field's range
    is refused, naming the field. A value the server lowers to its own limit
    (`solver.max_generations` above `--max-generations`, `solver.time_limit_ms` above the
    wall-time cap of a solve or a job) is used lowered, and the answer says so in
    `limits_applied`; a population above `--max-population` is refused instead.

    An optional field inside a problem, a load or a solver block sent as `null` is the
    same as one left out; `solver` and `online` themselves, when sent, must be an object
    and a boolean.

    Shutdown (SIGTERM or SIGINT): the server stops accepting, `/readyz` turns 503, new
    work gets 503 `shutting-down`, jobs are cancelled and event streams end (`done`, or
    `shutdown`); with `--data-dir` jobs are not cancelled: they are kept and go on at
    the next start (streams end with `shutdown`, `resumes: true`).

    Durable jobs (`--data-dir`): `POST /v1/jobs`, `PUT .../load` and `DELETE` are
    answered only once what they change is written and synced; when it cannot be (a
    full disk) they answer 503 `storage-full` (or `storage-failed`) with `Retry-After`,
    and nothing was changed. When `--shutdown-grace-secs` has passed, every request still waiting for
    solver work (queued, or on a solver thread that has not returned) is answered 503
    `shutting-down` with `Retry-After`, and the process exits, without waiting for that
    thread, within the grace plus a fraction of a second.

    A body whose `Content-Length` exceeds the server's limit gets 413 at once, before any
    `100 Continue`. With `--probe-addr` the server also serves `/healthz` and `/readyz`
    (only those) on a second address with a connection bound of its own, so that they
    answer even when clients hold every connection `--max-connections` allows.
  license:
    name: see the repository
servers:
  - url: http://127.0.0.1:8080
tags:
  - name: solve
  - name: jobs
  - name: operations
  - name: viewer
paths:
  /v1/solve:
    post:
      tags: [solve]
      operationId: solve
      summary: Solve a request and answer with its Solution.
      description: |
        Any method. A solve is bounded by `solver.time_limit_ms`, capped by the
        server's configured maximum (and set to it when absent); `max_generations` is
        capped the same way. An EP the limit stops answers `time_limit` with its best; an
        exact solve it stops has certified nothing and is a 422 naming
        `solver.time_limit_ms`. An infeasible problem is not an error: it answers 200 with
        `status: infeasible` and `closest`.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/SolveRequest' }
      responses:
        '200':
          description: The answer, with its residuals.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Solution' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '408': { $ref: '#/components/responses/BodyTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Invalid' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/batch:
    post:
      tags: [solve]
      operationId: scoreBatch
      summary: Score many candidate grasps in one call, and rank them.
      description: |
        Each candidate (a problem, as `/v1/solve` takes under `problem`) is parsed,
        validated and solved on its own with the batch's `solver`, on as many workers
        as are free: one bad candidate never fails the batch (its result is an error
        naming the field by its path, `candidates[3].contacts[1].normal`); only a bad
        envelope is a 4xx. The batch holds its size in the server's batch capacity
        (`--batch-capacity` candidates in flight; 503 with Retry-After when it does not
        fit) and at most `--max-batch` candidates (422 beyond); its body may be up to
        `--max-batch-bytes`. A client that closes the connection stops the batch: no
        candidate is started after it has gone. Each candidate is admitted as the same
        request on `/v1/solve` is (the same limits, `limits_applied` and answer; one over a
        limit is an error result naming the field the 422 of `/v1/solve` names) and bounded
        as that solve is: `solver.time_limit_ms` (capped as on `/v1/solve`) applies per
        candidate, counted from when a worker takes it, to its solve and its measures. An
        exact solve it stops is an error result naming `solver.time_limit_ms`; measures it
        stops after the solve are left out, and the result has status `time_limit`, the
        solve's evidence, and a `detail` naming the measures left out and the solve's own
        status.

        With `Accept: application/x-ndjson` the results stream as they finish, one JSON
        object a line (`BatchResult`, in any order, each with its `index`), and a last
        line `BatchClosing` with the ranking; otherwise the answer is one JSON object
        (`BatchAnswer`) with every result in input order.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/BatchRequest' }
      responses:
        '200':
          description: One result per candidate, and the ranking.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/BatchAnswer' }
            application/x-ndjson:
              schema:
                description: One `BatchResult` a line as each finishes, then one `BatchClosing` line.
                type: string
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '408': { $ref: '#/components/responses/BodyTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Invalid' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/jobs:
    get:
      tags: [jobs]
      operationId: listJobs
      summary: The jobs this server knows, newest first, a page at a time.
      description: |
        Live jobs and, for their retention time, finished ones, newest first. Filter by
        state with `state` (repeat it or separate states by commas; a job matches any of
        them). A page holds at most `limit` jobs (default 50, at most 500); when more
        follow, `links.next` is the next page's URL path (its `cursor` is opaque: follow
        the link). A job created after the first page was read does not appear on later
        pages. The list is this replica's: behind a proxy, `node` picks the replica (its
        links carry `node=`, so later pages come from the same one).
      parameters:
        - name: node
          in: query
          required: false
          description: 'This replica''s node id (`--node-id`); another one is refused (422 at `node`). A proxy routes the request by it.'
          schema: { type: string }
        - name: state
          in: query
          required: false
          description: Only jobs in these states (comma-separated, or the parameter repeated).
          style: form
          explode: true
          schema:
            type: array
            items: { $ref: '#/components/schemas/JobState' }
        - name: limit
          in: query
          required: false
          description: Jobs per page.
          schema: { type: integer, minimum: 1, maximum: 500, default: 50 }
        - name: cursor
          in: query
          required: false
          description: Where a page continues; from a previous page's `links.next`.
          schema: { type: string, pattern: '^j[0-9a-f]{1,16}$' }
      responses:
        '200':
          description: One page of jobs.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/JobList' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '422': { $ref: '#/components/responses/Invalid' }
    post:
      tags: [jobs]
      operationId: createJob
      summary: Start an EP job.
      description: |
        The job is queued for a worker and runs the EP (`solver.method` may be omitted
        or `ep`). With `online: true` the job stays alive after it converges, parked
        without using CPU, until a new load arrives (`PUT .../load`), it is cancelled, or
        the server's idle timeout passes. A job's `time_limit_ms` and `max_generations`
        are capped by the server (and set to the cap when absent); the EP counts them from
        the job's start and again from each new load. The run's estimated memory counts
        against the server's job memory budget while the job lives (503 when full); a
        DELETE stops the run within one candidate evaluation.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/JobRequest' }
      responses:
        '201':
          description: Created; the body is the job's state.
          headers:
            Location:
              description: The job's URL path.
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
          links:
            GetJob: { $ref: '#/components/links/GetJob' }
            WatchJob: { $ref: '#/components/links/WatchJob' }
            SetJobLoad: { $ref: '#/components/links/SetJobLoad' }
            CancelJob: { $ref: '#/components/links/CancelJob' }
            GetJobHistory: { $ref: '#/components/links/GetJobHistory' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '408': { $ref: '#/components/responses/BodyTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Invalid' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/jobs/{id}:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: getJob
      summary: A job's state, progress, best forces so far, and final Solution.
      responses:
        '200':
          description: The job.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
          links:
            WatchJob: { $ref: '#/components/links/WatchJob' }
            SetJobLoad: { $ref: '#/components/links/SetJobLoad' }
            CancelJob: { $ref: '#/components/links/CancelJob' }
            GetJobHistory: { $ref: '#/components/links/GetJobHistory' }
        '404': { $ref: '#/components/responses/NotFound' }
        '503': { $ref: '#/components/responses/Unavailable' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
    delete:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a job.
      description: |
        The solver stops within one candidate evaluation; watchers get `done` with state
        `cancelled`. The answer says what happened: the job's state after the cancel,
        `cancelled` once it has stopped (the server waits up to 200 ms for that), or
        `cancelling` while the solver stops, which the next GET shows until it has
        (then `cancelled`). A job that finished on its own meanwhile shows how it ended.
      responses:
        '202':
          description: Cancelled, or cancelling.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Job' }
          links:
            GetJob: { $ref: '#/components/links/GetJob' }
            WatchJob: { $ref: '#/components/links/WatchJob' }
        '404': { $ref: '#/components/responses/NotFound' }
        '503': { $ref: '#/components/responses/Unavailable' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '409': { $ref: '#/components/responses/Conflict' }
  /v1/jobs/{id}/events:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: watchJob
      summary: The job's live event stream (server-sent events).
      description: |
        First a `snapshot` (the job's state, as GET shows it, with its convergence
        `history`, as `GET .../history` shows it), then `progress` per generation, `load`
        when the EP takes a new load, `converged` each time the stop criterion is met,
        and `done` with the final Solution, after which the stream ends. Every event has
        an `id`, the job's event sequence number; they increase (a finished job's
        snapshot takes the id before its `done`). A watcher too slow to keep up (the
        server keeps each job's last `--stream-buffer` events; with many watchers, each
        takes at most its share of them, but at least 16, per wake-up) skips to the
        latest event and gets `lagged` with how many it skipped; events are delivered in bursts: a job's watchers are
        woken every millisecond per watcher (one watcher every millisecond, 64 every
        64 ms, at most every second), so that together they cost the solver a bounded
        share of the CPU however many they are.

        A client reconnecting with `Last-Event-ID` (as `EventSource` does) gets, without
        a snapshot, every event after that one while the server still holds them, then
        the live events; if it no longer holds them (or never sent that id), the stream
        starts afresh with a `snapshot`, whose `history` stands for what was missed. A
        client that has seen the `done` of a finished job gets 204 (which tells an
        `EventSource` to stop reconnecting).

        `shutdown` ends a stream when the server stops; without `--data-dir` it has an id
        of its own, one more than the last event's; with it (`resumes: true`) it has no
        id, and the job's events go on after the restart: a client reconnecting with
        `Last-Event-ID` continues without a gap or a duplicate (the server waits, up to
        30 s, for a restored job's run to publish that id again). While a restored job
        is being replayed, its endpoints answer 503 `job-restoring` with `Retry-After`. Idle streams carry keep-alive comments. The `data`
        of each event is JSON; `JobEvent` gives its schema for each event name.
      parameters:
        - name: Last-Event-ID
          in: header
          required: false
          description: The id of the last event the client received, a whole number (422 otherwise).
          schema: { type: string, pattern: '^[0-9]{1,19}$' }
        - name: every
          in: query
          required: false
          description: At most one `progress` event per window of this many generations, the first the watcher sees in it (the generations divisible by it, unless the watcher lagged behind and skipped them); a watcher that skipped events gets `lagged` just before the next event it is sent, so no more `lagged` than other events.
          schema: { type: integer, minimum: 1, default: 1 }
      responses:
        '200':
          description: The event stream.
          content:
            text/event-stream:
              # Under OpenAPI 3.1 the schema of an event stream describes each event.
              schema: { $ref: '#/components/schemas/JobEvent' }
        '204':
          description: The client has seen the finished job's `done` (`Last-Event-ID`); nothing more will come.
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '422': { $ref: '#/components/responses/Invalid' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/jobs/{id}/history:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: getJobHistory
      summary: The job's convergence history, for drawing its curve.
      description: |
        Per load version (`loads`, oldest first): the load and, for a load set by PUT,
        its certified optimum; every improvement of the answer as it stands and a trace
        of every `stride`-th generation (together at most 2048 points; when they fill,
        the stride doubles and, if improvements alone fill them, every other earlier
        improvement goes: `thinned`); the last generation (`latest`); and how the EP
        converged under it. `finished` is how the job ended. The 8 latest load versions
        keep their points, older ones their summary; beyond 64 load versions the oldest
        are dropped (`dropped_loads`). Finished jobs keep their history as long as they
        are retained; it counts against the job memory budget.
      responses:
        '200':
          description: The history.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/JobHistory' }
        '404': { $ref: '#/components/responses/NotFound' }
        '503': { $ref: '#/components/responses/Unavailable' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /v1/jobs/{id}/load:
    parameters:
      - $ref: '#/components/parameters/JobId'
    put:
      tags: [jobs]
      operationId: setJobLoad
      summary: A new load for a running or parked online job.
      description: |
        The EP keeps its population and re-converges from it. The answer carries the
        load's version (the job's first load is 0), which the job's `progress` and
        `converged` events carry, and the exact Solution for the new load, so a planner
        has a certified answer at once. A load superseded by another before the EP's
        next generation is skipped.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/Load' }
      responses:
        '200':
          description: Accepted.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/LoadAccepted' }
          links:
            GetJob:
              operationId: getJob
              parameters: { id: '$request.path.id' }
            WatchJob:
              operationId: watchJob
              parameters: { id: '$request.path.id' }
        '400': { $ref: '#/components/responses/BadRequest' }
        '404': { $ref: '#/components/responses/NotFound' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '409': { $ref: '#/components/responses/Conflict' }
        '408': { $ref: '#/components/responses/BodyTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Invalid' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/openapi.yaml:
    get:
      tags: [operations]
      operationId: openapi
      summary: This document.
      responses:
        '200':
          description: The contract.
          content:
            application/yaml:
              # The schema describes the YAML document as a YAML reader gives it (a
              # mapping with these keys), without a `type`: a client generator that
              # reads YAML as text (openapi-python-client, configured by
              # scripts/openapi-client-config.yaml) then hands the text over as it came.
              schema:
                description: The OpenAPI document, as YAML.
                required: [openapi, info, paths, components]
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /v1/examples:
    get:
      tags: [operations]
      operationId: listExamples
      summary: The example problems shipped with the server (the viewer offers them).
      responses:
        '200':
          description: Each example's name, title, number of contacts, and the problem itself, ready to send as a request's `problem`.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/ExampleList' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /:
    get:
      tags: [viewer]
      operationId: viewer
      security: []
      summary: The viewer page (HTML), served with a strict Content-Security-Policy; needs no token (it asks for one).
      responses:
        '200':
          description: The page.
          content:
            text/html:
              schema: { type: string }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /jobs/{id}:
    parameters:
      - { $ref: '#/components/parameters/JobId' }
    get:
      tags: [viewer]
      operationId: viewJob
      security: []
      summary: The viewer page opened on one job (a link to share); the page asks the API for the job, so an unknown id shows the API's 404 there.
      responses:
        '200':
          description: The page.
          content:
            text/html:
              schema: { type: string }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /assets/{path}:
    parameters:
      - name: path
        in: path
        required: true
        description: A file of the page (its scripts, styles, vendored libraries), which may contain `/`.
        schema: { type: string }
    get:
      tags: [viewer]
      operationId: viewerAsset
      security: []
      summary: One of the viewer page's files, embedded in the binary.
      responses:
        '200':
          description: The file, with its media type.
          content:
            text/javascript: { schema: { type: string } }
            text/css: { schema: { type: string } }
        '404':
          description: No such file (`asset-not-found`).
          content:
            application/problem+json:
              schema: { $ref: '#/components/schemas/ProblemDetails' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /healthz:
    get:
      tags: [operations]
      operationId: healthz
      security: []
      summary: Liveness.
      description: Also served on the probe listener (`--probe-addr`) when configured.
      responses:
        '200':
          description: Alive.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Health' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /readyz:
    get:
      tags: [operations]
      operationId: readyz
      security: []
      summary: Readiness; 503 while draining for shutdown, or while restoring jobs.
      description: >-
        Also served on the probe listener (`--probe-addr`) when configured. With
        `--data-dir`, 503 `not-ready` after a start until every job kept in the data
        directory is restored (replayed to where it stood); `/healthz` answers meanwhile.
      responses:
        '200':
          description: Ready for work.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Health' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus text exposition.
      description: |
        `grasp_force_http_requests_total{route,method,status}`,
        `grasp_force_solve_duration_seconds{method,endpoint}` (histogram),
        `grasp_force_jobs{state}`, `grasp_force_jobs_created_total`,
        `grasp_force_workers`, `grasp_force_workers_busy`, `grasp_force_queue_capacity`,
        `grasp_force_queued`, `grasp_force_queued_short`, `grasp_force_worker_yields_total`,
        `grasp_force_open_connections`, `grasp_force_open_streams`,
        `grasp_force_events_sent_total`, `grasp_force_events_skipped_total`,
        `grasp_force_rejected_total{reason}`, `grasp_force_draining`,
        `grasp_force_batch_candidates_total`, `grasp_force_batch_candidates_scored_total`,
        `grasp_force_batch_candidates_in_flight`, `grasp_force_batch_buffers_bytes`,
        `grasp_force_structured_programs_total{outcome}` (`ran`, `delegated`: conic programs
        the structured solver iterated on and handed to Clarabel, process-wide),
        `grasp_force_newton_solves_total{outcome}` (`answered`, `declined`: cold exact
        solves under objective `total` with friction cones whose first try, Newton steps on
        the dual from the least-norm multipliers, was certified, or left them to the
        interior-point solver, process-wide) and
        `grasp_force_exact_fallbacks_total` (exact solves Clarabel answered again because the
        structured solver's answer was not certified, process-wide).
      responses:
        '200':
          description: The metrics.
          content:
            text/plain:
              schema: { type: string }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
security:
  # Open unless the server runs with a token (`--token` / GRASP_FORCE_TOKEN); then every
  # operation but the health checks needs it.
  - {}
  - bearer: []
components:
  # The job operations a created (or fetched) job leads to, so that a client (and a
  # stateful contract test) can follow a job from its creation to its end.
  links:
    GetJob:
      operationId: getJob
      parameters: { id: '$response.body#/id' }
    WatchJob:
      operationId: watchJob
      parameters: { id: '$response.body#/id' }
    SetJobLoad:
      operationId: setJobLoad
      parameters: { id: '$response.body#/id' }
    CancelJob:
      operationId: cancelJob
      parameters: { id: '$response.body#/id' }
    GetJobHistory:
      operationId: getJobHistory
      parameters: { id: '$response.body#/id' }
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: "The server's `--token`, when it has one, as `Authorization: Bearer <token>`; the scheme name is case-insensitive (`bearer`, `BEARER`; RFC 7235)."
  parameters:
    JobId:
      name: id
      in: path
      required: true
      description: 'The job id as created: `{node id}.{16 hex digits}` (`JobIdentifier`); any other text names no job (404).'
      schema: { type: string }
  responses:
    Unauthorized:
      description: 'The server has a token and the request did not present it (`unauthorized`); `WWW-Authenticate` says how.'
      headers:
        WWW-Authenticate:
          schema: { type: string }
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    BadRequest:
      description: 'The body is not JSON (`malformed-json`), could not be read (`unreadable-body`), or the query is invalid (`invalid-query`).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    Invalid:
      description: 'The JSON is not a valid request (`invalid-request`): a wrong type, an unknown or missing field, a bad value, a limit exceeded (among them an EP run whose estimated memory exceeds the server''s `--max-run-bytes`: `field` is then `problem.contacts` when the grasp alone does not fit, else `solver.max_population` or `solver.population`). `field` names it.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    UnsupportedMediaType:
      description: 'The body is not sent as `application/json` (`unsupported-media-type`).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    BodyTimeout:
      description: 'The body did not arrive within the configured read timeout once the headers were in (`body-timeout`); the server closes the connection.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    PayloadTooLarge:
      description: 'The body exceeds the configured limit (`payload-too-large`); a declared `Content-Length` over it is refused before the body is read (no `100 Continue`).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    NotFound:
      description: 'No such job (`job-not-found`) or route (`not-found`). The detail names the id only when it has the shape of this server''s ids (at most 32 letters and digits); a longer id is never echoed.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    MethodNotAllowed:
      description: 'The path exists but not with this method (`method-not-allowed`); `Allow` lists the methods.'
      headers:
        Allow:
          schema: { type: string }
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    Conflict:
      description: 'The job has finished (`job-finished`).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    Unavailable:
      description: 'Every worker is busy and the queue is full, or too many jobs are alive, or the jobs hold the server''s job memory budget (`--job-memory-bytes`; `overloaded`); too many event streams (`too-many-streams`); the server is draining (`shutting-down`), or its shutdown grace period ended while this request waited for solver work (`shutting-down`: the work is abandoned); with `--data-dir`: the job is still being restored after a restart (`job-restoring`), or the change could not be stored (`storage-full` on a full disk, `storage-failed`), nothing changed; behind the proxy, the job''s replica does not answer (`replica-unavailable`: restarting, draining or gone). Retry after `Retry-After` seconds when given.'
      headers:
        Retry-After:
          schema: { type: integer }
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
    Internal:
      description: 'The solver failed (`internal`): a bug, never the input.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/ProblemDetails' }
  schemas:
    Vector3:
      type: array
      items: { type: number }
      minItems: 3
      maxItems: 3
    Direction:
      description: A 3-vector with a non-zero entry; normalised on input.
      type: array
      items: { type: number }
      minItems: 3
      maxItems: 3
      contains: { not: { const: 0 } }
    Contact:
      type: object
      additionalProperties: false
      required: [position, normal, friction]
      # A tangent is required when the two friction coefficients differ, which JSON
      # Schema cannot state (an equal pair is isotropic friction and needs none); the
      # server answers a missing one with 422 at `contacts[i].tangent`.
      properties:
        position: { $ref: '#/components/schemas/Vector3' }
        normal:
          $ref: '#/components/schemas/Direction'
          description: The inward normal (the direction the finger pushes).
        tangent:
          oneOf:
            - { $ref: '#/components/schemas/Direction' }
            - { type: 'null' }
          description: >-
            The first principal friction axis, not parallel to the normal; required when
            friction is orthotropic (two different coefficients). Without one, the
            tangent is the world axis least aligned with the normal, made orthogonal to
            it: under the pyramid friction model the pyramid is laid out from it, so a
            rotated problem gets the same answer under the pyramid only when every
            tangent is given (and rotated with it); under the cone, tangents or not.
        friction:
          description: >-
            mu, or [mu_1, mu_2] along the two principal axes. The number 0 is a
            frictionless contact (a palm, a slippery surface): its tangential force is 0
            and its normal force only pushes; an orthotropic pair keeps both coefficients
            above 0.
          oneOf:
            - { type: number, minimum: 0 }
            - type: array
              items: { type: number, exclusiveMinimum: 0 }
              minItems: 2
              maxItems: 2
        torsional_friction:
          description: >-
            gamma, a length (default 0: a point contact). Above 0 the contact is a soft
            finger: it also applies a torsion tau_n about its normal, inside the elliptic
            soft-finger cone sqrt((r_t1/mu_1)^2 + (r_t2/mu_2)^2 + (tau_n/gamma)^2) <= r_n
            (the limit-surface ellipsoid approximation). Above 0 on a frictionless contact
            (`friction` 0) it is refused (422 at this field).
          type: [number, 'null']
          minimum: 0
        max_normal_force:
          description: >-
            The most normal force the finger can apply, r_n <= max_normal_force (> 0;
            absent: unbounded). Its excess is a residual like the others.
          type: [number, 'null']
          exclusiveMinimum: 0
        joints:
          oneOf:
            - { $ref: '#/components/schemas/Joints' }
            - { type: 'null' }
    Joints:
      type: object
      additionalProperties: false
      required: [jacobian, torque_min, torque_max]
      description: 'torque_min <= J^T f <= torque_max, J the 3 x k (or 6 x k, first three rows used) fingertip Jacobian.'
      properties:
        jacobian:
          description: 3 or 6 rows, each of one entry per joint (1 to 32 joints).
          type: array
          minItems: 3
          maxItems: 6
          items:
            type: array
            minItems: 1
            maxItems: 32
            items: { type: number }
        torque_min: { type: array, items: { type: number } }
        torque_max: { type: array, items: { type: number } }
    Load:
      type: object
      additionalProperties: false
      required: [force]
      description: The external wrench on the object; moments about the object origin.
      properties:
        force: { $ref: '#/components/schemas/Vector3' }
        torque:
          oneOf:
            - { $ref: '#/components/schemas/Vector3' }
            - { type: 'null' }
        point:
          oneOf:
            - { $ref: '#/components/schemas/Vector3' }
            - { type: 'null' }
    Problem:
      type: object
      additionalProperties: false
      required: [contacts, load]
      properties:
        contacts:
          type: array
          items: { $ref: '#/components/schemas/Contact' }
          minItems: 1
        load: { $ref: '#/components/schemas/Load' }
    Solver:
      type: object
      additionalProperties: false
      properties:
        method: { type: [string, 'null'], enum: [exact, ep, null], default: exact }
        objective:
          description: >-
            `total` minimises sum_i (r_n^2 + r_t1^2 + r_t2^2 + (tau_n/L)^2), tau_n a soft
            finger's torsion and L the grasp's length (the farthest contact's distance
            from the mean contact position), so that the optimum does not change with a
            translation, a rotation or the units; the answer's `norm` is its square root.
            `normal` minimises sum_i r_n^2.
          type: [string, 'null']
          enum: [total, normal, null]
          default: total
        friction_model:
          default: cone
          oneOf:
            - { type: 'null' }
            - { type: string, enum: [cone] }
            - type: object
              additionalProperties: false
              required: [pyramid]
              properties:
                pyramid: { type: integer, minimum: 3, maximum: 64 }
        encoding:
          description: >-
            EP string encoding: `normal` (the paper's: one number per normal force),
            `null_space` (null-space coordinates of the grasp matrix: equilibrium exact),
            or `dual` (the equilibrium and torque multipliers). Default `dual` for
            objective `total`, `null_space` for `normal`.
          type: [string, 'null']
          enum: [normal, null_space, dual, null]
        # Unsigned 64-bit counts: a larger number is refused (422) naming the field.
        seed: { type: [integer, 'null'], minimum: 0, maximum: 18446744073709551615 }
        max_generations: { type: [integer, 'null'], minimum: 1, maximum: 18446744073709551615 }
        max_evaluations: { type: [integer, 'null'], minimum: 1, maximum: 18446744073709551615 }
        time_limit_ms: { type: [integer, 'null'], minimum: 1, maximum: 18446744073709551615 }
        population:
          description: At most the server's `--max-population`.
          type: [integer, 'null']
          minimum: 2
          maximum: 65536
        max_population:
          description: At least twice `population`, and at most the server's `--max-population`.
          type: [integer, 'null']
          minimum: 4
          maximum: 131072
        mutation_scale: { type: [number, 'null'], exclusiveMinimum: 0 }
        fitness_window: { type: [integer, 'null'], minimum: 1, maximum: 10000 }
        step_size:
          description: >-
            How the EP sets its mutation's deviation: `fitness` (the paper's eq. 11) or
            `self_adaptive` (a CMA-ES core). Default `fitness` for the `normal` encoding,
            `self_adaptive` otherwise (the `dual` encoding accepts only `self_adaptive`).
          type: [string, 'null']
          enum: [fitness, self_adaptive, null]
        weights:
          type: [object, 'null']
          additionalProperties: false
          required: [k1, k2, k3, k4, k5]
          properties:
            k1: { type: number, exclusiveMinimum: 0 }
            k2: { type: number, minimum: 0 }
            k3: { type: number, minimum: 0 }
            k4: { type: number, minimum: 0 }
            k5: { type: number, minimum: 0 }
    SolveRequest:
      type: object
      additionalProperties: false
      required: [problem]
      properties:
        problem: { $ref: '#/components/schemas/Problem' }
        solver: { $ref: '#/components/schemas/Solver' }
    JobRequest:
      type: object
      additionalProperties: false
      required: [problem]
      properties:
        problem: { $ref: '#/components/schemas/Problem' }
        solver:
          description: A job runs the EP, so `method` is `ep` or left out.
          allOf:
            - { $ref: '#/components/schemas/Solver' }
            - properties:
                method: { enum: [ep, null] }
        online: { type: boolean, default: false }
    ContactForce:
      type: object
      required: [normal_force, tangential, force]
      properties:
        normal_force: { type: number }
        tangential:
          type: array
          items: { type: number }
          minItems: 2
          maxItems: 2
        torsion:
          description: >-
            A soft finger's (`torsional_friction` above 0) moment tau_n about its normal
            (force times length, positive by the right hand about the normal); absent for
            a point or frictionless contact. No part of `force`; joint torques stay J^T f
            of the translational force.
          type: number
        force: { $ref: '#/components/schemas/Vector3' }
    Residuals:
      type: object
      required: [equilibrium, friction, torque]
      properties:
        equilibrium: { type: number, minimum: 0 }
        friction:
          description: >-
            The worst max(0, |(r_t1/mu_1, r_t2/mu_2)| - r_n) over the contacts; for a soft
            finger max(0, |(r_t1/mu_1, r_t2/mu_2, tau_n/gamma)| - r_n) (torsion included);
            for a frictionless contact the size of its tangential force |(r_t1, r_t2)| (or
            the pull -r_n, whichever is larger).
          type: number
          minimum: 0
        torque: { type: number, minimum: 0 }
        force_limit:
          description: >-
            The worst excess of a normal force over its contact's `max_normal_force`,
            max(0, r_n - max_normal_force), in force units, judged like `friction`;
            present only when some contact has a limit.
          type: number
          minimum: 0
    Closest:
      description: >-
        For an infeasible problem: the least unbalanced wrench any grasp inside the cones and
        torque limits leaves, the forces that leave it, and the checked proof that no grasp does
        better. Moments are about `about`, the grasp's centre (the mean contact position).
      type: object
      required: [residual, wrench, about, contacts]
      properties:
        residual:
          description: >-
            Norm of the unbalanced wrench in force units: its force, and its moment about
            the grasp's centre divided by the grasp's spread about it.
          type: number
        wrench:
          description: The unbalanced wrench G r - w, force then moment about `about`.
          type: array
          items: { type: number }
          minItems: 6
          maxItems: 6
        about:
          type: array
          items: { type: number }
          minItems: 3
          maxItems: 3
        contacts:
          type: array
          items: { $ref: '#/components/schemas/ContactForce' }
        certificate: { $ref: '#/components/schemas/FarkasCertificate' }
    FarkasCertificate:
      description: >-
        A Farkas certificate of infeasibility, checked by the library before it is reported:
        along `direction` (a unit wrench: force, then moment about `about` divided by `length`)
        every grasp inside the friction cones and torque limits whose contact forces are each at
        most `force_bound` produces less than the load needs. An exact certificate has
        `force_bound` 1.7976931348623157e308 (no grasp of any size).
      type: object
      required: [direction, about, length, force_bound]
      properties:
        direction:
          type: array
          items: { type: number }
          minItems: 6
          maxItems: 6
        about:
          type: array
          items: { type: number }
          minItems: 3
          maxItems: 3
        length: { type: number }
        force_bound: { type: number }
    Optimum:
      description: >-
        The exact solver's certified optimum for an EP answer: `norm` is the verified feasible
        optimum, `lower_bound` the dual's certified bound (no valid grasp does better), `gap`
        the answer's relative excess over `norm`. All three are about the objective's norm,
        which `of` names: the answer's `norm` (`||r||`) for objective `total`, its
        `normal_norm` (`||r_n||`) for objective `normal`.
      type: object
      required: [of, norm, lower_bound, gap]
      properties:
        of:
          type: string
          enum: [norm, normal_norm]
          description: The answer's field these numbers compare with.
        norm: { type: number }
        lower_bound: { type: number }
        gap: { type: number }
    Status:
      type: string
      enum: [optimal, infeasible, inaccurate, converged, generation_limit, evaluation_limit, time_limit, cancelled]
    Stage:
      description: >-
        Exact answers: the stage of the solve that answered. The stages run in this order,
        each answering or handing on to the next: `newton` (Newton steps on the dual from
        the least-norm multipliers, under objective `total` with friction cones; no
        interior-point run), `warm_newton` (the same from another load's optimal
        multipliers on the same grasp), `prepared_grasp` (the warm steps on the grasp kept
        prepared from the last load: no program built), `interior_point` (an
        interior-point run at the tight tolerances), `standard_tolerances` (again at the
        standard ones, when the tight answer was not certified), `refined_frame` (the
        program written in units of its optimum, when that is far below the load's
        scale), `polished` (an interior-point optimum taken to round-off by Newton steps
        on the dual), `closest_grasp` (no optimum was accepted: the closest grasp's
        program and the Farkas certificates answered; every `infeasible` answer, and an
        `inaccurate` one without an accepted optimum). The default conic solver, the
        structured one, covers the Newton stages too: an answer whose `detail` does not
        say "solved by Clarabel" is the structured path's, by its Newton steps when
        `stage` is one of the three Newton stages. `warm_newton` and `prepared_grasp`
        come from the library's warm solves of one grasp under many loads
        (`exact::Family`); a `/v1/solve` answer and a batch candidate are solved cold.
        Absent from EP answers.
      type: string
      enum: [newton, warm_newton, prepared_grasp, interior_point, standard_tolerances, refined_frame, polished, closest_grasp]
    Solution:
      type: object
      required: [status, method, objective, contacts, norm, normal_norm, residuals, feasible, elapsed_us]
      properties:
        status: { $ref: '#/components/schemas/Status' }
        method: { type: string, enum: [exact, ep] }
        objective: { type: string, enum: [total, normal] }
        encoding: { type: string, enum: [normal, null_space, dual] }
        contacts:
          type: array
          items: { $ref: '#/components/schemas/ContactForce' }
        norm: { type: number }
        normal_norm: { type: number }
        residuals: { $ref: '#/components/schemas/Residuals' }
        feasible:
          description: >-
            Every residual within 1e-9 of the problem's scales, in exact arithmetic (the
            check's own round-off accounted for). The same definition whatever the
            status: an `infeasible` answer is `feasible` when its closest grasp is within
            that tolerance (the load is within tolerance of one the grasp holds; `detail`
            says so).
          type: boolean
        iterations:
          description: >-
            Exact answers: the interior-point iterations of the program answered, or the
            Newton steps on the dual when those answered it (objective `total`, friction
            cones; no interior-point run).
          type: integer
          minimum: 0
        stage: { $ref: '#/components/schemas/Stage' }
        generations: { type: integer, minimum: 0 }
        evaluations: { type: integer, minimum: 0 }
        elapsed_us: { type: integer, minimum: 0 }
        closest: { $ref: '#/components/schemas/Closest' }
        optimum: { $ref: '#/components/schemas/Optimum' }
        lower_bound:
          description: >-
            Exact answers: a certified lower bound on the objective's norm (`norm` for objective
            `total`, `normal_norm` for `normal`) over every valid grasp, from a dual point the
            library checked; the optimum lies between it and this answer's norm. Under the cone
            model it holds for every grasp within the feasibility tolerance (as `feasible`
            answers are), so the intervals of two answers to one problem overlap. Never above
            that norm (where the forces, which pass the residual checks a hair outside the
            constraints, have a norm a hair below the dual's bound, the norm is given: itself a
            valid bound). `optimal` only when the two are within 1e-7 of the larger of the norm
            and the load's force scale.
          type: number
        detail:
          description: >-
            Why the answer is what it is, when that needs saying: an `inaccurate` or
            `infeasible` verdict's reasons, or for an exact answer that Clarabel solved
            because the default structured interior-point solver's answer was not certified,
            that and why ("solved by Clarabel: ...").
          type: string
        limits_applied:
          description: The request's fields the server lowered to its limits (absent when none was).
          type: array
          items: { $ref: '#/components/schemas/LimitApplied' }
    LimitApplied:
      description: >-
        A whole-number field of the request the server lowered to its limit
        (`solver.max_generations` to `--max-generations`, `solver.time_limit_ms` to
        `--solve-time-limit-ms` or `--job-time-limit-ms`): the run used `applied`.
      type: object
      required: [field, requested, applied]
      properties:
        field: { type: string }
        requested: { type: integer, minimum: 0 }
        applied: { type: integer, minimum: 0 }
    MaybeNumber:
      description: A number; null when not finite (JSON has no infinity).
      type: [number, 'null']
    GenerationRecord:
      type: object
      required: [generation, evaluations, population, best_energy, best_norm, best_normal_norm, violation, elapsed_ms]
      properties:
        generation: { type: integer, minimum: 0 }
        evaluations: { type: integer, minimum: 0 }
        population: { type: integer, minimum: 0 }
        best_energy: { $ref: '#/components/schemas/MaybeNumber' }
        best_norm: { $ref: '#/components/schemas/MaybeNumber' }
        best_normal_norm: { $ref: '#/components/schemas/MaybeNumber' }
        violation:
          $ref: '#/components/schemas/MaybeNumber'
          description: The worst residual of the best string.
        elapsed_ms: { type: number }
    Best:
      type: object
      description: The best forces found so far, with their evidence.
      required: [load_version, generation, contacts, norm, normal_norm, residuals, feasible]
      properties:
        load_version: { type: integer, minimum: 0 }
        generation: { type: integer, minimum: 0 }
        contacts:
          type: array
          items: { $ref: '#/components/schemas/ContactForce' }
        norm: { type: number }
        normal_norm: { type: number }
        residuals: { $ref: '#/components/schemas/Residuals' }
        feasible: { type: boolean }
    JobState:
      type: string
      enum: [queued, running, converged, cancelling, done, cancelled, failed]
      description: '`converged` is an online job parked after convergence, waiting for a new load; `cancelling` a job asked to stop whose solver has not yet (then `cancelled`).'
    JobLinks:
      type: object
      required: [self, events, load, history]
      properties:
        self: { type: string }
        events: { type: string }
        load: { type: string }
        history: { type: string }
    JobSummary:
      type: object
      required: [id, state, online, created_unix_ms, generation, load_version, best_norm, links]
      properties:
        id: { $ref: '#/components/schemas/JobIdentifier' }
        state: { $ref: '#/components/schemas/JobState' }
        online: { type: boolean }
        created_unix_ms: { type: integer, minimum: 0 }
        generation: { type: integer, minimum: 0 }
        load_version: { type: integer, minimum: 0 }
        best_norm:
          description: The best answer's norm so far (as `best.norm`), else the last generation's; null before the first generation.
          type: [number, 'null']
        links: { $ref: '#/components/schemas/JobLinks' }
    JobIdentifier:
      description: >-
        A job id: the node id of the replica that runs the job (`--node-id`: a DNS label,
        lowercase letters, digits and `-`, at most 63), a `.`, and 16 hex digits, e.g.
        `grasp-force-0.3f2a9c0d1e4b5a67`. Behind a proxy (deploy/nginx), the part before
        the `.` routes every request on the job to its replica.
      type: string
      pattern: '^[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?\.[0-9a-f]{16}$'
    JobList:
      type: object
      required: [jobs, links]
      properties:
        jobs:
          type: array
          items: { $ref: '#/components/schemas/JobSummary' }
        links:
          type: object
          required: [self, next]
          properties:
            self: { type: string }
            next:
              description: The next page, when more jobs follow.
              type: [string, 'null']
    HistoryPoint:
      type: object
      required: [generation, evaluations, best_energy, best_norm, best_normal_norm, violation, elapsed_ms, improved]
      properties:
        generation: { type: integer, minimum: 0 }
        evaluations: { type: integer, minimum: 0 }
        best_energy: { $ref: '#/components/schemas/MaybeNumber' }
        best_norm: { $ref: '#/components/schemas/MaybeNumber' }
        best_normal_norm: { $ref: '#/components/schemas/MaybeNumber' }
        violation: { $ref: '#/components/schemas/MaybeNumber' }
        elapsed_ms: { $ref: '#/components/schemas/MaybeNumber' }
        improved:
          description: The answer as it stands improved here (feasible beats infeasible, then a smaller violation, then a smaller norm); else a trace point.
          type: boolean
    Answer:
      type: object
      required: [status, norm, normal_norm, feasible]
      properties:
        status: { $ref: '#/components/schemas/Status' }
        norm: { $ref: '#/components/schemas/MaybeNumber' }
        normal_norm: { $ref: '#/components/schemas/MaybeNumber' }
        feasible: { type: boolean }
    Ending:
      description: An Answer and the generation it came at.
      allOf:
        - { $ref: '#/components/schemas/Answer' }
        - type: object
          required: [generation]
          properties:
            generation: { type: integer, minimum: 0 }
    LoadHistory:
      type: object
      required: [load_version, from_generation, load, optimum, generations, improvements, stride, thinned, points, latest, converged]
      properties:
        load_version: { type: integer, minimum: 0 }
        from_generation:
          type: integer
          minimum: 0
          description: The last generation run under the previous load (0 for the first).
        load: { $ref: '#/components/schemas/Load' }
        optimum:
          description: The load's certified optimum, when the server solved it -- a PUT's, or for the job's first load the EP's exact reference, once solved (null before, and when the job's limits stopped that solve).
          anyOf:
            - { $ref: '#/components/schemas/Answer' }
            - { type: 'null' }
        generations: { type: integer, minimum: 0, description: Generations run under this load. }
        improvements: { type: integer, minimum: 0, description: Improvements seen under this load, kept or thinned. }
        stride: { type: integer, minimum: 1 }
        thinned: { type: boolean }
        points:
          type: array
          maxItems: 2048
          items: { $ref: '#/components/schemas/HistoryPoint' }
        latest:
          anyOf:
            - { $ref: '#/components/schemas/HistoryPoint' }
            - { type: 'null' }
        converged:
          anyOf:
            - { $ref: '#/components/schemas/Ending' }
            - { type: 'null' }
    History:
      type: object
      required: [dropped_loads, loads, finished]
      properties:
        dropped_loads: { type: integer, minimum: 0 }
        loads:
          type: array
          maxItems: 64
          items: { $ref: '#/components/schemas/LoadHistory' }
        finished:
          description: How the job ended (null while it lives, and when it failed or was cancelled before its first generation).
          anyOf:
            - { $ref: '#/components/schemas/Ending' }
            - { type: 'null' }
    JobHistory:
      allOf:
        - { $ref: '#/components/schemas/History' }
        - type: object
          required: [id, state, links]
          properties:
            id: { $ref: '#/components/schemas/JobIdentifier' }
            state: { $ref: '#/components/schemas/JobState' }
            links: { $ref: '#/components/schemas/JobLinks' }
    Snapshot:
      description: The job as GET shows it, and its history.
      allOf:
        - { $ref: '#/components/schemas/Job' }
        - type: object
          required: [history]
          properties:
            history: { $ref: '#/components/schemas/History' }
    Job:
      type: object
      required: [id, state, online, created_unix_ms, generation, evaluations, load_version, load, problem, progress, best, solution, error, links]
      properties:
        id: { $ref: '#/components/schemas/JobIdentifier' }
        state: { $ref: '#/components/schemas/JobState' }
        online: { type: boolean }
        created_unix_ms: { type: integer, minimum: 0 }
        generation: { type: integer, minimum: 0 }
        evaluations: { type: integer, minimum: 0 }
        load_version:
          type: integer
          minimum: 0
          description: The load the EP works on (0 is the job's first).
        load:
          $ref: '#/components/schemas/Load'
        problem:
          description: The problem as it was sent (its load is the job's first; `load` is the one the EP works on now), so that a client opening the job alone can draw the grasp.
          $ref: '#/components/schemas/Problem'
        solver:
          description: The EP settings the job runs with, defaults filled in.
          type: object
          required: [objective, encoding, seed, max_generations, population]
          properties:
            objective: { type: string, enum: [total, normal] }
            encoding: { type: string, enum: [normal, null_space, dual] }
            seed: { type: integer, minimum: 0, maximum: 18446744073709551615 }
            max_generations: { type: integer, minimum: 1, maximum: 18446744073709551615 }
            population: { type: integer, minimum: 1 }
        progress:
          description: >-
            The last generation's record. When `best` is of the same generation (always once
            the job has converged or finished), its `best_norm` and `best_normal_norm` are
            `best`'s `norm` and `normal_norm`: one best norm per view. While the job runs,
            `best` is refreshed a few times a second and its `generation` says which one it is.
          anyOf:
            - { $ref: '#/components/schemas/GenerationRecord' }
            - { type: 'null' }
        best:
          anyOf:
            - { $ref: '#/components/schemas/Best' }
            - { type: 'null' }
        solution:
          description: The final Solution once finished (null if cancelled before it started).
          anyOf:
            - { $ref: '#/components/schemas/Solution' }
            - { type: 'null' }
        error:
          description: Why a failed job failed.
          type: [string, 'null']
        limits_applied:
          description: The request's fields the server lowered to its limits (absent when none was).
          type: array
          items: { $ref: '#/components/schemas/LimitApplied' }
        links: { $ref: '#/components/schemas/JobLinks' }
    BatchRequest:
      type: object
      additionalProperties: false
      required: [candidates]
      properties:
        candidates:
          description: The candidate grasps, each a `Problem`; at least one, at most the server's `--max-batch`. Each is validated on its own, so any JSON value is taken here, and one that is not a valid problem gets an error result (not a 4xx for the batch).
          type: array
          minItems: 1
          items:
            description: A `Problem` (see that schema), validated on its own.
        solver: { $ref: '#/components/schemas/Solver' }
        measures:
          description: 'Grasp-quality measures computed for each candidate (docs/quality.md defines them): `force_closure`, `load_margin`, `friction_margin`, `worst_case` (over `loads`) with the exact solver, and the Ferrari-Canny epsilons `epsilon_l1`, `epsilon_linf` on the true cones. Each comes with its evidence (certified brackets, Farkas certificates).'
          type: array
          items: { type: string, enum: [force_closure, load_margin, friction_margin, worst_case, epsilon_l1, epsilon_linf] }
        loads:
          description: The loads of `worst_case` (required by it, refused without it), at most 64 (422 beyond); each as a problem's `load`.
          type: array
          minItems: 1
          items: { $ref: '#/components/schemas/Load' }
        rank_by:
          description: 'What the ranking sorts by (default `norm`, also when null): `norm` and `normal_norm` smallest first, `load_margin` largest first (unbounded first), `friction_margin` and `worst_case` smallest first, `force_closure` the closure grasps first by their `worst_norm` smallest first (then those certified not closure), `epsilon_l1` and `epsilon_linf` by their certified `value` largest first; ties by index; a ranking by a measure computes it. Only candidates whose grasp holds the load (and that have the measure, decided: not `null` holds, not an `inaccurate` epsilon) are ranked.'
          anyOf:
            - { type: string, enum: [norm, normal_norm, load_margin, friction_margin, worst_case, force_closure, epsilon_l1, epsilon_linf] }
            - { type: 'null' }
        forces:
          description: Whether each result carries its contact forces (default false).
          type: boolean
        epsilon_tolerance:
          description: The largest relative width `(upper - lower) / upper` of the epsilon measures' certified brackets (default 1e-3); from 1e-6 to 1e-3 (422 naming `epsilon_tolerance` otherwise).
          type: number
          minimum: 0.000001
          maximum: 0.001
    BatchResult:
      description: One candidate's result, either its answer (`BatchScored`) or its error (`BatchError`).
      oneOf:
        - { $ref: '#/components/schemas/BatchScored' }
        - { $ref: '#/components/schemas/BatchError' }
    BatchScored:
      description: A solved candidate, its answer's status and evidence (a Solution without the solver's bookkeeping), the forces when asked for.
      type: object
      required: [index, status, norm, normal_norm, feasible, residuals]
      properties:
        index: { type: integer, minimum: 0 }
        status: { $ref: '#/components/schemas/Status' }
        norm: { type: number, minimum: 0 }
        normal_norm: { type: number, minimum: 0 }
        feasible: { type: boolean }
        residuals: { $ref: '#/components/schemas/Residuals' }
        stage:
          $ref: '#/components/schemas/Stage'
          description: An exact candidate's solve, the stage that answered it, as a single solve's answer names it (absent for the EP).
        contacts:
          type: array
          items: { $ref: '#/components/schemas/ContactForce' }
        measures: { $ref: '#/components/schemas/CandidateMeasures' }
        detail: { type: string }
        limits_applied:
          description: The request's fields the server lowered to its limits, as on `/v1/solve` (absent when none was).
          type: array
          items: { $ref: '#/components/schemas/LimitApplied' }
    BatchError:
      description: A candidate that was not scored, and why.
      type: object
      required: [index, error]
      properties:
        index: { type: integer, minimum: 0 }
        error: { $ref: '#/components/schemas/CandidateError' }
    CandidateError:
      description: 'Why the candidate was not scored, as problem details: `invalid-request` (status 422) naming the field by its path in the batch (`solver.time_limit_ms` for an exact solve its time limit stopped), `stopped` (503: the batch stopped before it), or `internal` (500).'
      type: object
      required: [type, title, status, detail]
      properties:
        type: { type: string }
        title: { type: string }
        status: { type: integer }
        detail: { type: string }
        field: { type: string }
    CandidateMeasures:
      description: The measures asked for, each with its evidence (docs/quality.md gives every field).
      type: object
      properties:
        force_closure: { $ref: '#/components/schemas/ForceClosure' }
        load_margin: { $ref: '#/components/schemas/LoadMargin' }
        friction_margin: { $ref: '#/components/schemas/FrictionMargin' }
        worst_case: { $ref: '#/components/schemas/WorstCase' }
        epsilon_l1: { $ref: '#/components/schemas/Epsilon' }
        epsilon_linf: { $ref: '#/components/schemas/Epsilon' }
    Epsilon:
      description: 'The Ferrari-Canny epsilon (radius of the largest ball about the origin in the grasp wrench space, normal forces at most 1 each for `epsilon_linf`, in sum for `epsilon_l1`), as a certified bracket: `lower` proved (a ball inside an inner polytope), `upper` the closed-form support `h(direction)`; exactly 0 with force closure''s certificate when the grasp is not force closure.'
      type: object
      required: [status, value, lower, upper, direction, width, tolerance, about, length, points, facets]
      properties:
        status: { type: string, enum: [bracketed, not_closure, inaccurate] }
        value: { type: number, minimum: 0, description: The radius certainly inside (`lower`). }
        lower: { type: number, minimum: 0 }
        upper: { type: number, minimum: 0 }
        direction:
          description: The unit wrench direction (force; moment about `about` over `length`) whose support is `upper`.
          type: array
          minItems: 6
          maxItems: 6
          items: { type: number }
        width: { type: number, minimum: 0, description: '`(upper - lower) / upper` when `bracketed`; 0 for `not_closure` (the value is exact, `upper` its round-off).' }
        tolerance: { type: number, description: The relative width the search aimed at. }
        about: { type: array, minItems: 3, maxItems: 3, items: { type: number } }
        length: { type: number }
        points: { type: integer, minimum: 0, description: Support points of the inner polytope. }
        facets: { type: integer, minimum: 0, description: Facets of the inner polytope. }
        certificate: { $ref: '#/components/schemas/FarkasCertificate' }
    UnitWrenchDirection:
      description: One of the 12 unit wrenches, a force along or a torque about an axis of the grasp's frame.
      type: string
      enum: ['+fx', '-fx', '+fy', '-fy', '+fz', '-fz', '+mx', '-mx', '+my', '-my', '+mz', '-mz']
    UnitWrench:
      description: How one unit wrench fared.
      type: object
      required: [direction, status]
      properties:
        direction: { $ref: '#/components/schemas/UnitWrenchDirection' }
        status: { $ref: '#/components/schemas/Status' }
        norm:
          description: When balanced, the least `||r||` that balances it, in force units.
          type: number
        certificate: { $ref: '#/components/schemas/FarkasCertificate' }
    ForceClosure:
      description: Whether every wrench can be balanced inside the friction cones (torque limits ignored), from the 12 unit wrenches.
      type: object
      required: [holds, failed, wrenches]
      properties:
        holds: { type: [boolean, 'null'] }
        failed:
          description: The unit wrenches certified not balanced.
          type: array
          items: { $ref: '#/components/schemas/UnitWrenchDirection' }
        worst_norm: { type: number }
        wrenches:
          description: Each unit wrench, in the order of `UnitWrenchDirection`.
          type: array
          items: { $ref: '#/components/schemas/UnitWrench' }
        about:
          type: array
          items: { type: number }
          minItems: 3
          maxItems: 3
        length: { type: number }
        force_unit: { type: number }
    LoadMargin:
      description: The largest multiple of the load held within the cones and torque limits.
      type: object
      required: [status, value, lower, upper, solves]
      properties:
        status: { type: string, enum: [bounded, unbounded, none, inaccurate] }
        value: { type: [number, 'null'] }
        lower: { type: [number, 'null'] }
        upper: { type: [number, 'null'] }
        certificate: { $ref: '#/components/schemas/FarkasCertificate' }
        least: { $ref: '#/components/schemas/LeastMultiple' }
        solves: { type: integer, minimum: 0 }
    LeastMultiple:
      description: The least multiple of the load held, when torque limits exclude zero forces.
      type: object
      properties:
        value: { type: number }
        lower: { type: number }
        upper: { type: number }
        certificate: { $ref: '#/components/schemas/FarkasCertificate' }
    FrictionMargin:
      description: 'The least factor `s` on every friction coefficient with which the load is held (docs/quality.md): each `mu` and a soft finger''s `torsional_friction` are multiplied by `s` (the torsional limit is friction too); a frictionless contact stays frictionless, force limits do not scale. `lower` is certified not to hold (`certificate`), `upper` (= `value`) checked to hold; `solves` counts the conic programs run.'
      type: object
      required: [status, value, lower, upper, tolerance, solves]
      properties:
        status: { type: string, enum: [found, frictionless, none, beyond, inaccurate] }
        value: { type: [number, 'null'] }
        lower: { type: [number, 'null'] }
        upper: { type: [number, 'null'] }
        certificate: { $ref: '#/components/schemas/FarkasCertificate' }
        tolerance: { type: number }
        solves: { type: integer, minimum: 0 }
    WorstCase:
      description: The largest optimal norm over the batch's `loads`, and which load has it.
      type: object
      required: [status, load, norms]
      properties:
        status: { $ref: '#/components/schemas/Status' }
        load: { type: integer, minimum: 0 }
        norm: { type: number }
        lower_bound: { type: number }
        norms: { type: array, items: { type: [number, 'null'] } }
        certificate: { $ref: '#/components/schemas/FarkasCertificate' }
    BatchSummary:
      type: object
      required: [candidates, scored, feasible, errors]
      properties:
        candidates: { type: integer, minimum: 1 }
        scored: { type: integer, minimum: 0, description: Candidates solved. }
        feasible: { type: integer, minimum: 0, description: Scored candidates whose grasp holds the load. }
        errors: { type: integer, minimum: 0, description: Candidates with an error instead of an answer. }
    BatchAnswer:
      type: object
      required: [results, ranking, summary, elapsed_ms]
      properties:
        results:
          type: array
          items: { $ref: '#/components/schemas/BatchResult' }
        ranking:
          description: The indices of the candidates that hold the load, best first by `rank_by` (ties by index).
          type: array
          items: { type: integer, minimum: 0 }
        summary: { $ref: '#/components/schemas/BatchSummary' }
        elapsed_ms: { type: number, minimum: 0 }
    BatchClosing:
      type: object
      required: [ranking, summary, elapsed_ms]
      properties:
        ranking:
          type: array
          items: { type: integer, minimum: 0 }
        summary: { $ref: '#/components/schemas/BatchSummary' }
        elapsed_ms: { type: number, minimum: 0 }
    ExampleList:
      type: object
      required: [examples]
      properties:
        examples:
          type: array
          items:
            type: object
            required: [name, title, contacts, problem]
            properties:
              name: { type: string }
              title: { type: string }
              contacts: { type: integer, minimum: 1 }
              problem: { $ref: '#/components/schemas/Problem' }
    LoadAccepted:
      type: object
      required: [load_version, optimum, links]
      properties:
        load_version: { type: integer, minimum: 1 }
        optimum: { $ref: '#/components/schemas/Solution' }
        links: { $ref: '#/components/schemas/JobLinks' }
    EventId:
      description: The job's event sequence number, in decimal.
      type: string
      pattern: '^[0-9]+$'
    JobEvent:
      description: >-
        One event of a job's stream: its name (`event`), its `id`, and its `data`, JSON
        whose schema depends on the name.
      oneOf:
        - type: object
          required: [event, id, data]
          properties:
            event: { const: snapshot }
            id: { $ref: '#/components/schemas/EventId' }
            data:
              type: string
              contentMediaType: application/json
              contentSchema: { $ref: '#/components/schemas/Snapshot' }
        - type: object
          required: [event, id, data]
          properties:
            event: { const: progress }
            id: { $ref: '#/components/schemas/EventId' }
            data:
              type: string
              contentMediaType: application/json
              contentSchema: { $ref: '#/components/schemas/ProgressEvent' }
        - type: object
          required: [event, id, data]
          properties:
            event: { const: load }
            id: { $ref: '#/components/schemas/EventId' }
            data:
              type: string
              contentMediaType: application/json
              contentSchema: { $ref: '#/components/schemas/LoadEvent' }
        - type: object
          required: [event, id, data]
          properties:
            event: { const: converged }
            id: { $ref: '#/components/schemas/EventId' }
            data:
              type: string
              contentMediaType: application/json
              contentSchema: { $ref: '#/components/schemas/ConvergedEvent' }
        - type: object
          required: [event, id, data]
          properties:
            event: { const: done }
            id: { $ref: '#/components/schemas/EventId' }
            data:
              type: string
              contentMediaType: application/json
              contentSchema: { $ref: '#/components/schemas/DoneEvent' }
        - type: object
          required: [event, id, data]
          properties:
            event: { const: lagged }
            id: { $ref: '#/components/schemas/EventId' }
            data:
              type: string
              contentMediaType: application/json
              contentSchema: { $ref: '#/components/schemas/LaggedEvent' }
        - type: object
          required: [event, data]
          properties:
            event: { const: shutdown }
            id:
              description: Absent when the job goes on after the restart (`resumes`).
              allOf: [{ $ref: '#/components/schemas/EventId' }]
            data:
              type: string
              contentMediaType: application/json
              contentSchema: { $ref: '#/components/schemas/ShutdownEvent' }
    ProgressEvent:
      description: A GenerationRecord and the load version it ran under.
      allOf:
        - { $ref: '#/components/schemas/GenerationRecord' }
        - type: object
          required: [load_version]
          properties:
            load_version: { type: integer, minimum: 0 }
    LoadEvent:
      type: object
      required: [load_version, generation, load, optimum]
      properties:
        load_version: { type: integer, minimum: 1 }
        generation:
          type: integer
          minimum: 0
          description: The last generation run under the previous load.
        load: { $ref: '#/components/schemas/Load' }
        optimum:
          description: The new load's certified optimum, the PUT's answer (null when it was not solved).
          anyOf:
            - { $ref: '#/components/schemas/Answer' }
            - { type: 'null' }
    ConvergedEvent:
      type: object
      required: [load_version, generation, solution]
      properties:
        load_version: { type: integer, minimum: 0 }
        generation: { type: integer, minimum: 0 }
        solution: { $ref: '#/components/schemas/Solution' }
    DoneEvent:
      type: object
      required: [state, solution, error]
      properties:
        state: { $ref: '#/components/schemas/JobState' }
        solution:
          anyOf:
            - { $ref: '#/components/schemas/Solution' }
            - { type: 'null' }
        error: { type: [string, 'null'] }
    LaggedEvent:
      type: object
      required: [skipped]
      properties:
        skipped:
          type: integer
          minimum: 1
          description: Events this watcher skipped because it fell behind; the latest event follows.
    ShutdownEvent:
      type: object
      required: [detail, resumes]
      properties:
        detail: { type: string }
        resumes:
          type: boolean
          description: >-
            True when the server keeps its jobs (`--data-dir`): the job goes on after the
            restart, and a client reconnecting with `Last-Event-ID` continues without a gap
            (the event then has no id: the job's next event takes the next one). False: the
            job ends with the server.
    Health:
      type: object
      required: [status]
      properties:
        status: { type: string, enum: [ok, ready] }
    ProblemDetails:
      type: object
      description: >-
        RFC 9457 problem details. The last two types come from the proxy of
        deploy/nginx, never from a replica: `replica-unavailable` (503 with
        `Retry-After`: the replica a job id names does not answer, restarting, draining
        or gone, which the proxy cannot tell apart (a replica with `--data-dir` has the
        job again once it is back; one that comes back without it answers 404), or no
        replica could take stateless work; 504: a replica did not answer in time) and
        `malformed-request` (400: the proxy could not read the request).
      required: [type, title, status, detail]
      properties:
        type:
          type: string
          enum:
            - urn:grasp-force:problem:malformed-json
            - urn:grasp-force:problem:invalid-request
            - urn:grasp-force:problem:invalid-query
            - urn:grasp-force:problem:unsupported-media-type
            - urn:grasp-force:problem:payload-too-large
            - urn:grasp-force:problem:unreadable-body
            - urn:grasp-force:problem:body-timeout
            - urn:grasp-force:problem:not-found
            - urn:grasp-force:problem:method-not-allowed
            - urn:grasp-force:problem:job-not-found
            - urn:grasp-force:problem:asset-not-found
            - urn:grasp-force:problem:job-finished
            - urn:grasp-force:problem:overloaded
            - urn:grasp-force:problem:too-many-streams
            - urn:grasp-force:problem:shutting-down
            - urn:grasp-force:problem:not-ready
            - urn:grasp-force:problem:job-restoring
            - urn:grasp-force:problem:storage-full
            - urn:grasp-force:problem:storage-failed
            - urn:grasp-force:problem:unauthorized
            - urn:grasp-force:problem:internal
            - urn:grasp-force:problem:replica-unavailable
            - urn:grasp-force:problem:malformed-request
        title: { type: string }
        status: { type: integer, minimum: 400, maximum: 599 }
        detail: { type: string }
        field:
          type: string
          description: >-
            The JSON path of the offending field (`invalid-request` only): a missing field
            by its own path, empty when the body as a whole is of the wrong type (not an
            object). Absent for a body that is not JSON.
