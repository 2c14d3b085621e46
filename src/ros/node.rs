//! The ROS 2 node: `/robot_description` in, `~/flat_output_map`, `~/status` and the services out,
//! over ros2-client (RustDDS). A thin shell: solving is the library's, answers are
//! [`super::service`]'s, and this file only wires DDS, threads and signals.
//!
//! Threads: the DDS executor (subscription, services, status) and one solver thread. A new URDF is
//! solved on the solver thread while the previous map keeps serving; the finished map replaces it
//! in one pointer swap, and every request works on the snapshot it took when it arrived.
//! Services (`rq/<name>Request`, `rr/<name>Reply`) answer each request in the service mapping it
//! came in, Fast DDS or Cyclone ([`super::rpc`]); the parameter services are the node's own
//! ([`super::params`], same endpoints: ros2-client's are tied to one mapping and not started).

use super::args::{ParamValue, RosArgs};
use super::live::{Incoming, LiveEvent, LiveSettings, LiveState, base_sample, joint_sample};
use super::msgs::*;
use super::params::{self, Params};
use super::rpc::{Payload, RawAdapter, RawRequest, RpcError, ServiceEndpoints, decode_body, decode_request, request_mapping};
use super::service::{Decoded, Limits, LogLimiter, Served, ServiceReply, ServiceRequest, admit, fit_reply};
use super::type_hash;
use crate::error::{Error, Result, ShellError, ShellResult};
use crate::map::{FlatOutputMap, build_bundle};
use crate::problem::Problem;
use crate::section::{Progress, Solver};
use crate::stream::BaseKind;
use futures::StreamExt;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, Publisher, QosProfile};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, RwLock, mpsc};

/// Node settings from the command line (`geoflat node ...`) and `--ros-args`.
#[derive(Clone, Debug, Default)]
pub struct NodeSettings {
    /// Publish (latched) and use this URDF instead of waiting for robot_state_publisher.
    pub urdf_file: Option<String>,
    /// Problem file (overridden by the `problem` / `problem_file` parameters).
    pub problem_file: Option<String>,
    pub ros: RosArgs,
}

const DEFAULT_NODE: &str = "geoflat";

/// What the DDS side publishes for the other threads.
enum Outgoing {
    Status(String),
    Map(Box<FlatOutputMapMsg>),
}

fn latched() -> QosProfile {
    QosProfile::publisher_default().reliability_reliable(WhenFull::DEFAULT).durability(Durability::TransientLocal).history(History::KeepLast { depth: 1 })
}

/// Services: reliable, volatile (what every RMW's service default matches). The depth is deeper
/// than rmw's 10: all clients share one reply writer, and a reply lost in transit must still be in
/// its history when the client asks again after many other clients' replies went out.
fn service_qos() -> QosProfile {
    QosProfile::publisher_default().reliability_reliable(WhenFull::DEFAULT).durability(Durability::Volatile).history(History::KeepLast { depth: 200 })
}

fn dds_err(what: &str, e: impl std::fmt::Debug) -> ShellError {
    ShellError::Dds(format!("cannot create {what}: {e:?}"))
}

/// A job of the solver thread.
enum Job {
    /// A new robot_description.
    Urdf(String),
    /// A new problem (parameters set at run time): re-solve the current robot with it.
    Problem(Box<Problem>),
}

