//! The Rust client library for controllers.
//!
//! ```no_run
//! use fopd::{Client, ClientOptions};
//! let mut client = Client::connect(ClientOptions::new("fopd")).unwrap();
//! let problem = fop::Problem {
//!     contacts: vec![
//!         fop::Contact::point([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.5),
//!         fop::Contact::point([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0], 0.5),
//!     ],
//!     wrench: [0.0, 0.0, -9.81, 0.0, 0.0, 0.0],
//!     objective: fop::Objective::MaxForce,
//! };
//! client.register(&problem, &fop::Settings::default()).unwrap();
//! let r = client.solve([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
//! println!("F_max = {} (bound {})", r.value, r.lower_bound);
//! ```
//!
//! [`Client::solve`] blocks up to the timeout. Loops that must never block use
//! [`Client::send`] and then [`Client::poll`] once per cycle. Both transparently re-register
//! the grasp when the daemon answers "unknown session" (it was restarted).
//! [`Client::solve_at`] and [`Client::send_at`] also send the object's pose in the world,
//! which the daemon only uses to draw the Foxglove scene.
//!
//! Dropping a client releases its session at once (a best-effort unregister request), so a
//! daemon with few slots can serve the next client immediately.

use std::time::{Duration, Instant};

use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client as RpcClient;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use crate::config;
use crate::msg::{self, Code, Request, Response, kind};

/// How a blocking call waits for its response.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaitMode {
    /// Spin on the response queue (lowest latency, burns the core).
    Spin,
    /// Spin, yielding the CPU between polls (for machines with fewer cores than threads).
    Yield,
    /// Sleep on an iceoryx2 event the daemon triggers after each response.
    Event,
}

/// Client settings.
#[derive(Clone, Debug)]
pub struct ClientOptions {
    /// Service prefix of the daemon (its `service` config key).
    pub service: String,
    /// How blocking calls wait.
    pub wait: WaitMode,
    /// Timeout of a blocking solve and of a pending non-blocking request.
    pub timeout: Duration,
    /// Timeout of a register request (the daemon builds a solver and may create an event
    /// service for the client, which takes longer than a solve).
    pub register_timeout: Duration,
    /// How long [`Client::connect`] waits for the daemon's service to appear.
    pub connect_timeout: Duration,
    /// The daemon's iceoryx2 root directory (its `ipc_root`; `None`: iceoryx2's default).
    pub ipc_root: Option<std::path::PathBuf>,
}

impl ClientOptions {
    /// Defaults: event wait, 100 ms solve timeout, 2 s register timeout, 5 s connect timeout.
    pub fn new(service: &str) -> Self {
        ClientOptions {
            service: service.to_string(),
            wait: WaitMode::Event,
            timeout: Duration::from_millis(100),
            register_timeout: Duration::from_secs(2),
            connect_timeout: Duration::from_secs(5),
            ipc_root: None,
        }
    }
}

/// A client-side failure.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// iceoryx2 refused something.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// The daemon's service did not appear within the connect timeout.
    #[error("no fopd service {0:?} (is the daemon running?)")]
    NoService(String),
    /// No server was connected when the request was sent.
    #[error("no daemon connected")]
    NoServer,
    /// No response within the timeout.
    #[error("timed out waiting for the daemon")]
    Timeout,
    /// `send` while a request is pending, or `poll` with nothing pending.
    #[error("{0}")]
    Usage(&'static str),
    /// The daemon rejected the request.
    #[error("rejected ({}): {message}", code.name())]
    Rejected {
        /// Protocol code.
        code: Code,
        /// The daemon's message (names the field).
        message: String,
    },
    /// More contacts than the wire capacity.
    #[error("contacts: at most {} contacts fit in a request", msg::MAX_CONTACTS)]
    TooManyContacts,
}

fn ipc<E: core::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> ClientError {
    move |e| ClientError::Ipc(format!("{what}: {e:?}"))
}

type Pending = PendingResponse<ipc::Service, Request, (), Response, ()>;

struct InFlight {
    response: Pending,
    kind: u32,
    wrench: [f64; 6],
    pose: Option<[f64; 7]>,
    sent: Instant,
}

