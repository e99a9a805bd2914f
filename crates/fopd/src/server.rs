//! The daemon: an iceoryx2 request-response server that keeps one solver per client.
//!
//! A client registers a grasp once; the server builds a `fop::Solver` for it (all allocation
//! happens here) and returns a session handle `generation << 16 | slot`. Each later solve
//! request only carries a wrench: the server calls `set_wrench` + `solve` (warm-started, no
//! allocation), writes the answer straight into the loaned shared-memory response, sends it,
//! optionally notifies the client's event, and only then copies a [`Record`] into the
//! lock-free log queue. The request path does no allocation, no I/O and takes no lock shared
//! with the MCAP writer thread.
//!
//! Clients that die (even by SIGKILL) are noticed by a janitor thread that removes dead
//! iceoryx2 nodes; the server then sees their client ports gone from the service and frees
//! their slots. A client that closes cleanly releases its slot at once: its port leaves the
//! service, and a register that finds every slot taken first frees the slots of clients
//! whose port is gone before answering `server_full`.
//!
//! ## Validation
//!
//! Every request is first checked by `fop_log::check::check_request`, the function
//! `fop replay` runs on logged requests, so the log replays with the daemon's answers; only
//! then does the daemon look at its sessions and slots (`unknown_session`, `server_full`).
//!
//! ## Bounded work per request
//!
//! One server thread handles every request, so the work of one request bounds how long it
//! can delay the others. The daemon bounds it with Newton steps, the unit of work of
//! `fop::Solver`: a register may ask for at most `newton_step_cap` steps per solve (default
//! 200, the library default; a larger request is rejected, naming the field), and a step
//! costs O(M) with M ≤ `max_contacts` ≤ 32. `Solver::solve` cannot be interrupted from
//! outside, so a wall-clock budget is enforced through this step cap. `fopd-bench
//! --worst-case` measures it: at M = 32 a Newton step costs about 5.6 µs on the reference
//! 2-core VM, so a solve at the cap takes about 1.1 ms (the hardest 32-contact solves it
//! tries at rel_tol 1e-10 converge in at most 47 steps, 0.21 ms; the demo grasp at rel_tol
//! 1e-10 and a tiny abs_tol runs all 200 steps in about 0.4 ms).
//!
//! Requests are served fairly: everything that has arrived is taken in, and the next request
//! served is the oldest one of the client served least recently. A client that keeps several
//! requests in flight therefore delays another client by at most one (bounded) solve.
//! Splitting one solve across several requests was considered and not done: with the step
//! cap one solve is already short, and a split would need solver state the library does not
//! expose.
//!
//! ## Stopping
//!
//! SIGINT/SIGTERM (or [`StopHandle::stop`]) are checked after every request and at least
//! every 50 ms while idle, so the daemon stops within one bounded solve plus a few
//! milliseconds. Requests still queued then are dropped unanswered (and are not logged).
//!
//! ## One daemon per service
//!
//! At start the daemon removes the leftovers of dead iceoryx2 nodes (a crashed daemon or
//! client), then refuses to serve if a live process already has a server on `<service>/rpc`
//! ([`ServerError::AlreadyServed`] names the service and the pid). Two daemons starting at
//! the same moment both see each other after creating their server ports; the one whose port
//! id is larger gives up.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server as RpcServer;
use iceoryx2::prelude::*;
use iceoryx2_bb_container::vector::Vector;

use fop_log::check::{Accepted, Limits, Rejection, check_request};
use fop_log::wire::{MAX_CONTACTS, WireContact};

use crate::config::{self, Config, ServerMode};
use crate::log::{LogProducer, LogSummary, LogWriter, Record};
use crate::msg::{self, Code, MessageWriter, Request, Response, kind};

