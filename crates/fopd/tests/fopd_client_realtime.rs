//! The Rust client's realtime contract and the register's settings, against a real fopd (a
//! `fopd::Daemon` on its own thread, real iceoryx2 shared memory):
//! - with `fopd::alloc::Recycling` as the global allocator (wrapped here in a counter of the
//!   calling thread's allocations), `Client::solve`, `send` and `poll` allocate nothing
//!   that reaches the system allocator after `register`, in spin and event wait modes, on
//!   success and on the errors a loop meets; the answers are a local solver's, bit for bit;
//! - `register` carries every setting, `method` and `warm_start_max_steps` included: the
//!   daemon's answers equal those of a local solver with the same settings, bit for bit, and
//!   a method code or warm-start budget the daemon does not accept is refused by name.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

use fopd::alloc::Recycling;
use fopd::{Client, ClientError, ClientOptions, Code, ServerMode, WaitMode};

/// Counts the calls that reach the system allocator (`INNER`).
struct Inner;
/// Counts every allocation the Rust code makes (`OUTER`), then recycles (`Recycling` on top
/// of `Inner`), as a controller that installs `fopd::alloc::Recycling` does.
struct Outer(Recycling<Inner>);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static OUTER: Cell<u64> = const { Cell::new(0) };
    static INNER: Cell<u64> = const { Cell::new(0) };
}

fn note(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = counter.try_with(|c| c.set(c.get() + 1));
    }
}

unsafe impl GlobalAlloc for Inner {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(&INNER);
        // SAFETY: forwarded.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(&INNER);
        // SAFETY: forwarded.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        note(&INNER);
        // SAFETY: forwarded.
        unsafe { System.realloc(ptr, layout, new) }
    }
}

