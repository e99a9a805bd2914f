//! `fopd client --trace` processes and the log they are checked against: which answered
//! requests the log holds (issue 26: nothing answered is lost when the daemon dies).

use std::collections::HashMap;
use std::io::BufRead;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};

use fop_log::{LogResponse, TOPIC_RESPONSE, read_log};

/// The Unix time in nanoseconds (the clock `fopd client --trace` stamps answers with).
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// What a traced client reported so far.
#[derive(Default, Debug)]
pub struct Trace {
    /// The client's iceoryx2 port id, as the daemon logs it.
    pub client: Option<u128>,
    /// (seq, arrival time in Unix ns, round trip in ns) of each answer.
    pub answers: Vec<(u64, u64, u64)>,
    /// Failed requests.
    pub failed: u64,
    /// The client's final JSON line, if it got that far.
    pub summary: Option<serde_json::Value>,
}

/// A running `fopd client --trace`, its lines read on a thread of their own.
pub struct TracedClient {
    pub child: Child,
    pub trace: Arc<Mutex<Trace>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl TracedClient {
    /// Starts `fopd client --trace --keep-going` on `service` with `args`; `on_summary` runs
    /// on the reader thread the moment the final line arrives.
    pub fn spawn(
        service: &str,
        args: &[&str],
        on_summary: Option<Box<dyn FnOnce() + Send>>,
    ) -> TracedClient {
        let mut child = Command::new(env!("CARGO_BIN_EXE_fopd"))
            .args(["client", "--service", service, "--trace", "--keep-going"])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn fopd client");
        let out = child.stdout.take().unwrap();
        let trace = Arc::new(Mutex::new(Trace::default()));
        let sink = trace.clone();
        let reader = std::thread::spawn(move || {
            let mut on_summary = on_summary;
            for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
                if line.starts_with('{') {
                    if let Some(f) = on_summary.take() {
                        f();
                    }
                    sink.lock().unwrap().summary = serde_json::from_str(&line).ok();
                    continue;
                }
                let mut w = line.split_whitespace();
                let mut t = sink.lock().unwrap();
                match w.next() {
                    Some("ans") => {
                        let seq = w.next().and_then(|x| x.parse().ok());
                        let at = w.next().and_then(|x| x.parse().ok());
                        let rtt = w.next().and_then(|x| x.parse().ok());
                        if let (Some(seq), Some(at), Some(rtt)) = (seq, at, rtt) {
                            t.answers.push((seq, at, rtt));
                        }
                    }
                    Some("fail") => t.failed += 1,
                    Some("registered") => {
                        let id = line.rsplit(' ').next().unwrap_or("");
                        t.client = u128::from_str_radix(id, 16).ok();
                    }
                    _ => {}
                }
            }
        });
        TracedClient {
            child,
            trace,
            reader: Some(reader),
        }
    }

    /// SIGKILLs the client (if it still runs) and waits for it and its reader.
    pub fn kill(mut self) -> Trace {
        let _ = self.child.kill();
        self.wait()
    }

    /// Waits for the client to exit and its last line to be read.
    pub fn wait(&mut self) -> Trace {
        let _ = self.child.wait();
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        std::mem::take(&mut *self.trace.lock().unwrap())
    }
}

/// Per client port id, the seqs of the requests whose response is in the logs of `dir`
/// (every file, cut off or not), sorted; and the states of the files.
pub fn logged_answers(dir: &Path) -> (HashMap<u128, Vec<u64>>, Vec<String>) {
    let mut by_client: HashMap<u128, Vec<u64>> = HashMap::new();
    let mut states = Vec::new();
    for f in super::mcap_files(dir) {
        let r = read_log(&f, &[TOPIC_RESPONSE]).unwrap();
        states.push(format!(
            "{} ({} recovered)",
            r.state.describe(),
            r.recovered
        ));
        for m in &r.messages[0] {
            let resp: LogResponse = serde_json::from_slice(m).unwrap();
            let client = u128::from_str_radix(&resp.client, 16).unwrap();
            by_client.entry(client).or_default().push(resp.seq);
        }
    }
    for v in by_client.values_mut() {
        v.sort_unstable();
    }
    (by_client, states)
}

/// True if the log holds the answer to request `seq` of `client`.
pub fn is_logged(logged: &HashMap<u128, Vec<u64>>, client: u128, seq: u64) -> bool {
    logged
        .get(&client)
        .is_some_and(|v| v.binary_search(&seq).is_ok())
}