/// A daemon failure (setup only; request errors become error responses).
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// iceoryx2 refused something.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// Logging could not start or finish.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The live Foxglove view could not start.
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
    /// The iceoryx2 directories are not safe to use.
    #[error(transparent)]
    Access(#[from] crate::access::AccessError),
    /// Another live daemon serves the service.
    #[error(
        "service {service} is already served by a running fopd (pid {pid}); stop it or choose another --service"
    )]
    AlreadyServed {
        /// The request-response service name.
        service: String,
        /// Process id of the daemon that owns it.
        pid: i32,
    },
}

fn ipc<E: core::fmt::Debug>(what: &str) -> impl FnOnce(E) -> ServerError + '_ {
    move |e| ServerError::Ipc(format!("{what}: {e:?}"))
}

/// What a daemon run did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RunSummary {
    /// Requests handled.
    pub requests: u64,
    /// Solve requests among them.
    pub solves: u64,
    /// Error responses among them.
    pub errors: u64,
    /// Slots freed because their client disappeared.
    pub clients_reaped: u64,
    /// Logging summary (files, records written, records dropped).
    pub log: Option<LogSummary>,
    /// The live Foxglove view, if it was on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<LiveSummary>,
}

/// What the live Foxglove view did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct LiveSummary {
    /// The port it served.
    pub port: u16,
    /// Messages it dropped because it or a viewer was behind (the log lost none of them).
    pub dropped: u64,
    /// Viewers that connected.
    pub viewers: u64,
    /// Connections closed at once because too many were in their handshake.
    pub refused: u64,
    /// Handshakes that failed: no subprotocol, a wrong token, too slow, no free slot.
    pub rejected: u64,
    /// Viewers dropped because they stopped answering.
    pub idle_drops: u64,
    /// Accept errors (`EMFILE` and the like) the view survived.
    pub accept_errors: u64,
}

/// Stops a running daemon from another thread.
#[derive(Clone, Default)]
pub struct StopHandle(Arc<AtomicBool>);

impl StopHandle {
    /// Asks the daemon to stop (it drains, responds, finishes the log).
    pub fn stop(&self) {
        self.0.store(true, Ordering::Release);
    }

    fn requested(&self) -> bool {
        self.0.load(Ordering::Acquire)
    }
}

struct Slot {
    generation: u64,
    owner: Option<u128>,
    solver: Option<fop::Solver>,
    notifier: Option<Notifier<ipc::Service>>,
}