unsafe impl GlobalAlloc for Outer {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(&OUTER);
        // SAFETY: forwarded.
        unsafe { self.0.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(&OUTER);
        // SAFETY: forwarded.
        unsafe { self.0.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded.
        unsafe { self.0.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        note(&OUTER);
        // SAFETY: forwarded.
        unsafe { self.0.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Outer = Outer(Recycling(Inner));

/// What this thread allocated during `f`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Counts {
    /// Allocations the Rust code asked for.
    asked: u64,
    /// Of those, the ones that reached the system allocator.
    system: u64,
}

fn count<R>(f: impl FnOnce() -> R) -> (Counts, R) {
    OUTER.with(|c| c.set(0));
    INNER.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    let counts = Counts {
        asked: OUTER.with(Cell::get),
        system: INNER.with(Cell::get),
    };
    (counts, r)
}

struct Daemon {
    stop: fopd::StopHandle,
    thread: Option<std::thread::JoinHandle<Result<fopd::RunSummary, fopd::ServerError>>>,
    service: String,
}

impl Daemon {
    fn start(tag: &str, mode: ServerMode) -> Daemon {
        let service = format!("fopd-test/client-rt-{tag}-{}", std::process::id());
        let mut d = fopd::Daemon::new(fopd::Config {
            service: service.clone(),
            mode,
            log_dir: None,
            ..fopd::Config::default()
        })
        .expect("daemon");
        let stop = d.stop_handle();
        let (tx, rx) = std::sync::mpsc::channel();
        d.notify_ready(tx);
        let thread = std::thread::spawn(move || d.run());
        rx.recv_timeout(Duration::from_secs(30))
            .expect("daemon ready")
            .expect("daemon started");
        Daemon {
            stop,
            thread: Some(thread),
            service,
        }
    }

    fn stop(&mut self) {
        self.stop.stop();
        if let Some(t) = self.thread.take() {
            t.join().expect("daemon thread").expect("daemon run");
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.stop();
    }
}

fn connect(service: &str, wait: WaitMode) -> Client {
    let mut o = ClientOptions::new(service);
    o.wait = wait;
    o.timeout = Duration::from_secs(2);
    Client::connect(o).expect("connect")
}

/// The answer's numbers as bits: status, value, bound, dual, the first contact's force.
fn bits(r: &fopd::Response) -> (u32, u64, u64, [u64; 6], [u64; 6]) {
    (
        r.status,
        r.value.to_bits(),
        r.lower_bound.to_bits(),
        r.dual.map(f64::to_bits),
        r.force_slice()[0].map(f64::to_bits),
    )
}

fn local_bits(s: &fop::Solver) -> (u32, u64, u64, [u64; 6], [u64; 6]) {
    let sol = s.solution();
    (
        sol.status as u8 as u32,
        sol.value.to_bits(),
        sol.lower_bound.to_bits(),
        sol.dual.map(f64::to_bits),
        s.solution().force_global(0).map(f64::to_bits),
    )
}

fn client_loop_allocates_nothing(tag: &str, mode: ServerMode, wait: WaitMode) {
    let mut daemon = Daemon::start(tag, mode);
    let mut client = connect(&daemon.service, wait);
    let grasp = fopd::demo::demo_grasp();
    // The local twin of the daemon's solver: same problem, same settings, same wrenches.
    // Everything this test needs is allocated before the register, as a controller would.
    let mut twin = fop::Solver::new(&grasp, fop::Settings::default()).unwrap();
    twin.solve();
    const CYCLES: u32 = 400;
    let mut wrenches = Vec::with_capacity(CYCLES as usize);
    let mut answers = Vec::with_capacity(CYCLES as usize);
    let r = client
        .register(&grasp, &fop::Settings::default())
        .expect("register");
    assert_eq!(bits(r), local_bits(&twin));
    let (n, ()) = count(|| {
        for k in 0..CYCLES {
            let t = f64::from(k) * 1e-3;
            let w = fopd::demo::wrench_at(t);
            let r = if k % 2 == 0 {
                // Non-blocking: send, then poll until the answer is there.
                client.send_at(w, fopd::demo::pose_at(t)).expect("send");
                // A second send while one is pending is a usage error, not an allocation.
                assert!(matches!(client.send(w), Err(ClientError::Usage(_))));
                loop {
                    if let Some(r) = client.poll().expect("poll") {
                        break bits(r);
                    }
                    std::hint::spin_loop();
                }
            } else {
                bits(client.solve(w).expect("solve"))
            };
            wrenches.push(w);
            answers.push(r);
        }
        // Errors a loop meets: polling with nothing pending.
        assert!(matches!(client.poll(), Err(ClientError::Usage(_))));
    });
    // iceoryx2 0.10 boxes a small state for every request it loans (one allocation per
    // request); the recycling allocator serves each from the block the previous request
    // freed, so none reaches the system allocator.
    assert_eq!(n.system, 0, "{n:?} after register ({tag})");
    assert!(
        n.asked <= u64::from(CYCLES),
        "{n:?}: more than one per request"
    );
    for (k, (w, a)) in wrenches.iter().zip(&answers).enumerate() {
        twin.set_wrench(*w).unwrap();
        twin.solve();
        assert_eq!(*a, local_bits(&twin), "cycle {k}");
    }
    daemon.stop();
}

#[test]
fn rust_client_spin_against_a_busy_daemon_allocates_nothing_after_register() {
    client_loop_allocates_nothing("spin", ServerMode::Busy, WaitMode::Spin);
}

#[test]
fn rust_client_event_against_an_event_daemon_allocates_nothing_after_register() {
    client_loop_allocates_nothing("event", ServerMode::Event, WaitMode::Event);
}

/// Registers the demo grasp with `settings`, streams wrenches, and checks every answer (and
/// its Newton steps) against a local solver with the same settings.
fn daemon_answers_as_a_local_solver(client: &mut Client, settings: fop::Settings) {
    let grasp = fopd::demo::demo_grasp();
    let mut twin = fop::Solver::new(&grasp, settings).unwrap();
    twin.solve();
    let what = format!(
        "{:?}, warm budget {}",
        settings.method, settings.warm_start_max_steps
    );
    let r = client.register(&grasp, &settings).expect("register");
    assert_eq!(bits(r), local_bits(&twin), "{what}: register");
    for k in 0..40 {
        let w = fopd::demo::wrench_at(f64::from(k) * 0.02);
        let r = client.solve(w).expect("solve");
        twin.set_wrench(w).unwrap();
        let sol = twin.solve();
        let steps = sol.steps;
        let warm = sol.warm_started;
        // The local solves use the method asked for, and the daemon's match them step for
        // step and bit for bit.
        match settings.method {
            fop::Method::Barrier => assert_eq!(steps.primal_dual, 0, "{what}: solve {k}"),
            fop::Method::PrimalDual => {
                assert_eq!(steps.phase1 + steps.phase2, 0, "{what}: solve {k}")
            }
            fop::Method::Auto => {}
        }
        assert_eq!(bits(r), local_bits(&twin), "{what}: solve {k}");
        assert_eq!(r.newton_steps, steps.total(), "{what}: solve {k}: steps");
        assert_eq!(r.phase1_steps, steps.phase1, "{what}: solve {k}: phase I");
        assert_eq!(r.warm_started == 1, warm, "{what}: solve {k}: warm");
    }
}

#[test]
fn register_carries_the_method_and_the_warm_start_budget() {
    let daemon = Daemon::start("settings", ServerMode::Event);
    let mut client = connect(&daemon.service, WaitMode::Event);
    let d = fop::Settings::default();
    for settings in [
        fop::Settings {
            method: fop::Method::Barrier,
            ..d
        },
        fop::Settings {
            method: fop::Method::PrimalDual,
            rel_tol: 1e-6,
            ..d
        },
        fop::Settings {
            warm_start_max_steps: 1,
            ..d
        },
        fop::Settings {
            method: fop::Method::Barrier,
            warm_start_max_steps: 2,
            rel_tol: 1e-5,
            ..d
        },
    ] {
        daemon_answers_as_a_local_solver(&mut client, settings);
    }
}

#[test]
fn register_refuses_an_unknown_method_or_a_warm_budget_above_the_cap() {
    let daemon = Daemon::start("refuse", ServerMode::Event);
    let mut client = connect(&daemon.service, WaitMode::Event);
    let grasp = fopd::demo::demo_grasp();
    let cap = fopd::Config::default().newton_step_cap;
    let mut unknown_method = fopd::Request::register(&grasp, &fop::Settings::default()).unwrap();
    unknown_method.method = 3;
    let mut warm_budget = fopd::Request::register(&grasp, &fop::Settings::default()).unwrap();
    warm_budget.warm_start_max_steps = cap + 1;
    for (req, want) in [
        (unknown_method, "method: unknown code 3"),
        (warm_budget, "warm_start_max_steps"),
    ] {
        match client.register_raw(req) {
            Err(ClientError::Rejected { code, message }) => {
                assert_eq!(code, Code::Invalid);
                assert!(message.contains(want), "{message}");
            }
            other => panic!("expected a rejection naming {want}: {other:?}"),
        }
    }
}
