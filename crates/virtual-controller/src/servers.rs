//! The virtual controller's four servers: RTDE, Dashboard, the secondary and the primary
//! interface, one thread per connection, all working on the controller's shared state.

use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread;
use std::time::{Duration, Instant};

use crate::ur::dashboard::GREETING;
use crate::ur::rtde::client::{FrameReader, RtdeError};
use crate::ur::rtde::codec::{
    ClientPackage, ControllerPackage, DataType, DecodeError, FieldType, ProtocolVersion,
};
use crate::ur::rtde::recipe::{Field, Recipe};

use super::rtde_fields;

use super::dashboard_server;
use super::secondary_stream::{self, Layout, STATE_PERIOD};
use super::urscript::intake;
use super::{OutputRecipe, Session, Shared, has_output, register};
use crate::ur::secondary::RobotMessage;

/// How long input registers stay `IN_USE` after the connection that held them closed (a real
/// controller may keep an old RTDE connection open for a moment: UR's Client Library,
/// `rtde_client.cpp`, setupInputs).
const INPUT_RELEASE_DELAY: Duration = Duration::from_millis(300);

/// The longest script (or line) the secondary interface takes, bytes; and how long an
/// unfinished one may take to arrive.
const MAX_SCRIPT: usize = 1 << 20;
const SCRIPT_ARRIVAL: Duration = Duration::from_secs(10);

/// The RTDE inputs besides the registers, with their types (RTDE guide, field table: all
/// "3.3.0/5.0.0"). SDU's ur_rtde sets each up (its `RTDEIOInterface` and control interface
/// number their input recipes 1, 2, 3, ... in the order of their setups, so one refused setup
/// shifts every later recipe). The digital outputs take effect; the speed slider and the
/// analog outputs are taken and not modelled.
const STANDARD_INPUTS: [(&str, DataType); 12] = [
    ("speed_slider_mask", DataType::Uint32),
    ("speed_slider_fraction", DataType::Double),
    ("standard_digital_output_mask", DataType::Uint8),
    ("standard_digital_output", DataType::Uint8),
    ("configurable_digital_output_mask", DataType::Uint8),
    ("configurable_digital_output", DataType::Uint8),
    ("tool_digital_output_mask", DataType::Uint8),
    ("tool_digital_output", DataType::Uint8),
    ("standard_analog_output_mask", DataType::Uint8),
    ("standard_analog_output_type", DataType::Uint8),
    ("standard_analog_output_0", DataType::Double),
    ("standard_analog_output_1", DataType::Double),
];

/// The digital outputs after the output fields of one input package: each
/// `<group>_digital_output_mask` says which bits of `<group>_digital_output` to set.
fn apply_digital_outputs(outputs: u32, values: &[(&str, u64)]) -> u32 {
    let mut outputs = outputs;
    for (group, shift, width) in [("standard", 0, 8), ("configurable", 8, 8), ("tool", 16, 2)] {
        let get = |name: String| values.iter().find(|(n, _)| *n == name).map(|(_, v)| *v);
        let (Some(mask), Some(level)) = (
            get(format!("{group}_digital_output_mask")),
            get(format!("{group}_digital_output")),
        ) else {
            continue;
        };
        let field = (1u32 << width) - 1;
        let mask = (mask as u32 & field) << shift;
        let level = (level as u32 & field) << shift;
        outputs = (outputs & !mask) | (level & mask);
    }
    outputs
}

/// Which server a listener is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Rtde,
    Dashboard,
    Secondary,
    Primary,
    Realtime,
}

/// How long a blocking read waits before looking at the stop flag again.
const POLL: Duration = Duration::from_millis(50);

/// The most connections one interface holds at once. UR does not document a number; a
/// real controller's sockets are bounded too, and this keeps a flood of connections from
/// taking the controller's threads and memory.
pub const MAX_CONNECTIONS: usize = 32;

/// A connection silent (nothing received, no RTDE stream started) for this long makes room
/// for a new one when its interface is full.
pub const IDLE_EVICTION: Duration = Duration::from_secs(2);