/// Removes dead iceoryx2 nodes (crashed clients or a crashed previous daemon) periodically.
fn spawn_janitor(
    stop: StopHandle,
    ipc_cfg: iceoryx2::config::Config,
) -> std::thread::JoinHandle<()> {
    std::thread::Builder::new()
        .name("fopd-janitor".into())
        .spawn(move || {
            let node = NodeBuilder::new()
                .config(&ipc_cfg)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>();
            let Ok(node) = node else { return };
            while !stop.requested() {
                let _ = node.try_cleanup_dead_nodes();
                for _ in 0..10 {
                    if stop.requested() {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        })
        .expect("spawn janitor thread")
}

/// Returns the pid of a live process, other than `own_node`, that has a server port on the
/// service; with `below = Some(id)` only servers whose port id is smaller than `id` count.
fn live_other_server(
    service: &iceoryx2::service::port_factory::request_response::PortFactory<
        ipc::Service,
        Request,
        (),
        Response,
        (),
    >,
    node: &Node<ipc::Service>,
    below: Option<u128>,
) -> Option<i32> {
    use iceoryx2::node::{NodeState, NodeView};
    let own = node.id().value();
    let mut alive = Vec::new();
    let _ = Node::<ipc::Service>::list(node.config(), |state| {
        if let NodeState::Alive(view) = state {
            alive.push(view.id().value());
        }
        CallbackProgression::Continue
    });
    let mut found = None;
    service.dynamic_config().list_servers(|d| {
        let id = d.node_id.value();
        let earlier = below.is_none_or(|b| d.server_id.value() < b);
        if id != own && earlier && alive.contains(&id) {
            found = Some(d.node_id.pid::<ipc::Service>().map_or(-1, |p| p.value()));
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    found
}

/// The daemon. Build with [`Daemon::new`], then [`Daemon::run`] until SIGINT/SIGTERM or
/// [`StopHandle::stop`].
pub struct Daemon {
    cfg: Config,
    stop: StopHandle,
    ready: Option<std::sync::mpsc::Sender<Result<Vec<PathBuf>, String>>>,
    opener: Option<crate::log::Opener>,
    live_port: Arc<std::sync::atomic::AtomicU32>,
}

impl Daemon {
    /// A daemon with this configuration.
    pub fn new(cfg: Config) -> Result<Daemon, ServerError> {
        cfg.validate()?;
        Ok(Daemon {
            cfg,
            stop: StopHandle::default(),
            ready: None,
            opener: None,
            live_port: Arc::default(),
        })
    }

    /// The port of the live Foxglove view once the daemon is ready (0 before, or when
    /// `foxglove_ws` is off); with `foxglove_ws = Some(0)` this is the port that was picked.
    pub fn live_port(&self) -> Arc<std::sync::atomic::AtomicU32> {
        self.live_port.clone()
    }

    /// Replaces how log files are opened (fault injection: a test passes an opener whose
    /// files fail like a full disk). The default creates real files.
    pub fn with_log_opener(mut self, opener: crate::log::Opener) -> Daemon {
        self.opener = Some(opener);
        self
    }

    /// A handle that stops [`run`](Self::run) from another thread.
    pub fn stop_handle(&self) -> StopHandle {
        self.stop.clone()
    }

    /// Sends `Ok(first log file)` (or the setup error) once the service is up.
    pub fn notify_ready(&mut self, tx: std::sync::mpsc::Sender<Result<Vec<PathBuf>, String>>) {
        self.ready = Some(tx);
    }

    /// Runs the server loop on the calling thread.
    pub fn run(mut self) -> Result<RunSummary, ServerError> {
        let ready = self.ready.take();
        let r = self.run_inner(&ready);
        if let (Err(e), Some(tx)) = (&r, &ready) {
            let _ = tx.send(Err(e.to_string()));
        }
        r
    }

    fn run_inner(
        &mut self,
        ready: &Option<std::sync::mpsc::Sender<Result<Vec<PathBuf>, String>>>,
    ) -> Result<RunSummary, ServerError> {
        let cfg = self.cfg.clone();
        if let Some(cpu) = cfg.server_cpu
            && let Err(e) = config::pin_current_thread(cpu)
        {
            eprintln!("fopd: cannot pin server thread to CPU {cpu}: {e}");
        }
        let ipc_cfg =
            crate::access::ipc_config(cfg.ipc_root.as_deref()).map_err(ServerError::Ipc)?;
        crate::access::check_ipc_dirs(&ipc_cfg)?;
        let node = NodeBuilder::new()
            .config(&ipc_cfg)
            .create::<ipc::Service>()
            .map_err(|e| {
                ServerError::Ipc(crate::access::explain(
                    &ipc_cfg,
                    "create node",
                    &format!("{e:?}"),
                ))
            })?;
        // A previous daemon or client that crashed leaves stale resources; remove them first.
        let _ = node.try_cleanup_dead_nodes();

        let max_ports = cfg.max_clients + 8;
        let rpc_name: ServiceName = cfg
            .rpc_service()
            .as_str()
            .try_into()
            .map_err(ipc("service name"))?;
        let service = node
            .service_builder(&rpc_name)
            .request_response::<Request, Response>()
            .max_clients(max_ports)
            .max_servers(2)
            .max_nodes(max_ports + 4)
            .max_active_requests_per_client(4)
            .max_response_buffer_size(4)
            .max_loaned_requests(4)
            .open_or_create()
            .map_err(ipc("open rpc service"))?;
        let already = |pid| ServerError::AlreadyServed {
            service: cfg.rpc_service(),
            pid,
        };
        if let Some(pid) = live_other_server(&service, &node, None) {
            return Err(already(pid));
        }
        let server: RpcServer<ipc::Service, Request, (), Response, ()> = service
            .server_builder()
            .create()
            .map_err(|e| match live_other_server(&service, &node, None) {
                Some(pid) => already(pid),
                None => ServerError::Ipc(format!("create server: {e:?}")),
            })?;
        // A daemon that started at the same moment also created its port: the smaller port id
        // keeps the service.
        if let Some(pid) = live_other_server(&service, &node, Some(server.id().value())) {
            return Err(already(pid));
        }

        let wake_name: ServiceName = config::wake_service_name(&cfg.service)
            .as_str()
            .try_into()
            .map_err(ipc("service name"))?;
        let wake = node
            .service_builder(&wake_name)
            .event()
            .max_notifiers(max_ports)
            .max_listeners(4)
            .max_nodes(max_ports + 4)
            .open_or_create()
            .map_err(ipc("open wake service"))?;
        let listener: Option<Listener<ipc::Service>> = match cfg.mode {
            ServerMode::Event => Some(
                wake.listener_builder()
                    .create()
                    .map_err(ipc("create listener"))?,
            ),
            ServerMode::Busy => None,
        };

        // The live view is started before the writer that feeds it, and stopped after it.
        let live = match cfg.live_options()? {
            Some(opts) => {
                let v = crate::live::LiveView::start(opts)?;
                self.live_port.store(u32::from(v.port()), Ordering::Release);
                Some(v)
            }
            None => None,
        };
        let mut log = match &cfg.log_dir {
            Some(dir) => Some(LogWriter::start_full(
                &cfg,
                dir,
                self.opener
                    .take()
                    .unwrap_or_else(|| crate::log::file_opener(cfg.log_mode)),
                live.as_ref().map(|v| v.feed()),
            )?),
            None => None,
        };
        let log_producer = log.as_mut().and_then(LogWriter::producer);

        let janitor = spawn_janitor(self.stop.clone(), ipc_cfg.clone());
        if let Some(tx) = ready {
            let _ = tx.send(Ok(cfg
                .log_dir
                .clone()
                .into_iter()
                .collect::<Vec<PathBuf>>()));
        }

        let mut core = Core {
            cfg: cfg.clone(),
            limits: cfg.limits(),
            node: &node,
            slots: (0..cfg.max_clients)
                .map(|_| Slot {
                    generation: 1,
                    owner: None,
                    solver: None,
                    notifier: None,
                })
                .collect(),
            log: log_producer,
            next_id: AtomicU64::new(0),
            summary: RunSummary::default(),
            live_clients: Vec::with_capacity(max_ports),
            service: &service,
        };

        // Requests taken in but not yet served, and when each client was served last.
        let pending_cap = max_ports * 4;
        let mut pending: Vec<Active> = Vec::with_capacity(pending_cap);
        let mut fair = FairQueue::with_capacity(2 * max_ports);
        let stop_requested = || {
            self.stop.requested()
                || iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
        };
        let maintenance_every = Duration::from_millis(100);
        let mut last_maintenance = Instant::now();
        let mut idle_spins: u32 = 0;
        let result = loop {
            while pending.len() < pending_cap {
                match server.receive() {
                    Ok(Some(active)) => pending.push(active),
                    Ok(None) => break,
                    Err(e) => {
                        eprintln!("fopd: receive failed: {e:?}");
                        break;
                    }
                }
            }
            if let Some(i) = fair.next(&pending) {
                let active = pending.remove(i);
                fair.served(active.origin().value());
                core.handle(active);
                idle_spins = 0;
                if stop_requested() {
                    break Ok(());
                }
                if last_maintenance.elapsed() >= maintenance_every {
                    last_maintenance = Instant::now();
                    core.reap_dead_clients();
                }
                continue;
            }
            idle_spins = idle_spins.wrapping_add(1);
            if idle_spins.is_multiple_of(256) || cfg.mode == ServerMode::Event {
                if stop_requested() {
                    break Ok(());
                }
                if last_maintenance.elapsed() >= maintenance_every {
                    last_maintenance = Instant::now();
                    core.reap_dead_clients();
                }
            }
            match &listener {
                Some(l) => {
                    // Sleep until a client notifies, at most 50 ms (to see stop requests). A
                    // signal interrupts the wait; the loop then sees the stop request.
                    match l.timed_wait(|_| {}, Duration::from_millis(50)) {
                        Ok(_) => {}
                        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                        Err(e) => {
                            eprintln!("fopd: wait failed: {e:?}");
                            std::thread::sleep(Duration::from_millis(1));
                        }
                    }
                }
                None => core::hint::spin_loop(),
            }
        };
        // Queued requests are dropped unanswered (their clients time out or see the daemon
        // gone); they were never handled, so they are not logged either.
        drop(pending);
        drop(listener);
        drop(server);
        self.stop.stop();
        let _ = janitor.join();
        let mut summary = std::mem::take(&mut core.summary);
        drop(core);
        if let Some(log) = log {
            summary.log = Some(log.finish());
        }
        if let Some(v) = live {
            let st = v.stats();
            let n = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
            summary.live = Some(LiveSummary {
                port: v.port(),
                dropped: v.dropped(),
                viewers: n(&st.viewers),
                refused: n(&st.refused),
                rejected: n(&st.rejected),
                idle_drops: n(&st.idle_drops),
                accept_errors: n(&st.accept_errors),
            });
            v.stop();
        }
        result.map(|()| summary)
    }
}

type RpcFactory = iceoryx2::service::port_factory::request_response::PortFactory<
    ipc::Service,
    Request,
    (),
    Response,
    (),
>;

struct Core<'a> {
    cfg: Config,
    limits: Limits,
    node: &'a Node<ipc::Service>,
    slots: Vec<Slot>,
    log: Option<LogProducer>,
    next_id: AtomicU64,
    summary: RunSummary,
    live_clients: Vec<u128>,
    service: &'a RpcFactory,
}

type Active = iceoryx2::active_request::ActiveRequest<ipc::Service, Request, (), Response, ()>;

/// Chooses which pending request to serve next: the oldest one of the client served least
/// recently (clients never served count as least recent).
struct FairQueue {
    tick: u64,
    /// (client port id, tick when last served); at most `cap`, the stalest entry is evicted.
    last: Vec<(u128, u64)>,
    cap: usize,
}

impl FairQueue {
    fn with_capacity(cap: usize) -> FairQueue {
        FairQueue {
            tick: 0,
            last: Vec::with_capacity(cap),
            cap,
        }
    }

    fn last_served(&self, client: u128) -> u64 {
        self.last
            .iter()
            .find(|(c, _)| *c == client)
            .map_or(0, |&(_, t)| t)
    }

    /// Index into `pending` of the request to serve next.
    fn next(&self, pending: &[Active]) -> Option<usize> {
        let mut best: Option<(usize, u64)> = None;
        for (i, a) in pending.iter().enumerate() {
            let t = self.last_served(a.origin().value());
            if best.is_none_or(|(_, bt)| t < bt) {
                best = Some((i, t));
            }
        }
        best.map(|(i, _)| i)
    }

    fn served(&mut self, client: u128) {
        self.tick += 1;
        if let Some(e) = self.last.iter_mut().find(|(c, _)| *c == client) {
            e.1 = self.tick;
            return;
        }
        if self.last.len() >= self.cap
            && let Some(stalest) = (0..self.last.len()).min_by_key(|&i| self.last[i].1)
        {
            self.last.swap_remove(stalest);
        }
        self.last.push((client, self.tick));
    }
}

fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn set_error(r: &mut Response, code: Code, text: &str) {
    r.code = code as u32;
    msg::write_message(&mut r.message, text);
}

impl Core<'_> {
    /// Handles one request: solve, respond, notify, log.
    fn handle(&mut self, active: Active) {
        let t_wall = unix_ns();
        let t0 = Instant::now();
        let client = active.origin().value();
        let req: &Request = active.payload();
        let Ok(uninit) = active.loan_uninit() else {
            eprintln!("fopd: cannot loan a response");
            return;
        };
        let mut uninit = uninit;
        let out = uninit.payload_mut().write(Response::default());
        out.kind = req.kind;
        out.seq = req.seq;
        out.session = req.session;
        out.server_mode = self.cfg.mode.code();
        let notify_slot = self.respond(req, client, out);
        if out.code != Code::Ok as u32 {
            self.summary.errors += 1;
        }
        // SAFETY: the payload was fully written above by `write`.
        let response = unsafe { uninit.assume_init() };
        let logged = self.log.as_ref().map(|_| response.payload().clone());
        if let Err(e) = response.send() {
            eprintln!("fopd: send failed: {e:?}");
        }
        if let Some(i) = notify_slot
            && let Some(n) = &self.slots[i].notifier
        {
            let _ = n.notify();
        }
        let handle_ns = t0.elapsed().as_nanos() as u64;
        let contacts_len = req.contacts.len() as u64;
        self.summary.requests += 1;
        if req.kind == kind::SOLVE {
            self.summary.solves += 1;
        }
        if let (Some(log), Some(response)) = (&mut self.log, logged) {
            let id = self.next_id.fetch_add(1, Ordering::Relaxed);
            let request = if req.kind == kind::REGISTER {
                req.clone()
            } else {
                req.header_only()
            };
            log.push(Record {
                id,
                t_ns: t_wall,
                handle_ns,
                client,
                request,
                contacts_len,
                response,
            });
        }
        drop(active);
    }

    /// Fills `out`; returns the slot to notify, if any. Every request is first checked by
    /// `fop_log::check` (the function `fop replay` uses too), before any state is looked at.
    fn respond(&mut self, req: &Request, client: u128, out: &mut Response) -> Option<usize> {
        let mut buf = [WireContact::default(); MAX_CONTACTS];
        let contacts = req.wire_contacts(&mut buf).unwrap_or(&[]);
        match check_request(&req.fields(), contacts, &self.limits) {
            Err(rej) => {
                reject(out, &rej);
                None
            }
            Ok(Accepted::Register(solver)) => self.register(req, *solver, client, out),
            Ok(Accepted::Solve) => {
                let i = self.lookup(req.session, client, out)?;
                let slot = &mut self.slots[i];
                let solver = slot.solver.as_mut().expect("live slot has a solver");
                if let Err(e) = solver.set_wrench(req.wrench) {
                    reject(out, &Rejection::setup(e));
                    return Some(i);
                }
                let t = Instant::now();
                let sol = solver.solve();
                let ns = t.elapsed().as_nanos() as u64;
                fill_solution(out, sol, ns);
                Some(i)
            }
            Ok(Accepted::Unregister) => {
                let i = self.lookup(req.session, client, out)?;
                self.free(i);
                None
            }
        }
    }

    fn lookup(&mut self, session: u64, client: u128, out: &mut Response) -> Option<usize> {
        let i = (session & 0xffff) as usize;
        let gen_ = session >> 16;
        match self.slots.get(i) {
            Some(s) if s.owner == Some(client) && s.generation == gen_ && s.solver.is_some() => {
                Some(i)
            }
            _ => {
                set_error(
                    out,
                    Code::UnknownSession,
                    "unknown session: register the grasp (again)",
                );
                None
            }
        }
    }

    fn free(&mut self, i: usize) {
        let s = &mut self.slots[i];
        s.owner = None;
        s.solver = None;
        s.notifier = None;
        s.generation += 1;
    }

    /// Gives a checked register a slot (the client's own, or a free one), solves it once.
    fn register(
        &mut self,
        req: &Request,
        mut solver: fop::Solver,
        client: u128,
        out: &mut Response,
    ) -> Option<usize> {
        // One session per client port: a re-register replaces the old grasp.
        let find = |slots: &[Slot]| {
            slots
                .iter()
                .position(|s| s.owner == Some(client))
                .or_else(|| slots.iter().position(|s| s.owner.is_none()))
        };
        let mut slot = find(&self.slots);
        if slot.is_none() {
            // A client that closed cleanly is gone from the service already: free its slot
            // now rather than at the next periodic reap.
            self.reap_dead_clients();
            slot = find(&self.slots);
        }
        let Some(i) = slot else {
            set_error(out, Code::ServerFull, "all client slots are taken");
            return None;
        };
        let notifier = if req.flags & msg::FLAG_NOTIFY != 0 {
            match self.client_notifier(client) {
                Ok(n) => Some(n),
                Err(e) => {
                    set_error(
                        out,
                        Code::Unavailable,
                        &format!("flags: cannot set up the notification event: {e}"),
                    );
                    return None;
                }
            }
        } else {
            None
        };
        if self.slots[i].owner.is_some() {
            self.free(i);
        }
        let t = Instant::now();
        let sol = solver.solve();
        let ns = t.elapsed().as_nanos() as u64;
        fill_solution(out, sol, ns);
        let s = &mut self.slots[i];
        s.owner = Some(client);
        s.solver = Some(solver);
        s.notifier = notifier;
        out.session = (s.generation << 16) | i as u64;
        Some(i)
    }

    fn client_notifier(&self, client: u128) -> Result<Notifier<ipc::Service>, String> {
        let name: ServiceName = config::client_event_name(&self.cfg.service, client)
            .as_str()
            .try_into()
            .map_err(|e| format!("{e:?}"))?;
        let ev = self
            .node
            .service_builder(&name)
            .event()
            .open_or_create()
            .map_err(|e| format!("{e:?}"))?;
        ev.notifier_builder().create().map_err(|e| format!("{e:?}"))
    }

    /// Frees slots whose client port no longer exists (client exited or was cleaned up).
    fn reap_dead_clients(&mut self) {
        if self.slots.iter().all(|s| s.owner.is_none()) {
            return;
        }
        self.live_clients.clear();
        let live = &mut self.live_clients;
        self.service.dynamic_config().list_clients(|d| {
            if live.len() < live.capacity() {
                live.push(d.client_id.value());
            }
            CallbackProgression::Continue
        });
        let overflow = self.live_clients.len() == self.live_clients.capacity();
        if overflow {
            return;
        }
        for i in 0..self.slots.len() {
            if let Some(o) = self.slots[i].owner
                && !self.live_clients.contains(&o)
            {
                self.free(i);
                self.summary.clients_reaped += 1;
            }
        }
    }
}

/// Writes a rejection into the response: code, field, contact and message.
fn reject(out: &mut Response, rej: &Rejection) {
    out.code = rej.code as u32;
    out.error_field = rej.field;
    out.error_contact = rej.contact.map_or(-1, |c| c as i32);
    let _ = write!(MessageWriter::new(&mut out.message), "{rej}");
}

fn fill_solution(out: &mut Response, sol: &fop::Solution, solve_ns: u64) {
    out.code = Code::Ok as u32;
    out.status = sol.status as u32;
    out.value = sol.value;
    out.lower_bound = sol.lower_bound;
    out.dual = sol.dual;
    out.newton_steps = sol.steps.total();
    out.phase1_steps = sol.steps.phase1;
    out.warm_started = u32::from(sol.warm_started);
    out.solve_ns = solve_ns;
    let mut fmax: f64 = 0.0;
    out.forces.clear();
    for i in 0..sol.num_contacts() {
        let f = *sol.force_global(i);
        fmax = fmax.max((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt());
        let _ = out.forces.push(f);
    }
    out.f_max = if sol.status.has_feasible_forces() {
        fmax
    } else {
        f64::NAN
    };
}