/// A connection to the daemon. Not `Send`: create one per thread.
///
/// # Example: a daemon in this process, a client registering a grasp and streaming solves
///
/// ```
/// use std::time::Duration;
/// use fopd::{Client, ClientOptions, Config, Daemon, ServerMode, WaitMode};
///
/// // A daemon on a service of its own (a real iceoryx2 service), without a log.
/// let service = format!("fopd-doc/client-{}", std::process::id());
/// let mut daemon = Daemon::new(Config {
///     service: service.clone(),
///     mode: ServerMode::Event,
///     log_dir: None,
///     ..Config::default()
/// })?;
/// let stop = daemon.stop_handle();
/// let (ready, started) = std::sync::mpsc::channel();
/// daemon.notify_ready(ready);
/// let server = std::thread::spawn(move || daemon.run());
/// started.recv_timeout(Duration::from_secs(20))??;
///
/// let mut opts = ClientOptions::new(&service);
/// opts.wait = WaitMode::Event;
/// let mut client = Client::connect(opts)?;
/// let grasp = fop::Problem {
///     contacts: vec![
///         fop::Contact::point([0.04, 0.01, 0.0], [-1.0, 0.0, 0.0], 0.5),
///         fop::Contact::point([-0.04, 0.01, 0.0], [1.0, 0.0, 0.0], 0.5),
///         fop::Contact::point([0.0, -0.04, 0.0], [0.0, 1.0, 0.0], 0.5),
///     ],
///     wrench: [0.0, 0.0, -4.905, 0.0, 0.0, 0.0],
///     objective: fop::Objective::MaxForce,
/// };
/// client.register(&grasp, &fop::Settings::default())?; // builds the daemon's solver
/// for k in 0..10 {
///     // Blocking solve (warm-started on the daemon); `send`/`poll` never block.
///     let r = client.solve([0.0, 0.0, -4.905 - 0.01 * f64::from(k), 0.0, 0.0, 0.0])?;
///     assert_eq!(r.status(), Some(fop::Status::Optimal));
///     assert!(r.lower_bound <= r.value);
///     assert_eq!(r.force_slice().len(), 3); // per contact: force and moment, object frame
/// }
/// client.unregister()?;
/// stop.stop();
/// let summary = server.join().expect("daemon thread")?;
/// assert_eq!(summary.solves, 10);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Client {
    opts: ClientOptions,
    rpc: RpcClient<ipc::Service, Request, (), Response, ()>,
    wake: Option<Notifier<ipc::Service>>,
    listener: Option<Listener<ipc::Service>>,
    register: Option<Box<Request>>,
    session: u64,
    seq: u64,
    server_event_mode: bool,
    in_flight: Option<InFlight>,
    /// Wrench (and pose) to send once a transparent re-register (non-blocking path) completes.
    resend_after_register: Option<([f64; 6], Option<[f64; 7]>)>,
    last: Box<Response>,
    reregistrations: u64,
    corrupt_len: Option<u64>,
    node: Node<ipc::Service>,
}