/// What a connection's thread reports about it.
#[derive(Debug)]
pub(super) struct Activity {
    last_rx: std::sync::Mutex<Instant>,
    streaming: std::sync::atomic::AtomicBool,
    closed: std::sync::atomic::AtomicBool,
}

impl Activity {
    fn new() -> Self {
        Activity {
            last_rx: std::sync::Mutex::new(Instant::now()),
            streaming: std::sync::atomic::AtomicBool::new(false),
            closed: std::sync::atomic::AtomicBool::new(false),
        }
    }

    /// Bytes arrived.
    fn touch(&self) {
        if let Ok(mut t) = self.last_rx.lock() {
            *t = Instant::now();
        }
    }

    /// The connection streams RTDE data (a client that only reads is not idle).
    fn set_streaming(&self, on: bool) {
        self.streaming
            .store(on, std::sync::atomic::Ordering::Relaxed);
    }

    fn idle_for(&self) -> Option<Duration> {
        if self.streaming.load(std::sync::atomic::Ordering::Relaxed) {
            return None;
        }
        self.last_rx.lock().ok().map(|t| t.elapsed())
    }
}

/// The open connections of every interface.
#[derive(Debug, Default)]
pub(super) struct Registry {
    open: std::sync::Mutex<Vec<(Kind, Arc<Activity>, TcpStream)>>,
}