/// Run the node until SIGINT / SIGTERM.
pub fn run(settings: NodeSettings) -> ShellResult<()> {
    // RustDDS logs through `log`; RUST_LOG selects, default warnings without RustDDS's chatter.
    // ros2-client's own ROS_DISTRO check is replaced by `check_ros_distro` (it calls every
    // distribution but the one it was built for an ERROR), whatever RUST_LOG says.
    let _ = env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn,rustdds=error"))
        .parse_filters("ros2_client::distributions=off")
        .try_init();
    check_ros_distro(std::env::var("ROS_DISTRO").ok().as_deref());
    let ros = &settings.ros;
    let node_name = ros.node_name_or(DEFAULT_NODE);
    let namespace = ros.namespace_or("/");
    let resolve = |n: &str| -> Result<Name> {
        let fq = ros.resolve_name(n, &node_name, &namespace).map_err(|e| Error::Input(e.to_string()))?;
        Name::parse(&fq).map_err(|e| Error::Input(format!("name '{fq}': {e:?}")))
    };
    let frame_id = match ros.param(&node_name, "world_frame") {
        None => "world".to_string(),
        Some(ParamValue::String(f)) => f.clone(),
        Some(other) => return Err(ShellError::Core(Error::Input(format!("parameter `world_frame` must be a string, got {other:?}")))),
    };
    let domain = match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => 0,
        Ok(v) if v.trim().is_empty() => 0,
        Ok(v) => v.trim().parse::<u16>().ok().filter(|d| *d <= 232).ok_or_else(|| Error::Input(format!("ROS_DOMAIN_ID='{v}' is not a domain id (0..=232)")))?,
    };
    let live = LiveSettings::from_params(ros, &node_name)?;
    let limits = Limits::from_params(ros, &node_name).map_err(Error::Input)?;
    let urdf_from_file = match &settings.urdf_file {
        Some(path) => Some(std::fs::read_to_string(path).map_err(|e| ShellError::Read { path: path.clone(), source: e })?),
        None => None,
    };
    // Where the problem comes from (a bad one is reported in the status).
    let params = Params::from_args(ros, &node_name, settings.problem_file.clone());
    let problem = params.problem();

    let shutdown = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&shutdown)).map_err(|e| ShellError::Dds(format!("cannot install the signal handler: {e}")))?;
    }

    // Every topic of the context announces its REP-2011 type hash (USER_DATA `typehash=...;`, as
    // rmw does): the node's topics, /parameter_events, /rosout and ros_discovery_info.
    let context =
        Context::with_options(ContextOptions::new().domain_id(domain).type_hashes(type_hash::rihs01_of_dds_type)).map_err(|e| dds_err("the DDS context", e))?;
    let mut node = context
        .new_node(
            NodeName::new(&namespace, &node_name).map_err(|e| Error::Input(format!("node name: {e:?}")))?,
            NodeOptions::new().enable_rosout(true).start_parameter_services(false),
        )
        .map_err(|e| dds_err("the node", e))?;

    let desc_name = resolve("/robot_description")?;
    let string_type = MessageTypeName::new("std_msgs", "String");
    let desc_topic = node.create_topic(&desc_name, string_type.clone(), &latched()).map_err(|e| dds_err("/robot_description", e))?;
    let desc_sub = node.create_subscription::<StringMsg>(&desc_topic, Some(latched())).map_err(|e| dds_err("the robot_description subscription", e))?;
    let desc_pub = match urdf_from_file {
        Some(_) => Some(node.create_publisher::<StringMsg>(&desc_topic, Some(latched())).map_err(|e| dds_err("the robot_description publisher", e))?),
        None => None,
    };
    let map_topic = node
        .create_topic(&resolve("~/flat_output_map")?, MessageTypeName::new("geoflat_msgs", "FlatOutputMap"), &latched())
        .map_err(|e| dds_err("~/flat_output_map", e))?;

    let status_topic = node.create_topic(&resolve("~/status")?, string_type, &latched()).map_err(|e| dds_err("~/status", e))?;
    let mut status_pub: Option<Publisher<StringMsg>> = None;
    let mut map_pub: Option<Publisher<FlatOutputMapMsg>> = None;
    let node_name_dds = NodeName::new(&namespace, &node_name).map_err(|e| Error::Input(format!("node name: {e:?}")))?;
    let flat_srv = service_endpoints(&context, &node_name_dds, &resolve("~/to_flat_output")?, "geoflat_msgs", "ToFlatOutput")
        .map_err(|e| dds_err("~/to_flat_output", e))?;
    let lift_srv = service_endpoints(&context, &node_name_dds, &resolve("~/lift_trajectory")?, "geoflat_msgs", "LiftTrajectory")
        .map_err(|e| dds_err("~/lift_trajectory", e))?;

    let param_srvs =
        ["list_parameters", "get_parameters", "get_parameter_types", "describe_parameters", "set_parameters", "set_parameters_atomically"].map(|n| {
            let srv: String = n.split('_').map(|w| w[..1].to_uppercase() + &w[1..]).collect();
            resolve(&format!("~/{n}"))
                .map_err(ShellError::from)
                .and_then(|name| service_endpoints(&context, &node_name_dds, &name, "rcl_interfaces", &srv).map_err(|e| dds_err(n, e)))
        });
    let [list_srv, get_srv, types_srv, describe_srv, set_srv, atomic_srv] = param_srvs;
    let (list_srv, get_srv, types_srv, describe_srv, set_srv, atomic_srv) = (list_srv?, get_srv?, types_srv?, describe_srv?, set_srv?, atomic_srv?);
    // The service endpoints are the participant's, not ros2-client's: enter them in the node's
    // graph information, so ROS 2 tools list the services under the node.
    for ep in [&flat_srv, &lift_srv, &list_srv, &get_srv, &types_srv, &describe_srv, &set_srv, &atomic_srv] {
        node.add_reader(ep.requests.guid().into());
        node.add_writer(rustdds::RTPSEntity::guid(&ep.replies).into());
    }
    let events_pub: Publisher<ros2_client::parameters::raw::ParameterEvent> =
        node.create_publisher(&context.get_parameter_events_topic(), None).map_err(|e| dds_err("the /parameter_events publisher", e))?;

    let stream_qos =
        QosProfile::publisher_default().reliability_reliable(WhenFull::DEFAULT).durability(Durability::Volatile).history(History::KeepLast { depth: 100 });
    // Inputs: reliable by default (what ros2 bag play and joint_state_publisher offer); best effort
    // on request, which also matches best-effort sensor publishers.
    let input_qos = if live.reliable_inputs { stream_qos.clone() } else { stream_qos.clone().reliability_best_effort() };
    let js_topic = node
        .create_topic(&resolve(&live.joint_states_topic)?, MessageTypeName::new("sensor_msgs", "JointState"), &stream_qos)
        .map_err(|e| dds_err("the joint states topic", e))?;
    let js_sub = node.create_subscription::<JointState>(&js_topic, Some(input_qos.clone())).map_err(|e| dds_err("the joint states subscription", e))?;
    let (odom_sub, pose_sub) = match live.base_kind {
        BaseKind::Odometry => {
            let t = node
                .create_topic(&resolve(&live.base_topic)?, MessageTypeName::new("nav_msgs", "Odometry"), &stream_qos)
                .map_err(|e| dds_err("the base pose topic", e))?;
            (Some(node.create_subscription::<Odometry>(&t, Some(input_qos.clone())).map_err(|e| dds_err("the odometry subscription", e))?), None)
        }
        BaseKind::PoseStamped => {
            let t = node
                .create_topic(&resolve(&live.base_topic)?, MessageTypeName::new("geometry_msgs", "PoseStamped"), &stream_qos)
                .map_err(|e| dds_err("the base pose topic", e))?;
            (None, Some(node.create_subscription::<PoseStamped>(&t, Some(input_qos.clone())).map_err(|e| dds_err("the base pose subscription", e))?))
        }
    };
    let flat_topic = node
        .create_topic(&resolve("~/flat_output")?, MessageTypeName::new("geometry_msgs", "PoseStamped"), &stream_qos)
        .map_err(|e| dds_err("~/flat_output", e))?;
    let flat_pub: Publisher<PoseStamped> = node.create_publisher(&flat_topic, Some(stream_qos.clone())).map_err(|e| dds_err("the flat output publisher", e))?;
    let tf_topic = node.create_topic(&resolve("/tf")?, MessageTypeName::new("tf2_msgs", "TFMessage"), &stream_qos).map_err(|e| dds_err("/tf", e))?;
    let tf_pub: Publisher<TfMessage> = node.create_publisher(&tf_topic, Some(stream_qos.clone())).map_err(|e| dds_err("the /tf publisher", e))?;

    let fq_node = if namespace == "/" { format!("/{node_name}") } else { format!("{namespace}/{node_name}") };
    // Map and status go out through one task that owns the publishers: each new message gets a
    // new writer, because RustDDS replays a writer's whole (lazily trimmed) history to late
    // transient_local joiners, and a late joiner must get the current map only.
    let (outgoing, outgoing_rx) = smol::channel::unbounded::<Outgoing>();
    let last_status = Arc::new(RwLock::new(String::new()));
    let status = {
        let tx = outgoing.clone();
        let last = Arc::clone(&last_status);
        let fq = fq_node.clone();
        move |text: String| {
            eprintln!("[{fq}] {text}");
            if let Ok(mut l) = last.write() {
                l.clone_from(&text);
            }
            let _ = tx.send_blocking(Outgoing::Status(text));
        }
    };
    let served: Arc<RwLock<Option<Arc<Served>>>> = Arc::new(RwLock::new(None));
    let no_map = |last: &RwLock<String>| format!("no map yet ({})", last.read().map(|l| l.clone()).unwrap_or_default());

    // The solver thread: takes the newest URDF, solves it, swaps the map in.
    let (jobs, job_rx) = mpsc::channel::<Job>();
    {
        let served = Arc::clone(&served);
        let outgoing = outgoing.clone();
        let status = status.clone();
        let problem = problem.clone();
        let frame_id = frame_id.clone();
        let desc = desc_name.to_string();
        std::thread::Builder::new()
            .name("geoflat-solver".into())
            .spawn(move || solver_thread(job_rx, problem, frame_id, desc, served, outgoing, status))
            .map_err(|e| ShellError::Dds(format!("cannot start the solver thread: {e}")))?;
    }

    match &problem {
        Ok(_) if desc_pub.is_some() => status(format!("using the URDF of --urdf (also published latched on {desc_name})")),
        Ok(_) => status(format!("waiting for {desc_name} (std_msgs/String, transient_local)")),
        Err(e) => status(format!("failed: {e}")),
    }
    if let (Some(p), Some(text)) = (&desc_pub, &urdf_from_file) {
        let _ = p.publish(StringMsg { data: text.clone() });
        let _ = jobs.send(Job::Urdf(text.clone()));
    }

    let last_urdf: Mutex<Option<String>> = Mutex::new(urdf_from_file);
    let mut live_state = LiveState::default();
    // (declared before the executor: its tasks borrow them)
    let params = std::cell::RefCell::new(params);
    let apply = |change: &params::Change| {
        if let Some(p) = &change.problem {
            status(format!("parameters changed: re-solving with {} elements", p.solver.elements));
            let _ = jobs.send(Job::Problem(Box::new(p.clone())));
        }
        let _ = events_pub.publish(params::event(&fq_node, change));
    };
    let executor = smol::LocalExecutor::new();
    // The spinner runs on a thread of its own that outlives the node: dropping the node tells it
    // to stop, which must find it still listening (else ros2-client logs an ERROR on exit).
    let spinner = node.spinner().map_err(|e| dds_err("the spinner", e))?;
    let spinner_thread = std::thread::Builder::new()
        .name("geoflat-dds-spinner".into())
        .spawn(move || {
            if let Err(e) = smol::block_on(spinner.spin()) {
                eprintln!("[geoflat] the DDS spinner stopped: {e:?}");
            }
        })
        .map_err(|e| ShellError::Dds(format!("cannot start the spinner thread: {e}")))?;
    let publishing = async {
        while let Ok(out) = outgoing_rx.recv().await {
            match out {
                Outgoing::Status(text) => publish_fresh(&mut node, &status_topic, &mut status_pub, StringMsg { data: text }, "the status"),
                Outgoing::Map(msg) => publish_fresh(&mut node, &map_topic, &mut map_pub, *msg, "the map"),
            }
        }
    };
    executor.spawn(publishing).detach();
    let descriptions = desc_sub.async_stream().for_each(|r| {
        let jobs = jobs.clone();
        let last = &last_urdf;
        async move {
            match r {
                Ok((msg, _)) => {
                    let mut l = last.lock().unwrap_or_else(|p| p.into_inner());
                    if l.as_deref() != Some(msg.data.as_str()) {
                        *l = Some(msg.data.clone());
                        let _ = jobs.send(Job::Urdf(msg.data));
                    }
                }
                Err(e) => eprintln!("[geoflat] robot_description: cannot read a message: {e:?}"),
            }
        }
    });
    executor.spawn(descriptions).detach();
    let snapshot = || served.read().map(|g| g.clone()).unwrap_or(None);
    executor
        .spawn(serve_limited(&flat_srv, "to_flat_output", limits, |req| match snapshot() {
            Some(s) => s.to_flat_output(&req),
            None => ToFlatOutputResponse { message: no_map(&last_status), ..Default::default() },
        }))
        .detach();
    executor
        .spawn(serve_limited(&lift_srv, "lift_trajectory", limits, |req| match snapshot() {
            Some(s) => s.lift_trajectory(&req),
            None => LiftTrajectoryResponse { message: no_map(&last_status), ..Default::default() },
        }))
        .detach();

    // Parameter services: answers from one store; accepted sets re-solve and go to /parameter_events.
    executor.spawn(serve(&list_srv, "list_parameters", |req| params.borrow().list(&req))).detach();
    executor.spawn(serve(&get_srv, "get_parameters", |req| params.borrow().get_values(&req))).detach();
    executor.spawn(serve(&types_srv, "get_parameter_types", |req| params.borrow().get_types(&req))).detach();
    executor.spawn(serve(&describe_srv, "describe_parameters", |req| params.borrow().describe(&req))).detach();
    executor
        .spawn(serve(&set_srv, "set_parameters", |req| {
            let (resp, changes) = params.borrow_mut().set_each(&req);
            changes.iter().for_each(apply);
            resp
        }))
        .detach();
    executor
        .spawn(serve(&atomic_srv, "set_parameters_atomically", |req| {
            let (resp, change) = params.borrow_mut().set_atomically(&req);
            change.iter().for_each(apply);
            resp
        }))
        .detach();

    // The live flat-output stream: joint states and base poses in, one task (messages handled in
    // order), a tick to decide joint states whose base pose is overdue.
    enum In {
        Joints(JointState),
        Base(i64, Pose),
        Tick,
    }
    let joints = js_sub.async_stream().filter_map(|r| async move { r.ok().map(|(m, _)| In::Joints(m)) }).boxed_local();
    let bases: futures::stream::LocalBoxStream<In> = match (&odom_sub, &pose_sub) {
        (Some(s), _) => s.async_stream().filter_map(|r| async move { r.ok().map(|(m, _)| In::Base(m.header.stamp.nanos(), m.pose.pose)) }).boxed_local(),
        (_, Some(s)) => s.async_stream().filter_map(|r| async move { r.ok().map(|(m, _)| In::Base(m.header.stamp.nanos(), m.pose)) }).boxed_local(),
        _ => futures::stream::pending().boxed_local(),
    };
    let ticks = futures::stream::unfold((), |_| async {
        smol::Timer::after(std::time::Duration::from_millis(100)).await;
        Some((In::Tick, ()))
    })
    .boxed_local();
    let streaming = futures::stream::select(futures::stream::select(joints, bases), ticks).for_each(|m| {
        let snapshot = served.read().map(|g| g.clone()).unwrap_or(None);
        let events = match m {
            In::Joints(js) => live_state.feed(snapshot.as_deref(), &live, Incoming::Joints(joint_sample(&js))),
            In::Base(stamp, pose) => live_state.feed(snapshot.as_deref(), &live, Incoming::Base(base_sample(stamp, &pose))),
            In::Tick => live_state.tick(snapshot.as_deref(), &live),
        };
        for e in events {
            match e {
                LiveEvent::Output(y) => {
                    let (pose, tf) = flat_output_messages(&y, &frame_id, &live.child_frame);
                    let _ = flat_pub.publish(pose);
                    let _ = tf_pub.publish(tf);
                }
                LiveEvent::Status(text) => status(text),
            }
        }
        async {}
    });
    executor.spawn(streaming).detach();

    smol::block_on(executor.run(async {
        while !shutdown.load(Ordering::Relaxed) {
            smol::Timer::after(std::time::Duration::from_millis(50)).await;
        }
    }));
    status("shutting down".into());
    drop(executor);
    // Dropping the node stops the spinner; wait (at most 2 s) for its thread to drop its writers
    // while the context's event loop still runs: a writer dropped after the context is gone makes
    // RustDDS log an ERROR ("Cannot remove Writer GUID … Disconnected"; seen once in CI, a race).
    drop(node);
    let end = std::time::Instant::now() + std::time::Duration::from_secs(2);
    while !spinner_thread.is_finished() && std::time::Instant::now() < end {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    if spinner_thread.is_finished() {
        let _ = spinner_thread.join();
    }
    Ok(())
}

