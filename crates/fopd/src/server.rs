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
//! their slots.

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

use crate::config::{self, Config, ServerMode, effective_settings};
use crate::log::{LogShared, LogSummary, LogWriter, Record};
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
fn spawn_janitor(stop: StopHandle) -> std::thread::JoinHandle<()> {
    std::thread::Builder::new()
        .name("fopd-janitor".into())
        .spawn(move || {
            let node = NodeBuilder::new()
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

/// The daemon. Build with [`Daemon::new`], then [`Daemon::run`] until SIGINT/SIGTERM or
/// [`StopHandle::stop`].
pub struct Daemon {
    cfg: Config,
    stop: StopHandle,
    ready: Option<std::sync::mpsc::Sender<Result<Vec<PathBuf>, String>>>,
}

impl Daemon {
    /// A daemon with this configuration.
    pub fn new(cfg: Config) -> Result<Daemon, ServerError> {
        cfg.validate()?;
        Ok(Daemon {
            cfg,
            stop: StopHandle::default(),
            ready: None,
        })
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
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .map_err(ipc("create node"))?;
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
        let server: RpcServer<ipc::Service, Request, (), Response, ()> = service
            .server_builder()
            .create()
            .map_err(ipc("create server"))?;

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

        let log = match &cfg.log_dir {
            Some(dir) => Some(LogWriter::start(&cfg, dir)?),
            None => None,
        };
        let log_shared = log.as_ref().map(|l| l.shared());

        let janitor = spawn_janitor(self.stop.clone());
        if let Some(tx) = ready {
            let _ = tx.send(Ok(cfg
                .log_dir
                .clone()
                .into_iter()
                .collect::<Vec<PathBuf>>()));
        }

        let mut core = Core {
            cfg: cfg.clone(),
            node: &node,
            slots: (0..cfg.max_clients)
                .map(|_| Slot {
                    generation: 1,
                    owner: None,
                    solver: None,
                    notifier: None,
                })
                .collect(),
            log: log_shared,
            next_id: AtomicU64::new(0),
            summary: RunSummary::default(),
            live_clients: Vec::with_capacity(max_ports),
        };

        let maintenance_every = Duration::from_millis(100);
        let mut last_maintenance = Instant::now();
        let mut idle_spins: u32 = 0;
        let result = loop {
            let mut handled = false;
            loop {
                match server.receive() {
                    Ok(Some(active)) => {
                        core.handle(active);
                        handled = true;
                    }
                    Ok(None) => break,
                    Err(e) => {
                        eprintln!("fopd: receive failed: {e:?}");
                        break;
                    }
                }
            }
            if handled {
                idle_spins = 0;
                continue;
            }
            idle_spins = idle_spins.wrapping_add(1);
            if idle_spins.is_multiple_of(256) || cfg.mode == ServerMode::Event {
                if self.stop.requested()
                    || iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
                {
                    break Ok(());
                }
                if last_maintenance.elapsed() >= maintenance_every {
                    last_maintenance = Instant::now();
                    core.reap_dead_clients(&service);
                }
            }
            match &listener {
                Some(l) => {
                    // Sleep until a client notifies, at most 50 ms (to see stop requests).
                    if let Err(e) = l.timed_wait(|_| {}, Duration::from_millis(50)) {
                        eprintln!("fopd: wait failed: {e:?}");
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
                None => core::hint::spin_loop(),
            }
        };
        drop(listener);
        drop(server);
        self.stop.stop();
        let _ = janitor.join();
        let mut summary = std::mem::take(&mut core.summary);
        drop(core);
        if let Some(log) = log {
            summary.log = Some(log.finish()?);
        }
        result.map(|()| summary)
    }
}

struct Core<'a> {
    cfg: Config,
    node: &'a Node<ipc::Service>,
    slots: Vec<Slot>,
    log: Option<Arc<LogShared>>,
    next_id: AtomicU64,
    summary: RunSummary,
    live_clients: Vec<u128>,
}

type Active = iceoryx2::active_request::ActiveRequest<ipc::Service, Request, (), Response, ()>;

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
        if let (Some(log), Some(response)) = (&self.log, logged) {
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

    /// Fills `out`; returns the slot to notify, if any.
    fn respond(&mut self, req: &Request, client: u128, out: &mut Response) -> Option<usize> {
        match req.kind {
            kind::REGISTER => self.register(req, client, out),
            kind::SOLVE => {
                let i = self.lookup(req.session, client, out)?;
                let slot = &mut self.slots[i];
                let solver = slot.solver.as_mut().expect("live slot has a solver");
                if let Err(e) = solver.set_wrench(req.wrench) {
                    fill_setup_error(out, &e);
                    return Some(i);
                }
                let t = Instant::now();
                let sol = solver.solve();
                let ns = t.elapsed().as_nanos() as u64;
                fill_solution(out, sol, ns);
                Some(i)
            }
            kind::UNREGISTER => {
                let i = self.lookup(req.session, client, out)?;
                self.free(i);
                None
            }
            _ => {
                set_error(out, Code::BadKind, "unknown request kind");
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

    fn register(&mut self, req: &Request, client: u128, out: &mut Response) -> Option<usize> {
        let Some(contacts) = req.contact_slice() else {
            set_error(
                out,
                Code::TooManyContacts,
                "contacts: length exceeds capacity 32",
            );
            return None;
        };
        if contacts.len() > self.cfg.max_contacts {
            let _ = write!(
                MessageWriter::new(&mut out.message),
                "contacts: {} contacts exceed the limit {}",
                contacts.len(),
                self.cfg.max_contacts
            );
            out.code = Code::TooManyContacts as u32;
            return None;
        }
        let Some(objective) = msg::objective_from_code(req.objective) else {
            out.code = Code::Invalid as u32;
            out.error_field = msg::field_code(fop::Field::Setting);
            msg::write_message(&mut out.message, "objective: unknown objective code");
            return None;
        };
        // One session per client port: a re-register replaces the old grasp.
        let slot = self
            .slots
            .iter()
            .position(|s| s.owner == Some(client))
            .or_else(|| self.slots.iter().position(|s| s.owner.is_none()));
        let Some(i) = slot else {
            set_error(out, Code::ServerFull, "all client slots are taken");
            return None;
        };
        let problem = fop::Problem {
            contacts: contacts.iter().map(|c| c.to_contact()).collect(),
            wrench: req.wrench,
            objective,
        };
        let settings = effective_settings(req, &self.cfg);
        let mut solver = match fop::Solver::new(&problem, settings) {
            Ok(s) => s,
            Err(e) => {
                fill_setup_error(out, &e);
                return None;
            }
        };
        let notifier = if req.flags & msg::FLAG_NOTIFY != 0 {
            match self.client_notifier(client) {
                Ok(n) => Some(n),
                Err(e) => {
                    set_error(out, Code::Invalid, &format!("flags: cannot notify: {e}"));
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
    fn reap_dead_clients(
        &mut self,
        service: &iceoryx2::service::port_factory::request_response::PortFactory<
            ipc::Service,
            Request,
            (),
            Response,
            (),
        >,
    ) {
        if self.slots.iter().all(|s| s.owner.is_none()) {
            return;
        }
        self.live_clients.clear();
        let live = &mut self.live_clients;
        service.dynamic_config().list_clients(|d| {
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

fn fill_setup_error(out: &mut Response, e: &fop::SetupError) {
    out.code = Code::Invalid as u32;
    out.error_field = msg::field_code(e.field);
    out.error_contact = e.contact.map_or(-1, |c| c as i32);
    let _ = write!(MessageWriter::new(&mut out.message), "{e}");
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