impl Registry {
    /// Takes a new connection of `kind`: when the interface is full, the longest idle one
    /// (idle for [`IDLE_EVICTION`] at least) is closed for it; with none idle, the new one is
    /// refused. Its activity, or `None` when refused.
    fn admit(&self, kind: Kind, stream: &TcpStream) -> Option<Arc<Activity>> {
        let mut open = self.open.lock().unwrap_or_else(|p| p.into_inner());
        open.retain(|(_, a, _)| !a.closed.load(std::sync::atomic::Ordering::Relaxed));
        let count = open.iter().filter(|(k, _, _)| *k == kind).count();
        if count >= MAX_CONNECTIONS {
            let oldest = open
                .iter()
                .enumerate()
                .filter(|(_, (k, _, _))| *k == kind)
                .filter_map(|(i, (_, a, _))| a.idle_for().map(|d| (i, d)))
                .filter(|(_, d)| *d >= IDLE_EVICTION)
                .max_by_key(|(_, d)| *d)
                .map(|(i, _)| i)?;
            let (_, a, s) = open.swap_remove(oldest);
            a.closed.store(true, std::sync::atomic::Ordering::Relaxed);
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
        let activity = Arc::new(Activity::new());
        let clone = stream.try_clone().ok()?;
        open.push((kind, Arc::clone(&activity), clone));
        Some(activity)
    }

    /// How many connections of `kind` are open.
    pub(super) fn count(&self, kind: Kind) -> usize {
        let open = self.open.lock().unwrap_or_else(|p| p.into_inner());
        open.iter()
            .filter(|(k, a, _)| *k == kind && !a.closed.load(std::sync::atomic::Ordering::Relaxed))
            .count()
    }
}

/// Accepts connections until the controller stops; one thread per connection.
pub(super) fn accept_loop(listener: &TcpListener, kind: Kind, shared: &Arc<Shared>) {
    while !shared.stopping() {
        match listener.accept() {
            Ok((stream, _)) => {
                if stream.set_nonblocking(false).is_err() {
                    continue;
                }
                let _ = stream.set_nodelay(true);
                let Some(activity) = shared.registry.admit(kind, &stream) else {
                    let _ = stream.shutdown(std::net::Shutdown::Both);
                    continue;
                };
                let s = Arc::clone(shared);
                thread::spawn(move || {
                    serve(kind, stream, &s, &activity);
                    activity
                        .closed
                        .store(true, std::sync::atomic::Ordering::Relaxed);
                });
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                thread::sleep(Duration::from_millis(5))
            }
            Err(_) => thread::sleep(Duration::from_millis(5)),
        }
    }
}

fn serve(kind: Kind, stream: TcpStream, s: &Arc<Shared>, activity: &Activity) {
    match kind {
        Kind::Rtde => serve_rtde(stream, s, activity),
        Kind::Dashboard => serve_dashboard(stream, s, activity),
        // Both take scripts and stream the state; only the primary gets the robot
        // messages, as on a real controller.
        Kind::Secondary => serve_secondary(stream, s, false, true, activity),
        Kind::Primary => serve_secondary(stream, s, true, true, activity),
        // The real-time interface takes scripts as the others do (ur_rtde sends
        // its control script there); its own 125/500 Hz state package is not
        // streamed (docs/ur-setup.md).
        Kind::Realtime => serve_secondary(stream, s, false, false, activity),
    }
}

/// The longest list of field names an RTDE setup may carry, bytes ("There is a maximum limit
/// of 2048 bytes to represent the list of inputs/outputs field names": UR's RTDE manual).
pub const MAX_RECIPE_NAMES: usize = 2048;

/// Whether an output recipe of `names` is over RTDE's limits: the names' bytes, or a data
/// package (3-byte header, recipe id, the fields) over 65,535 bytes.
fn output_recipe_too_big(names: &[String]) -> bool {
    let name_bytes = names.iter().map(String::len).sum::<usize>() + names.len().saturating_sub(1);
    let payload: usize = names
        .iter()
        .map(|n| rtde_fields::output_type(n).map_or(0, |t| t.size()))
        .sum();
    name_bytes > MAX_RECIPE_NAMES || payload + 4 > usize::from(u16::MAX)
}

/// One RTDE client connection.
fn serve_rtde(mut stream: TcpStream, shared: &Arc<Shared>, activity: &Activity) {
    let id = shared
        .next_session
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let (Ok(writer), Ok(kill)) = (stream.try_clone(), stream.try_clone()) else {
        return;
    };
    // Room for about two seconds of packages at 500 Hz before a slow client is dropped.
    let (tx, rx) = sync_channel::<Vec<u8>>(1024);
    thread::spawn(move || {
        let mut writer = writer;
        let _ = writer.set_write_timeout(Some(Duration::from_secs(2)));
        for bytes in rx {
            if writer.write_all(&bytes).is_err() {
                break;
            }
        }
        let _ = writer.shutdown(std::net::Shutdown::Both);
    });
    shared.lock().sessions.push(Session {
        id,
        tx: tx.clone(),
        version: ProtocolVersion::V1,
        output: None,
        started: false,
        counter: 0,
        stream: kill,
    });
    let mut version = ProtocolVersion::V1;
    let mut frames = FrameReader::new();
    let mut inputs: Vec<(u8, Recipe)> = Vec::new();
    let mut output_refused = false;
    while !shared.stopping() {
        let bytes = match frames.read_package(&mut stream, Instant::now() + POLL, "request", POLL) {
            Ok(b) => {
                activity.touch();
                b
            }
            Err(RtdeError::Timeout { .. }) => continue,
            Err(RtdeError::Decode(_)) => continue,
            Err(_) => break,
        };
        let package = match ClientPackage::decode(&bytes, version) {
            Ok((p, _)) => p,
            Err(DecodeError::UnknownPackageType { .. }) => continue,
            Err(_) => continue,
        };
        let mut st = shared.lock();
        if st.frozen || st.dead {
            continue;
        }
        let reply = match package {
            ClientPackage::RequestProtocolVersion { version: asked } => {
                match ProtocolVersion::from_number(asked) {
                    Some(v) => {
                        version = v;
                        if let Some(s) = st.sessions.iter_mut().find(|s| s.id == id) {
                            s.version = v;
                        }
                        Some(ControllerPackage::ProtocolVersionAccepted(true))
                    }
                    None => Some(ControllerPackage::ProtocolVersionAccepted(false)),
                }
            }
            ClientPackage::GetUrControlVersion => {
                Some(ControllerPackage::UrControlVersion(shared.software))
            }
            ClientPackage::TextMessage(m) => {
                st.log
                    .push(format!("RTDE message from {}: {}", m.source, m.message));
                None
            }
            // Whether a real controller takes a second output setup on a connection whose
            // first one was refused is not documented: this one does not answer it.
            ClientPackage::SetupOutputs { .. } if output_refused => {
                st.log
                    .push("a second output setup after a refused one: not answered".into());
                None
            }
            // A v2 output frequency above the controller's real-time rate (125 Hz CB3,
            // 500 Hz e-Series) or not above 0. What a real controller answers is not
            // documented: UR's RTDE guide only names the rate as the highest ("as high as
            // the real-time control loop frequency (500 Hz on e-Series ...)",
            // https://docs.universal-robots.com/tutorials/communication-protocol-tutorials/rtde-guide.html),
            // and UR's Client Library checks the range on the client side before it sends
            // (`RTDEClient::setTargetFrequency` throws "Invalid target frequency of RTDE
            // connection" for `<= 0.0 || > max_frequency_`; its test
            // `invalid_target_frequency` never reaches the robot). It might clamp, it might
            // refuse. This one takes the stricter side: recipe id 0 (the refusal a setup
            // reply can carry), no output recipe, and the connection is treated as after
            // any refused output setup. docs/ur-setup.md says so.
            ClientPackage::SetupOutputs {
                frequency_hz: Some(f),
                variables,
            } if !(f > 0.0 && f <= shared.rate_hz) => {
                st.log.push(format!(
                    "output setup at {f} Hz refused: the real-time rate is {} Hz",
                    shared.rate_hz
                ));
                output_refused = true;
                if let Some(s) = st.sessions.iter_mut().find(|s| s.id == id) {
                    s.output = None;
                }
                let types = variables
                    .iter()
                    .map(|n| {
                        rtde_fields::output_type(n).map_or(FieldType::NotFound, FieldType::Type)
                    })
                    .collect();
                Some(ControllerPackage::SetupOutputs {
                    recipe_id: Some(0),
                    types,
                })
            }
            // A recipe whose names take more than the 2048 bytes RTDE allows, or whose data
            // package would not fit RTDE's 16-bit package size, is refused as a refused
            // frequency is (recipe id 0).
            ClientPackage::SetupOutputs { variables, .. } if output_recipe_too_big(&variables) => {
                st.log.push(format!(
                    "output setup of {} fields refused: over RTDE's limits (2048 bytes of \
                     names, {} bytes a package)",
                    variables.len(),
                    u16::MAX
                ));
                output_refused = true;
                if let Some(s) = st.sessions.iter_mut().find(|s| s.id == id) {
                    s.output = None;
                }
                let types = variables
                    .iter()
                    .map(|n| {
                        rtde_fields::output_type(n).map_or(FieldType::NotFound, FieldType::Type)
                    })
                    .collect();
                Some(ControllerPackage::SetupOutputs {
                    recipe_id: Some(0),
                    types,
                })
            }
            ClientPackage::SetupOutputs {
                frequency_hz,
                variables,
            } => {
                let types: Vec<FieldType> = variables
                    .iter()
                    .map(|n| match rtde_fields::output_type(n) {
                        Some(t)
                            if !shared.missing_outputs.contains(n)
                                && has_output(&shared.software, n) =>
                        {
                            FieldType::Type(t)
                        }
                        _ => FieldType::NotFound,
                    })
                    .collect();
                let all_found = types.iter().all(|t| matches!(t, FieldType::Type(_)));
                output_refused = !all_found;
                let every = match frequency_hz {
                    Some(f) if f.is_finite() && f > 0.0 => {
                        ((shared.rate_hz / f).round() as u64).max(1)
                    }
                    _ => 1,
                };
                let recipe_id = (version == ProtocolVersion::V2).then_some(1);
                // Joints streamed from the first package on (the cell works them out at the
                // full rate from its next tick; the real-time loop keeps this up to date).
                if all_found
                    && variables.iter().any(|n| {
                        matches!(
                            n.as_str(),
                            "actual_q" | "target_q" | "actual_qd" | "target_qd"
                        )
                    })
                {
                    st.cell.set_joints_streamed(true);
                }
                if let Some(s) = st.sessions.iter_mut().find(|s| s.id == id) {
                    s.output = all_found.then(|| OutputRecipe {
                        id: recipe_id,
                        fields: variables
                            .iter()
                            .zip(&types)
                            .filter_map(|(n, t)| match t {
                                FieldType::Type(d) => Some((n.clone(), *d)),
                                _ => None,
                            })
                            .collect(),
                        every,
                    });
                }
                Some(ControllerPackage::SetupOutputs { recipe_id, types })
            }
            ClientPackage::SetupInputs { variables } => {
                let types: Vec<FieldType> = variables
                    .iter()
                    .map(|n| {
                        let standard = STANDARD_INPUTS
                            .iter()
                            .find(|(name, _)| name == n)
                            .map(|(_, t)| *t);
                        let known = standard.or_else(|| {
                            n.starts_with("input_")
                                .then(|| rtde_fields::input_type(n))
                                .flatten()
                                .filter(|_| {
                                    register(n).is_some() && has_output(&shared.software, n)
                                })
                        });
                        let held = st.input_owners.get(n).is_some_and(|o| {
                            *o != id
                                && st
                                    .released_at
                                    .get(o)
                                    .is_none_or(|t| t.elapsed() < INPUT_RELEASE_DELAY)
                        });
                        match known {
                            None => FieldType::NotFound,
                            Some(_) if held => FieldType::InUse,
                            Some(t) => FieldType::Type(t),
                        }
                    })
                    .collect();
                let ok = types.iter().all(|t| matches!(t, FieldType::Type(_)));
                let recipe_id = if ok {
                    let rid = u8::try_from(inputs.len() + 1).unwrap_or(u8::MAX);
                    for n in &variables {
                        st.input_owners.insert(n.clone(), id);
                    }
                    let fields = variables
                        .iter()
                        .zip(&types)
                        .filter_map(|(n, t)| match t {
                            FieldType::Type(d) => Some(Field {
                                name: n.clone(),
                                data_type: *d,
                            }),
                            _ => None,
                        })
                        .collect();
                    // Client data packages carry the id in both protocol versions.
                    inputs.push((
                        rid,
                        Recipe {
                            id: Some(rid),
                            fields,
                        },
                    ));
                    rid
                } else {
                    0
                };
                Some(ControllerPackage::SetupInputs { recipe_id, types })
            }
            ClientPackage::Start => {
                let s = st.sessions.iter_mut().find(|s| s.id == id);
                let ok = match s {
                    Some(s) if s.output.is_some() => {
                        s.started = true;
                        activity.set_streaming(true);
                        true
                    }
                    _ => false,
                };
                Some(ControllerPackage::StartAccepted(ok))
            }
            ClientPackage::Pause => {
                activity.set_streaming(false);
                if let Some(s) = st.sessions.iter_mut().find(|s| s.id == id) {
                    s.started = false;
                }
                Some(ControllerPackage::PauseAccepted(true))
            }
            ClientPackage::DataPackage { recipe_id, payload } => {
                let recipe = recipe_id
                    .and_then(|rid| inputs.iter().find(|(r, _)| *r == rid).map(|(_, r)| r));
                if let Some(recipe) = recipe
                    && let Ok(values) = recipe.decode(recipe.id, &payload)
                {
                    let mut standard = Vec::new();
                    for (field, value) in recipe.fields.iter().zip(values) {
                        if let Some((name, _)) =
                            STANDARD_INPUTS.iter().find(|(name, _)| *name == field.name)
                        {
                            standard.push((*name, value.as_u64().unwrap_or(0)));
                        }
                        super::input_updated(&mut st, &field.name);
                        match (register(&field.name), value) {
                            (Some((true, 'i', n)), v) => {
                                st.regs.input_int[n] = v.as_i32().unwrap_or(0);
                            }
                            (Some((true, 'd', n)), v) => {
                                st.regs.input_double[n] = v.as_f64().unwrap_or(0.0);
                            }
                            (Some((true, _, n)), v) => {
                                st.regs.input_bit[n] = v.as_u64().unwrap_or(0) != 0;
                            }
                            _ => {}
                        }
                    }
                    st.digital_outputs = apply_digital_outputs(st.digital_outputs, &standard);
                }
                None
            }
        };
        drop(st);
        if let Some(reply) = reply
            && let Ok(bytes) = reply.encode(version)
            && tx.try_send(bytes).is_err()
        {
            break;
        }
    }
    let mut st = shared.lock();
    st.sessions.retain(|s| s.id != id);
    // Its input registers stay held for a moment, as on a real controller.
    st.released_at.insert(id, Instant::now());
    let released = &st.released_at;
    let stale: Vec<u64> = released
        .iter()
        .filter(|(_, t)| t.elapsed() > INPUT_RELEASE_DELAY)
        .map(|(o, _)| *o)
        .collect();
    st.input_owners.retain(|_, owner| !stale.contains(owner));
    st.released_at.retain(|o, _| !stale.contains(o));
    let _ = stream.shutdown(std::net::Shutdown::Both);
}

/// Reads what arrived on `stream` into `buf`; `Ok(false)` when the peer closed.
fn read_some(stream: &mut TcpStream, buf: &mut Vec<u8>) -> io::Result<bool> {
    let mut chunk = [0u8; 4096];
    stream.set_read_timeout(Some(POLL))?;
    match stream.read(&mut chunk) {
        Ok(0) => Ok(false),
        Ok(n) => {
            buf.extend_from_slice(&chunk[..n]);
            Ok(true)
        }
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
            ) =>
        {
            Ok(true)
        }
        Err(e) => Err(e),
    }
}