/// What the node says about `ROS_DISTRO`. The node's topics, services and graph entries work
/// with every current ROS 2 (Humble, Jazzy, Kilted, Rolling; tested against Kilted's rclpy); only
/// Humble's ros_discovery_info uses another GID size (24 bytes, 16 since Iron), so Humble's
/// graph tools may not attribute the node's endpoints to its name.
fn check_ros_distro(distro: Option<&str>) {
    match distro.map(str::trim) {
        Some("humble") => eprintln!(
            "[geoflat] note: ROS_DISTRO=humble: topics and services work; Humble's tools may not list this node's endpoints under its name (graph GIDs use the Iron+ size)"
        ),
        Some("galactic" | "foxy") => eprintln!("[geoflat] warning: ROS_DISTRO={}: end-of-life distribution, untested", distro.unwrap_or_default()),
        _ => {}
    }
}

/// Publish `msg` latched through a new writer that replaces the one in `slot` (see `Outgoing`).
fn publish_fresh<M: serde::Serialize>(node: &mut ros2_client::Node, topic: &rustdds::Topic, slot: &mut Option<Publisher<M>>, msg: M, what: &str) {
    match node.create_publisher::<M>(topic, Some(latched())) {
        Ok(p) => {
            let _ = p.publish(msg);
            *slot = Some(p);
        }
        Err(e) => eprintln!("[geoflat] cannot publish {what}: {e:?}"),
    }
}

