//! What the server thread queues for the MCAP writer ([`Record`]), and its log form
//! ([`log_request`], [`log_response`]; the types are `fop_log::record`'s).

use fop_log::check::Limits;
use fop_log::record::{LogErrorInfo, LogRequest, LogResponse, Num, nums};
use fop_log::wire::{self, Code, MAX_CONTACTS, WireContact};

use crate::msg::{Request, Response};

/// One handled request and its response, copied by the server thread.
pub struct Record {
    /// Daemon-wide running number of the request.
    pub id: u64,
    /// Receive time, nanoseconds since the Unix epoch.
    pub t_ns: u64,
    /// Receive-to-response-sent time on the server.
    pub handle_ns: u64,
    /// iceoryx2 id of the client port.
    pub client: u128,
    /// The request (contacts only for register requests, and only if the length is valid).
    pub request: Request,
    /// The contact count as sent on the wire (may be garbage).
    pub contacts_len: u64,
    /// The response.
    pub response: Response,
}

/// Converts a record's request into its log form (`limits`: the daemon's).
pub fn log_request(rec: &Record, limits: &Limits) -> LogRequest {
    let r = &rec.request;
    let mut fields = r.fields();
    fields.contacts_len = rec.contacts_len;
    let mut buf = [WireContact::default(); MAX_CONTACTS];
    let contacts = r.wire_contacts(&mut buf).unwrap_or(&[]);
    LogRequest::new(rec.id, rec.t_ns, rec.client, &fields, contacts, limits)
}

/// Converts a record's response into its log form.
pub fn log_response(rec: &Record) -> LogResponse {
    let r = &rec.response;
    let code = r.code();
    let error = (code != Some(Code::Ok)).then(|| LogErrorInfo {
        field: wire::field_name(r.error_field).map(str::to_string),
        contact: (r.error_contact >= 0).then_some(i64::from(r.error_contact)),
        message: r.message().to_string(),
    });
    LogResponse {
        id: rec.id,
        t_ns: rec.t_ns,
        client: format!("{:032x}", rec.client),
        seq: r.seq,
        session: r.session,
        code: code.map_or_else(|| format!("code:{}", r.code), |c| c.name().to_string()),
        status: r
            .status()
            .map_or_else(|| format!("status:{}", r.status), |s| s.name().to_string()),
        value: Num(r.value),
        lower_bound: Num(r.lower_bound),
        f_max: Num(r.f_max),
        dual: nums(&r.dual),
        newton_steps: r.newton_steps,
        phase1_steps: r.phase1_steps,
        warm_started: r.warm_started != 0,
        solve_ns: r.solve_ns,
        handle_ns: rec.handle_ns,
        forces: r.force_slice().iter().map(nums).collect(),
        error,
    }
}