/// Registers a dashboard, secondary or primary connection, so shutdown can close it (and, for
/// a primary one, its outbox for the robot messages); its id for [`ConnectionGuard`].
fn keep_stream(
    shared: &Arc<Shared>,
    stream: &TcpStream,
    outbox: Option<SyncSender<Vec<u8>>>,
) -> ConnectionGuard {
    let id = shared
        .next_session
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut st = shared.lock();
    if let Ok(clone) = stream.try_clone() {
        st.other_streams.insert(id, clone);
    }
    if let Some(tx) = outbox {
        st.primary_clients.insert(id, tx);
    }
    ConnectionGuard {
        shared: Arc::clone(shared),
        id,
    }
}

/// Releases a connection's sockets when its thread ends, however it ends.
struct ConnectionGuard {
    shared: Arc<Shared>,
    id: u64,
}

impl Drop for ConnectionGuard {
    fn drop(&mut self) {
        let mut st = self.shared.lock();
        if let Some(s) = st.other_streams.remove(&self.id) {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
        st.primary_clients.remove(&self.id);
    }
}

/// One Dashboard Server connection: a greeting, then one reply line per command line.
fn serve_dashboard(mut stream: TcpStream, shared: &Arc<Shared>, activity: &Activity) {
    let _guard = keep_stream(shared, &stream, None);
    let _ = stream.set_write_timeout(Some(Duration::from_secs(2)));
    if stream
        .write_all(format!("{GREETING}\n").as_bytes())
        .is_err()
    {
        return;
    }
    let mut buf = Vec::new();
    while !shared.stopping() {
        let before = buf.len();
        let read = read_some(&mut stream, &mut buf);
        if buf.len() > before {
            activity.touch();
        }
        match read {
            Ok(true) => {}
            _ => break,
        }
        // A line without its end is bounded: UR's commands are short.
        if buf.len() > 4096 && !buf.contains(&b'\n') {
            return;
        }
        while let Some(end) = buf.iter().position(|b| *b == b'\n') {
            let line: Vec<u8> = buf.drain(..=end).collect();
            let line = String::from_utf8_lossy(&line).trim().to_owned();
            let mut st = shared.lock();
            if st.frozen || st.dead {
                continue;
            }
            let now_s = st.now_s;
            let (reply, after) = dashboard_server::answer(&mut st, &shared.software, &line, now_s);
            if after == dashboard_server::After::Shutdown {
                st.dead = true;
                super::kill_connections(&mut st);
                shared
                    .stop
                    .store(true, std::sync::atomic::Ordering::Relaxed);
            }
            drop(st);
            if stream.write_all(format!("{reply}\n").as_bytes()).is_err()
                || after != dashboard_server::After::Continue
            {
                return;
            }
        }
    }
}

/// The build date the version message gives.
const BUILD_DATE: &str = "22-03-2022, 10:00:00";

/// One secondary- or primary-interface connection: scripts in; the version message and the
/// robot state at 10 Hz out (see [`secondary_stream`]), and on a primary one (`primary`) the
/// robot messages too. This thread writes everything that goes out, so packages never
/// interleave; the robot messages come through its outbox (a secondary one has none).
///
/// What arrives is taken piece by piece as it completes ([`intake`]): a program from its
/// `def`/`sec` line to its `end` in the first column, a controller command, or any other line
/// as a single-line program; [`super::programs`] compiles and starts or refuses each. A
/// program that does not compile is refused with URControl's runtime-exception message (to
/// the primary connections). A text is bounded in size and in the time it may take to
/// arrive. A client that reads nothing for long enough
/// to fill its socket's buffers is dropped after a 2 s write timeout.
fn serve_secondary(
    mut stream: TcpStream,
    shared: &Arc<Shared>,
    primary: bool,
    stream_state: bool,
    activity: &Activity,
) {
    let (outbox, inbox) = sync_channel::<Vec<u8>>(64);
    let _guard = keep_stream(shared, &stream, primary.then_some(outbox));
    let _ = stream.set_write_timeout(Some(Duration::from_secs(2)));
    let layout = Layout::of(&shared.software);
    if stream_state
        && stream
            .write_all(&secondary_stream::version_message(
                &shared.software,
                BUILD_DATE,
            ))
            .is_err()
    {
        return;
    }
    let mut next_state = Instant::now();
    let mut buf = Vec::new();
    let mut open = true;
    let mut started: Option<Instant> = None;
    while open && !shared.stopping() {
        let before = buf.len();
        open = matches!(read_some(&mut stream, &mut buf), Ok(true));
        if buf.len() > before {
            activity.touch();
        }
        // A long program arrives in many reads: it is looked at again only when an `end` in
        // the first column may have come (or the client left), not on every read.
        let arrived_end = buf[before.saturating_sub(4)..]
            .windows(4)
            .any(|w| w == b"\nend");
        let in_program = buf.starts_with(b"def ") || buf.starts_with(b"sec ");
        for message in inbox.try_iter() {
            if stream.write_all(&message).is_err() {
                return;
            }
        }
        let now = Instant::now();
        if stream_state && now >= next_state {
            // On time at 10 Hz on average; after a stall, from now on.
            next_state = (next_state + STATE_PERIOD).max(now);
            let state = {
                let st = shared.lock();
                if st.dead {
                    return;
                }
                (!st.frozen).then(|| super::secondary_state(&st)).flatten()
            };
            if let Some(state) = state
                && stream
                    .write_all(&secondary_stream::robot_state(&state, layout))
                    .is_err()
            {
                return;
            }
        }
        if buf.is_empty() {
            started = None;
            continue;
        }
        let since = *started.get_or_insert_with(Instant::now);
        if buf.len() > MAX_SCRIPT || since.elapsed() > SCRIPT_ARRIVAL {
            let message = format!(
                "virtual controller: script not run: {} bytes without a complete program \
                 (over {} bytes or {:?}); the connection is closed",
                buf.len(),
                MAX_SCRIPT,
                SCRIPT_ARRIVAL
            );
            let mut st = shared.lock();
            st.log.push(message.clone());
            super::broadcast(&mut st, &RobotMessage::Text(message));
            return;
        }
        if in_program && !arrived_end && open {
            continue;
        }
        let text = String::from_utf8_lossy(&buf).into_owned();
        let (pieces, used) = intake::take(&text, !open);
        if used >= text.len() {
            buf.clear();
        } else if used > 0 {
            buf = text.as_bytes()[used..].to_vec();
        }
        if used > 0 {
            started = None;
        }
        if pieces.is_empty() {
            continue;
        }
        // Compiled here, outside the controller's lock; started under it.
        super::programs::take(shared, pieces);
    }
}