/// The request reader and reply writer of the service `pkg/srv/<srv>` named `name`, on raw
/// payloads (see [`super::rpc`]: each request is answered in the mapping it came in). Like rmw's,
/// the request topic announces the request type's REP-2011 hash, the reply topic the response's.
fn service_endpoints(
    context: &Context,
    node: &NodeName,
    name: &Name,
    pkg: &str,
    srv: &str,
) -> std::result::Result<ServiceEndpoints, rustdds::dds::result::CreateError> {
    let dp = context.domain_participant();
    let qos: rustdds::QosPolicies = service_qos().into();
    let announced = |dds_type: &str| match type_hash::user_data(dds_type) {
        Some(value) => qos.clone().with_user_data(rustdds::policy::UserData { value }),
        None => qos.clone(),
    };
    let (rq_type, rr_type) = (format!("{pkg}::srv::dds_::{srv}_Request_"), format!("{pkg}::srv::dds_::{srv}_Response_"));
    let rq = dp.create_topic(name.to_dds_name("rq", node, "Request"), rq_type.clone(), &announced(&rq_type), rustdds::TopicKind::NoKey)?;
    let rr = dp.create_topic(name.to_dds_name("rr", node, "Reply"), rr_type.clone(), &announced(&rr_type), rustdds::TopicKind::NoKey)?;
    let requests = dp.create_subscriber(&qos)?.create_simple_datareader_no_key::<Payload, RawAdapter>(&rq, Some(qos.clone()))?;
    let replies = dp.create_publisher(&qos)?.create_datawriter_no_key::<Payload, RawAdapter>(&rr, Some(qos))?;
    Ok(ServiceEndpoints::new(requests, replies))
}