impl Client {
    /// Opens the daemon's service, waiting up to `connect_timeout` for it to appear. A
    /// permission problem (the daemon runs as another user) is reported as such, naming the
    /// uid that owns the daemon's iceoryx2 directories (see [`crate::access`]).
    pub fn connect(opts: ClientOptions) -> Result<Client, ClientError> {
        let ipc_cfg =
            crate::access::ipc_config(opts.ipc_root.as_deref()).map_err(ClientError::Ipc)?;
        let explain = |what: &str, e: &dyn core::fmt::Debug| {
            ClientError::Ipc(crate::access::explain(&ipc_cfg, what, &format!("{e:?}")))
        };
        let node = NodeBuilder::new()
            .config(&ipc_cfg)
            .create::<ipc::Service>()
            .map_err(|e| explain("create node", &e))?;
        let rpc_name: ServiceName = config::rpc_service_name(&opts.service)
            .as_str()
            .try_into()
            .map_err(ipc("service name"))?;
        let deadline = Instant::now() + opts.connect_timeout;
        let service = loop {
            match node
                .service_builder(&rpc_name)
                .request_response::<Request, Response>()
                .open()
            {
                Ok(s) => break s,
                Err(e) => {
                    if Instant::now() >= deadline {
                        if crate::access::foreign_owner(&ipc_cfg).is_some() {
                            return Err(explain(&format!("open {rpc_name}"), &e));
                        }
                        return Err(ClientError::NoService(format!("{rpc_name} ({e:?})")));
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
        };
        let rpc = service
            .client_builder()
            .create()
            .map_err(|e| explain("create client port", &e))?;
        let wake_name: ServiceName = config::wake_service_name(&opts.service)
            .as_str()
            .try_into()
            .map_err(ipc("service name"))?;
        let wake = node
            .service_builder(&wake_name)
            .event()
            .open()
            .ok()
            .and_then(|ev| ev.notifier_builder().create().ok());
        let listener = match opts.wait {
            WaitMode::Event => {
                let name: ServiceName = config::client_event_name(&opts.service, rpc.id().value())
                    .as_str()
                    .try_into()
                    .map_err(ipc("service name"))?;
                let ev = node
                    .service_builder(&name)
                    .event()
                    .open_or_create()
                    .map_err(ipc("create client event"))?;
                Some(
                    ev.listener_builder()
                        .create()
                        .map_err(ipc("create listener"))?,
                )
            }
            _ => None,
        };
        // Keep the port factory alive through the ports; it is not needed afterwards.
        drop(service);
        Ok(Client {
            opts,
            rpc,
            wake,
            listener,
            register: None,
            session: 0,
            seq: 0,
            server_event_mode: true,
            in_flight: None,
            resend_after_register: None,
            last: Box::default(),
            reregistrations: 0,
            corrupt_len: None,
            node,
        })
    }

    /// This client's iceoryx2 port id (the daemon logs it as `client`).
    pub fn id(&self) -> u128 {
        self.rpc.id().value()
    }

    /// The session handle of the registered grasp (0 before register).
    pub fn session(&self) -> u64 {
        self.session
    }

    /// How many times the grasp was re-registered because the daemon lost the session.
    pub fn reregistrations(&self) -> u64 {
        self.reregistrations
    }

    /// The last response received.
    pub fn last_response(&self) -> &Response {
        &self.last
    }

    /// The iceoryx2 node of this client.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Registers a grasp (blocking). The daemon builds a solver for it with `settings` (every
    /// field travels) and solves it once for `problem.wrench`; the response is returned.
    /// This allocates; with [`crate::alloc::Recycling`] as the global allocator, the solves,
    /// sends and polls after it allocate nothing that reaches the system allocator.
    pub fn register(
        &mut self,
        problem: &fop::Problem,
        settings: &fop::Settings,
    ) -> Result<&Response, ClientError> {
        self.register_with_object(problem, settings, [0.0; 3])
    }

    /// Like [`register`](Self::register), and tells the daemon the extents of the object's
    /// box (object frame, metres) so the Foxglove scene can draw it.
    pub fn register_with_object(
        &mut self,
        problem: &fop::Problem,
        settings: &fop::Settings,
        object_size: [f64; 3],
    ) -> Result<&Response, ClientError> {
        let mut req =
            Request::register(problem, settings).map_err(|_| ClientError::TooManyContacts)?;
        req.object_size = object_size;
        if self.opts.wait == WaitMode::Event {
            req.flags |= msg::FLAG_NOTIFY;
        }
        self.register = Some(req);
        self.register_blocking()?;
        Ok(&self.last)
    }

    /// Forgets the session without unregistering, so that dropping the client only closes
    /// its port (for tests of the daemon's handling of clients that vanish).
    #[doc(hidden)]
    pub fn forget_session_for_tests(&mut self) {
        self.register = None;
    }

    /// Registers a raw request as is (for tests of the daemon's input checks).
    pub fn register_raw(&mut self, req: Box<Request>) -> Result<&Response, ClientError> {
        self.register = Some(req);
        self.register_blocking()?;
        Ok(&self.last)
    }

    /// Registers `problem` but overwrites the contact-count field of the request in shared
    /// memory with `len` (for tests of the daemon's handling of corrupt requests).
    #[doc(hidden)]
    pub fn register_with_corrupt_length(
        &mut self,
        problem: &fop::Problem,
        len: u64,
    ) -> Result<&Response, ClientError> {
        self.register = Some(
            Request::register(problem, &fop::Settings::default())
                .map_err(|_| ClientError::TooManyContacts)?,
        );
        self.corrupt_len = Some(len);
        let r = self.register_blocking();
        self.corrupt_len = None;
        r?;
        Ok(&self.last)
    }

    fn register_blocking(&mut self) -> Result<(), ClientError> {
        self.in_flight = None;
        self.send_register()?;
        self.wait_in_flight()?;
        self.finish_register()
    }

    fn finish_register(&mut self) -> Result<(), ClientError> {
        check(&self.last)?;
        self.session = self.last.session;
        self.server_event_mode = self.last.server_mode == 1;
        // With `alloc::Recycling` as the global allocator, the requests to come find their
        // blocks on this thread's lists.
        crate::alloc::prime();
        Ok(())
    }

    /// Solves the registered grasp for `wrench`, blocking up to the timeout.
    pub fn solve(&mut self, wrench: [f64; 6]) -> Result<&Response, ClientError> {
        self.solve_pose(wrench, None)
    }

    /// Like [`solve`](Self::solve), also sending the object's pose in the world
    /// (`[x, y, z, qx, qy, qz, qw]`; the daemon draws the scene with it).
    pub fn solve_at(&mut self, wrench: [f64; 6], pose: [f64; 7]) -> Result<&Response, ClientError> {
        self.solve_pose(wrench, Some(pose))
    }

    fn solve_pose(
        &mut self,
        wrench: [f64; 6],
        pose: Option<[f64; 7]>,
    ) -> Result<&Response, ClientError> {
        if self.register.is_none() {
            return Err(ClientError::Usage("solve before register"));
        }
        self.in_flight = None;
        self.resend_after_register = None;
        self.send_small(kind::SOLVE, wrench, pose)?;
        self.wait_in_flight()?;
        if self.last.code() == Some(Code::UnknownSession) {
            self.reregistrations += 1;
            self.register_blocking()?;
            self.send_small(kind::SOLVE, wrench, pose)?;
            self.wait_in_flight()?;
        }
        check(&self.last)?;
        Ok(&self.last)
    }

    /// Sends a solve request without waiting. Fails if a request is still pending.
    pub fn send(&mut self, wrench: [f64; 6]) -> Result<(), ClientError> {
        self.send_pose(wrench, None)
    }

    /// Like [`send`](Self::send), also sending the object's pose in the world.
    pub fn send_at(&mut self, wrench: [f64; 6], pose: [f64; 7]) -> Result<(), ClientError> {
        self.send_pose(wrench, Some(pose))
    }

    fn send_pose(&mut self, wrench: [f64; 6], pose: Option<[f64; 7]>) -> Result<(), ClientError> {
        if self.register.is_none() {
            return Err(ClientError::Usage("send before register"));
        }
        if self.in_flight.is_some() {
            return Err(ClientError::Usage("a request is still pending"));
        }
        self.send_small(kind::SOLVE, wrench, pose)
    }

    /// Releases the session now (blocking up to the timeout). Dropping the client does the
    /// same without waiting for the answer.
    pub fn unregister(&mut self) -> Result<(), ClientError> {
        if self.register.is_none() {
            return Ok(());
        }
        self.in_flight = None;
        self.resend_after_register = None;
        self.send_small(kind::UNREGISTER, [0.0; 6], None)?;
        self.register = None;
        self.wait_in_flight()?;
        check(&self.last)
    }

    /// True while a request sent by [`send`](Self::send) is unanswered.
    pub fn is_pending(&self) -> bool {
        self.in_flight.is_some()
    }

    /// Checks once, without blocking, for the response to [`send`](Self::send).
    /// `Ok(None)`: not there yet (or a transparent re-register is in progress).
    pub fn poll(&mut self) -> Result<Option<&Response>, ClientError> {
        let Some(f) = &self.in_flight else {
            return Err(ClientError::Usage("poll with nothing pending"));
        };
        let got = f.response.receive().map_err(ipc("receive"))?;
        match got {
            None => {
                let timeout = if f.kind == kind::REGISTER {
                    self.opts.register_timeout.max(self.opts.timeout)
                } else {
                    self.opts.timeout
                };
                if f.sent.elapsed() > timeout {
                    self.in_flight = None;
                    self.resend_after_register = None;
                    return Err(ClientError::Timeout);
                }
                Ok(None)
            }
            Some(r) => {
                self.last.copy_from(r.payload());
                drop(r);
                let f = self.in_flight.take().expect("in flight");
                if f.kind == kind::REGISTER {
                    self.finish_register()?;
                    if let Some((w, pose)) = self.resend_after_register.take() {
                        self.send_small(kind::SOLVE, w, pose)?;
                    }
                    return Ok(None);
                }
                if self.last.code() == Some(Code::UnknownSession) && self.register.is_some() {
                    self.reregistrations += 1;
                    self.resend_after_register = Some((f.wrench, f.pose));
                    self.send_register()?;
                    return Ok(None);
                }
                check(&self.last)?;
                Ok(Some(&self.last))
            }
        }
    }

    fn after_send(
        &mut self,
        response: Pending,
        kind: u32,
        wrench: [f64; 6],
        pose: Option<[f64; 7]>,
    ) -> Result<(), ClientError> {
        if response.number_of_server_connections() == 0 {
            return Err(ClientError::NoServer);
        }
        if self.server_event_mode
            && let Some(w) = &self.wake
        {
            let _ = w.notify();
        }
        self.in_flight = Some(InFlight {
            response,
            kind,
            wrench,
            pose,
            sent: Instant::now(),
        });
        Ok(())
    }

    fn send_register(&mut self) -> Result<(), ClientError> {
        let reg = self.register.as_ref().expect("register request");
        self.seq += 1;
        let mut req = reg.clone();
        req.seq = self.seq;
        let wrench = req.wrench;
        let loan = self.rpc.loan_uninit().map_err(ipc("loan request"))?;
        let mut loan = loan.write_payload(*req);
        if let Some(len) = self.corrupt_len {
            let p = (loan.payload_mut() as *mut Request).cast::<u8>();
            // SAFETY: CONTACTS_LEN_OFFSET is the u64 length of `contacts` inside the Request
            // (checked by the layout tests); the payload is never dropped as a Rust value.
            unsafe {
                p.add(msg::CONTACTS_LEN_OFFSET)
                    .cast::<u64>()
                    .write_unaligned(len)
            };
        }
        let pending = loan.send().map_err(ipc("send request"))?;
        // A fresh register always tells us the server mode; until then, notify.
        self.server_event_mode = true;
        self.after_send(pending, kind::REGISTER, wrench, None)
    }

    fn send_small(
        &mut self,
        kind: u32,
        wrench: [f64; 6],
        pose: Option<[f64; 7]>,
    ) -> Result<(), ClientError> {
        self.seq += 1;
        let mut flags = self
            .register
            .as_ref()
            .map_or(0, |r| r.flags & msg::FLAG_NOTIFY);
        if pose.is_some() {
            flags |= msg::FLAG_POSE;
        }
        let mut loan = self.rpc.loan_uninit().map_err(ipc("loan request"))?;
        // SAFETY: the loaned payload is valid for writes of a Request; `write_small_request`
        // initialises every field.
        let loan = unsafe {
            msg::write_small_request(
                loan.payload_mut().as_mut_ptr(),
                kind,
                flags,
                self.seq,
                self.session,
                wrench,
                pose.unwrap_or(msg::IDENTITY_POSE),
            );
            loan.assume_init()
        };
        let pending = loan.send().map_err(ipc("send request"))?;
        self.after_send(pending, kind, wrench, pose)
    }

    fn wait_in_flight(&mut self) -> Result<(), ClientError> {
        let f = self
            .in_flight
            .take()
            .ok_or(ClientError::Usage("nothing pending"))?;
        let timeout = if f.kind == kind::REGISTER {
            self.opts.register_timeout.max(self.opts.timeout)
        } else {
            self.opts.timeout
        };
        let deadline = f.sent + timeout;
        let mut spins: u32 = 0;
        loop {
            if let Some(r) = f.response.receive().map_err(ipc("receive"))? {
                self.last.copy_from(r.payload());
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(ClientError::Timeout);
            }
            match (&self.listener, self.opts.wait) {
                (Some(l), WaitMode::Event) => {
                    let _ = l.timed_wait(|_| {}, (deadline - now).min(Duration::from_millis(10)));
                }
                (_, WaitMode::Yield) | (None, WaitMode::Event) => std::thread::yield_now(),
                (_, WaitMode::Spin) => {
                    spins = spins.wrapping_add(1);
                    core::hint::spin_loop();
                }
            }
        }
    }
}

impl Drop for Client {
    /// Releases the session at once: a best-effort unregister that is not waited for (the
    /// daemon also frees the slots of clients whose port is gone, see `fopd::server`).
    fn drop(&mut self) {
        if self.register.is_some() && self.session != 0 {
            self.in_flight = None;
            let _ = self.send_small(kind::UNREGISTER, [0.0; 6], None);
            self.in_flight = None;
        }
    }
}

fn check(r: &Response) -> Result<(), ClientError> {
    match r.code() {
        Some(Code::Ok) => Ok(()),
        Some(code) => Err(ClientError::Rejected {
            code,
            message: r.message().to_string(),
        }),
        None => Err(ClientError::Ipc(format!("bad response code {}", r.code))),
    }
}
