//! Writes real fopd logs for the CLI tests without a daemon: the log format's own writer
//! (`fop_log::file::LogFile`, the one `fopd` writes with) fed with real solves of the demo
//! hand, each request checked and its solver built by the daemon's own validation
//! (`fop_log::check`), so `fop replay` agrees with every record.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use fop_log::check::{Accepted, Limits, check_request};
use fop_log::file::{LogFile, Topic};
use fop_log::record::{LogRequest, LogResponse, Num, nums};
use fop_log::wire::{self, RequestFields, WireContact, kind};

/// The client port id written into the log.
const CLIENT: u128 = 0x0123_4567_89ab_cdef;
/// The session the daemon would give the first register (generation 1, slot 0).
const SESSION: u64 = 1 << 16;

/// The demo hand of `fopd demo`: `four_finger_palm` on an 8 cm, 0.5 kg box.
pub fn demo_grasp() -> fop::Problem {
    use fop_models::{Hand, Object, Pose};
    let object = Object::box_([0.08, 0.08, 0.08], 0.5).with_com([0.0, 0.0, -0.01]);
    fop::Problem {
        contacts: fop_models::grasp(&object, &Hand::four_finger_palm(), &Pose::identity()),
        wrench: [0.0, 0.0, -4.905, 0.0, 0.0, 0.0],
        objective: fop::Objective::MaxForce,
    }
}

fn wrench(k: usize) -> [f64; 6] {
    let s = k as f64 * 0.01;
    [
        0.3 * s.sin(),
        0.2 * s.cos(),
        -4.905,
        0.002 * s.sin(),
        0.0,
        0.001,
    ]
}

fn pose(k: usize) -> [f64; 7] {
    let s = k as f64 * 0.01;
    let (qs, qc) = (0.25 * s.sin()).sin_cos();
    [0.1 * s.sin(), 0.05 * s.cos(), 0.2, 0.0, 0.0, qs, qc]
}

/// The logged response of a solve, as the daemon fills it.
fn response(id: u64, t_ns: u64, seq: u64, sol: &fop::Solution, solve_ns: u64) -> LogResponse {
    let forces: Vec<[f64; 6]> = (0..sol.num_contacts())
        .map(|i| *sol.force_global(i))
        .collect();
    let f_max = if sol.status.has_feasible_forces() {
        forces
            .iter()
            .map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt())
            .fold(0.0, f64::max)
    } else {
        f64::NAN
    };
    LogResponse {
        id,
        t_ns,
        client: format!("{CLIENT:032x}"),
        seq,
        session: SESSION,
        code: "ok".into(),
        status: sol.status.name().into(),
        value: Num(sol.value),
        lower_bound: Num(sol.lower_bound),
        f_max: Num(f_max),
        dual: nums(&sol.dual),
        newton_steps: sol.steps.total(),
        phase1_steps: sol.steps.phase1,
        warm_started: sol.warm_started,
        solve_ns,
        handle_ns: solve_ns + 1000,
        forces: forces.iter().map(nums).collect(),
        error: None,
    }
}

/// Writes a complete log at `path`: a register of the demo hand, `solves` solves with poses
/// (scene and transform messages too), an unregister; a chunk is ended every 50 records.
pub fn write_log(path: &Path, solves: usize) {
    let grasp = demo_grasp();
    let limits = Limits::default();
    let contacts: Vec<WireContact> = grasp
        .contacts
        .iter()
        .map(WireContact::from_contact)
        .collect();
    let file = File::create(path).unwrap();
    let mut log = LogFile::create(BufWriter::new(file)).unwrap();
    let t0 = 1_700_000_000_000_000_000u64;
    let write = |log: &mut LogFile<_>, topic, t, data: Vec<u8>| log.write(topic, t, &data).unwrap();

    let register = RequestFields {
        kind: kind::REGISTER,
        seq: 1,
        wrench: grasp.wrench,
        object_size: [0.08, 0.08, 0.08],
        contacts_len: contacts.len() as u64,
        ..RequestFields::default()
    };
    let Ok(Accepted::Register(mut solver)) = check_request(&register, &contacts, &limits) else {
        panic!("the demo grasp is valid");
    };
    let sol = solver.solve().clone();
    let q = LogRequest::new(0, t0, CLIENT, &register, &contacts, &limits);
    write(
        &mut log,
        Topic::Request,
        t0,
        serde_json::to_vec(&q).unwrap(),
    );
    write(
        &mut log,
        Topic::Response,
        t0 + 1,
        serde_json::to_vec(&response(0, t0, 1, &sol, 5000)).unwrap(),
    );

    for k in 0..solves {
        let id = k as u64 + 1;
        let t = t0 + id * 1_000_000;
        let req = RequestFields {
            kind: kind::SOLVE,
            flags: wire::FLAG_POSE,
            seq: id + 1,
            session: SESSION,
            wrench: wrench(k),
            pose: pose(k),
            ..RequestFields::default()
        };
        solver.set_wrench(req.wrench).unwrap();
        let sol = solver.solve().clone();
        let q = LogRequest::new(id, t, CLIENT, &req, &[], &limits);
        write(&mut log, Topic::Request, t, serde_json::to_vec(&q).unwrap());
        let r = response(id, t, id + 1, &sol, 3000);
        write(
            &mut log,
            Topic::Response,
            t + 1,
            serde_json::to_vec(&r).unwrap(),
        );
        let forces: Vec<[f64; 6]> = (0..sol.num_contacts())
            .map(|i| *sol.force_global(i))
            .collect();
        write(
            &mut log,
            Topic::Transform,
            t,
            fop_log::scene::transform(SESSION, t, req.pose),
        );
        write(
            &mut log,
            Topic::Scene,
            t,
            fop_log::scene::scene(SESSION, t, &contacts, &forces, register.object_size),
        );
        if k % 50 == 49 {
            log.end_chunk().unwrap();
        }
    }
    let id = solves as u64 + 1;
    let t = t0 + id * 1_000_000;
    let unregister = RequestFields {
        kind: kind::UNREGISTER,
        seq: id + 1,
        session: SESSION,
        ..RequestFields::default()
    };
    let q = LogRequest::new(id, t, CLIENT, &unregister, &[], &limits);
    write(&mut log, Topic::Request, t, serde_json::to_vec(&q).unwrap());
    let mut r = response(id, t, id + 1, &sol, 0);
    r.status = "unsolved".into();
    write(
        &mut log,
        Topic::Response,
        t + 1,
        serde_json::to_vec(&r).unwrap(),
    );
    log.finish(Default::default()).unwrap();
}