/// How many replies of one service may be waiting at once (for their client's reply reader to be
/// matched, or for room in a full reliable window) while the service goes on answering.
const PENDING_REPLIES: usize = 32;

/// Answer every request of one service with `answer` (computed one at a time, in arrival order),
/// each in the mapping it came in. A reply that waits for its client's reader does not hold up
/// the next requests (up to [`PENDING_REPLIES`] wait at once).
async fn serve<Req, Resp>(ep: &ServiceEndpoints, name: &str, answer: impl Fn(Req) -> Resp)
where
    Req: serde::de::DeserializeOwned,
    Resp: serde::Serialize,
{
    ep.requests
        .as_async_stream()
        .for_each_concurrent(PENDING_REPLIES, |r| async {
            let raw = match r {
                Ok(sample) => RawRequest::from_sample(sample),
                Err(e) => return eprintln!("[geoflat] {name}: unreadable request: {e:?}"),
            };
            match decode_request::<Req>(&raw) {
                Ok((mapping, req)) => {
                    if let Err(e) = ep.reply(&mapping, raw.writer, &answer(req)).await {
                        eprintln!("[geoflat] {name}: {e}");
                    }
                }
                Err(e) => eprintln!("[geoflat] {name}: {e}"),
            }
        })
        .await
}

/// Answer every request of a geoflat service, each in the mapping it came in, so that no request
/// whose header can be read goes unanswered: an undecodable one or one over a limit is refused at
/// once ([`admit`]), an answer over `max_reply_bytes` is replaced by a refusal ([`fit_reply`]), a
/// panic in `answer` becomes a refusal, and a reply that cannot be written (a full reliable window:
/// a slow or vanished client) is retried for about 2 s, then replaced by a refusal. Requests
/// without a readable header and refusals are logged, at most once a second. Answers are computed
/// one at a time; replies waiting to be written do not hold up the next requests (up to
/// [`PENDING_REPLIES`] at once).
async fn serve_limited<Req, Resp>(ep: &ServiceEndpoints, name: &str, limits: Limits, answer: impl Fn(Req) -> Resp)
where
    Req: serde::de::DeserializeOwned + ServiceRequest,
    Resp: ServiceReply,
{
    let every = std::time::Duration::from_secs(1);
    let refused_log = std::cell::RefCell::new(LogLimiter::new(every));
    let unreadable_log = std::cell::RefCell::new(LogLimiter::new(every));
    let log = |limiter: &std::cell::RefCell<LogLimiter>, text: String| {
        if let Some(skipped) = limiter.borrow_mut().allow(std::time::Instant::now()) {
            let more = if skipped > 0 { format!(" ({skipped} more like it not logged)") } else { String::new() };
            eprintln!("[geoflat] {name}: {text}{more}");
        }
    };
    ep.requests
        .as_async_stream()
        .for_each_concurrent(PENDING_REPLIES, |r| async {
            let sample = match r {
                Ok(sample) => sample,
                Err(e) => return log(&unreadable_log, format!("a request without a readable header, not answered: {e:?}")),
            };
            let raw = RawRequest::from_sample(sample);
            let mapping = match request_mapping(&raw) {
                Ok(m) => m,
                Err(e) => return log(&unreadable_log, format!("a request without a readable header, not answered: {e}")),
            };
            let req = match decode_body::<Req>(&raw, &mapping) {
                Ok(r) => Decoded::Request(r),
                Err(RpcError::Decode { reason, .. }) => Decoded::Undecodable(reason),
                Err(e) => Decoded::Undecodable(e.to_string()),
            };
            let resp = match admit::<Req, Resp>(req, &limits) {
                Err(refusal) => {
                    log(&refused_log, format!("refused a request: {}", refusal.message()));
                    refusal
                }
                Ok(req) => match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| answer(req))) {
                    Ok(resp) => fit_reply(resp, &limits),
                    Err(_) => Resp::refusal("internal error while answering this request (logged); the service goes on".into()),
                },
            };
            let mut attempts = 0;
            let failed = loop {
                attempts += 1;
                match ep.reply(&mapping, raw.writer, &resp).await {
                    Ok(()) => break None,
                    Err(RpcError::Write(_)) if attempts < 20 => smol::Timer::after(std::time::Duration::from_millis(100)).await,
                    Err(e) => break Some(e),
                };
            };
            if let Some(e) = failed {
                log(&refused_log, format!("cannot send a reply after {attempts} attempt(s) ({e}); sending a refusal instead"));
                let _ = ep.reply(&mapping, raw.writer, &Resp::refusal(format!("the reply could not be sent: {e}"))).await;
            }
        })
        .await
}

fn solver_thread(
    jobs: mpsc::Receiver<Job>,
    mut problem: std::result::Result<Problem, String>,
    frame_id: String,
    desc: String,
    served: Arc<RwLock<Option<Arc<Served>>>>,
    outgoing: smol::channel::Sender<Outgoing>,
    status: impl Fn(String),
) {
    let mut generation = 0u32;
    let mut current: Option<String> = None;
    while let Ok(job) = jobs.recv() {
        // Only the newest description and the newest problem matter.
        let mut next = Some(job);
        while let Some(job) = next.take().or_else(|| jobs.try_recv().ok()) {
            match job {
                Job::Urdf(u) => current = Some(u),
                Job::Problem(p) => problem = Ok(*p),
            }
        }
        let Some(urdf) = &current else { continue };
        let urdf = urdf.clone();
        let problem = match &problem {
            Ok(p) => p,
            Err(e) => {
                status(format!("failed: received {desc}, but {e}"));
                continue;
            }
        };
        let serving = served.read().ok().and_then(|g| g.as_ref().map(|s| s.map.robot.clone()));
        let keep = |what: String| match &serving {
            Some(r) => format!("failed: {what}; still serving '{r}'"),
            None => format!("failed: {what}"),
        };
        let bundle = match build_bundle(&urdf, problem) {
            Ok(b) => b,
            Err(e) => {
                status(keep(format!("the new robot_description cannot be used: {e}")));
                continue;
            }
        };
        let robot = bundle.model.name.clone();
        status(format!("solving '{robot}' ({} elements)", problem.solver.elements));
        let solver = match Solver::new(&bundle, &problem.solver) {
            Ok(s) => s,
            Err(e) => {
                status(keep(format!("'{robot}': {e}")));
                continue;
            }
        };
        let mut last_report = std::time::Instant::now();
        let section = solver.solve(&mut |p| {
            if last_report.elapsed().as_millis() >= 500 {
                last_report = std::time::Instant::now();
                if let Progress::Candidate { reference, winding, .. } = &p {
                    status(format!("solving '{robot}': candidate {reference} (winding {winding}) done"));
                }
            }
        });
        let section = match section {
            Ok(s) => s,
            Err(e) => {
                status(keep(format!("solving '{robot}' failed: {e}")));
                continue;
            }
        };
        generation += 1;
        let map = FlatOutputMap::new(&bundle, problem, &urdf, section);
        let s = Arc::new(Served::new(generation, map, &frame_id));
        let msg = s.map_msg();
        if let Ok(mut g) = served.write() {
            *g = Some(Arc::clone(&s));
        }
        let _ = outgoing.send_blocking(Outgoing::Map(Box::new(msg.clone())));
        let v = &s.map.section.verdict;
        status(match msg.verdict.as_str() {
            "none" => format!("serving '{robot}' (generation {generation}): no geometric flat output ({}); services refuse", v.reason),
            verdict => format!(
                "serving '{robot}' (generation {generation}): {verdict}, C/∫√G = {:.1e}, solved in {:.0} ms",
                v.constraint_residual, s.map.section.timings_ms.total
            ),
        });
    }
}
