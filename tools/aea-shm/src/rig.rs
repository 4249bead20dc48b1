//! The rig instance: one iceoryx2 node per process, the names of the
//! services, start-up hygiene (stale resources of crashed processes,
//! `/dev/shm` size) and dead-peer detection.

use core::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::channel::{Publisher, Subscriber};
use crate::error::OpenError;
use crate::payload::{AnalogSample, TelemetryRecord};

/// The iceoryx2 service variant: inter-process, with thread-safe ports (a mutex per port,
/// uncontended in normal use) so that ports can move to the thread that uses them.
pub(crate) type Svc = ipc_threadsafe::Service;

/// Prefix of every service and node name of this crate.
pub const NAME_PREFIX: &str = "aea-hil";

/// The rig instance used when `--shm` is not given.
pub const DEFAULT_INSTANCE: &str = "aea";

/// Longest instance or role name accepted.
pub const MAX_NAME_LEN: usize = 48;

/// Tunables of a [`Rig`]. The defaults are what `aea run` uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RigOptions {
    /// How long a blocking wait may see no traffic before it checks for dead peers
    /// (iceoryx2 node monitoring). A peer killed while we wait on it is reported within about
    /// this interval plus the time the kernel takes to end the process (a few ms; measured
    /// 25-45 ms in all with the default). The check (one scan of the node list, about
    /// 0.2 ms) costs nothing while traffic flows. Default 20 ms.
    pub liveness_interval: Duration,
    /// How long a follower waits for the first tick before it repeats its join message
    /// (the leader may start after the follower). Default 20 ms.
    pub join_retry: Duration,
    /// How long the telemetry publisher retries delivering to a subscriber whose buffer is
    /// full before [`PublishError::Undeliverable`](crate::PublishError::Undeliverable).
    /// Default 1 s.
    pub backpressure_limit: Duration,
    /// Free space `/dev/shm` must have, or [`Rig::open`] fails with
    /// [`OpenError::DevShmTooSmall`]. Default 16 MiB (the rig uses about 1 MiB).
    pub min_dev_shm_bytes: u64,
    /// Below this size of `/dev/shm`, [`Rig::open`] prints a warning on stderr.
    /// Default 64 MiB (Docker's default, which is where the trouble usually starts).
    pub warn_dev_shm_bytes: u64,
    /// How long a blocking receive polls before it sleeps on the event. Zero (the default):
    /// sleep at once. A few tens of microseconds let a lock-step pair that answers quickly
    /// skip the wake-up (about 5-60 us on this machine), at the price of a busy core while
    /// it polls: only worth it with a core to spare.
    pub spin_before_block: Duration,
}

impl Default for RigOptions {
    fn default() -> Self {
        Self {
            liveness_interval: Duration::from_millis(20),
            join_retry: Duration::from_millis(20),
            backpressure_limit: Duration::from_secs(1),
            min_dev_shm_bytes: 16 << 20,
            warn_dev_shm_bytes: 64 << 20,
            spin_before_block: Duration::ZERO,
        }
    }
}

/// The size of `/dev/shm`, as [`dev_shm_space`] reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DevShmSpace {
    /// Size of the file system, bytes.
    pub total_bytes: u64,
    /// Free bytes for an unprivileged process.
    pub available_bytes: u64,
}

/// Reads the size and free space of `/dev/shm` (where iceoryx2 keeps its shared memory
/// on Linux). `None` if it cannot be read (no `/dev/shm`).
pub fn dev_shm_space() -> Option<DevShmSpace> {
    let path = c"/dev/shm";
    let mut st = core::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: `path` is a NUL-terminated C string that lives for the call, and `st` points
    // to writable memory of the size of `libc::statvfs`, which statvfs fills on success.
    let rc = unsafe { libc::statvfs(path.as_ptr(), st.as_mut_ptr()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so it initialised the whole struct.
    let st = unsafe { st.assume_init() };
    // The field types (c_ulong, fsblkcnt_t) differ between platforms.
    #[allow(clippy::unnecessary_cast)]
    let (frsize, blocks, bavail) = (st.f_frsize as u64, st.f_blocks as u64, st.f_bavail as u64);
    Some(DevShmSpace {
        total_bytes: blocks * frsize,
        available_bytes: bavail * frsize,
    })
}

/// A dead process found and cleaned up by [`remove_stale_resources`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeadNode {
    /// The node name (`aea-hil/<instance>/<role>` for nodes of this crate).
    pub name: String,
    /// The process id it had.
    pub pid: Option<i32>,
    /// True if this call removed its resources (false: another process was already at it).
    pub removed: bool,
}

impl DeadNode {
    /// `name (pid N)`, for error messages.
    pub fn describe(self) -> String {
        match self.pid {
            Some(pid) => format!("{} (pid {pid})", self.name),
            None => self.name,
        }
    }
}

/// Finds every iceoryx2 node on this machine whose process died without cleaning up (SIGKILL,
/// crash), removes its stale resources (its ports leave every service; services nobody
/// holds any more disappear from `/dev/shm` and `/tmp/iceoryx2`), and returns those whose name
/// starts with `name_prefix` (all of them for `""`). Dead listeners' peers are woken with the
/// dead-notifier event.
pub fn remove_stale_resources(name_prefix: &str) -> Result<Vec<DeadNode>, OpenError> {
    let dead = find_dead_nodes("")?;
    Ok(dead
        .into_iter()
        .filter_map(|(mut node, view)| {
            node.removed = view.try_remove_stale_resources().is_ok();
            node.name.starts_with(name_prefix).then_some(node)
        })
        .collect())
}

/// A dead node found but not yet cleaned up.
pub(crate) type DeadView = iceoryx2::node::DeadNodeView<Svc>;

/// Lists the dead nodes whose name starts with `name_prefix` without touching them (one
/// directory scan, about 0.2 ms; the cleanup of one dead node takes 20-40 ms here).
pub(crate) fn find_dead_nodes(name_prefix: &str) -> Result<Vec<(DeadNode, DeadView)>, OpenError> {
    let mut found = Vec::new();
    Node::<Svc>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            let (name, pid) = match view.details() {
                Some(d) => (d.name().as_str().to_owned(), Some(d.process_id().value())),
                None => (String::new(), None),
            };
            if name.starts_with(name_prefix) {
                let node = DeadNode {
                    name,
                    pid,
                    removed: false,
                };
                found.push((node, view));
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| OpenError::Cleanup {
        reason: format!("{e:?}"),
    })?;
    Ok(found)
}

fn check_name(what: &'static str, name: &str) -> Result<(), OpenError> {
    let bad = |reason| OpenError::InvalidName {
        what,
        name: name.to_owned(),
        reason,
    };
    if name.is_empty() {
        return Err(bad("empty"));
    }
    if name.len() > MAX_NAME_LEN {
        return Err(bad("longer than 48 characters"));
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(bad("only A-Z, a-z, 0-9, '_' and '-' are allowed"));
    }
    Ok(())
}

/// The services of one rig instance as seen from one process (its iceoryx2 node).
///
/// Every service name is `aea-hil/<instance>/<channel>` and every node name
/// `aea-hil/<instance>/<role>`, so rigs with different instance names run side by side on
/// one machine. The rig and its ports are `Send`.
#[derive(Debug)]
pub struct Rig {
    instance: String,
    role: String,
    options: RigOptions,
    node: Node<Svc>,
    stale_removed: Vec<DeadNode>,
    dev_shm: Option<DevShmSpace>,
}

impl Rig {
    /// Opens rig `instance` (the `--shm NAME`, default [`DEFAULT_INSTANCE`]) as `role`
    /// (`plant`, `ems`, `recorder`, ...) with the default [`RigOptions`].
    ///
    /// Before anything else it checks `/dev/shm` and removes the stale resources of
    /// processes that died (see [`remove_stale_resources`]; [`Rig::stale_removed`] lists
    /// those of this instance), so a run after a crash starts cleanly.
    pub fn open(instance: &str, role: &str) -> Result<Self, OpenError> {
        Self::open_with(instance, role, RigOptions::default())
    }

    /// [`Rig::open`] with explicit options.
    ///
    /// The first call sets iceoryx2's process-wide log level to `error`, unless the
    /// environment variable `IOX2_LOG_LEVEL` says otherwise.
    pub fn open_with(instance: &str, role: &str, options: RigOptions) -> Result<Self, OpenError> {
        check_name("instance", instance)?;
        check_name("role", role)?;
        static LOG_LEVEL: std::sync::Once = std::sync::Once::new();
        // iceoryx2 warns on stderr about things that are normal here (no config file, the
        // stale resources we remove on purpose); `IOX2_LOG_LEVEL=warn` brings them back.
        LOG_LEVEL.call_once(|| set_log_level_from_env_or(LogLevel::Error));
        let dev_shm = dev_shm_space();
        if let Some(space) = dev_shm {
            if space.available_bytes < options.min_dev_shm_bytes {
                return Err(OpenError::DevShmTooSmall {
                    available_bytes: space.available_bytes,
                    required_bytes: options.min_dev_shm_bytes,
                });
            }
            if space.total_bytes < options.warn_dev_shm_bytes {
                eprintln!(
                    "aea-shm: warning: /dev/shm is only {} MiB ({} MiB free); iceoryx2 processes \
                     die of SIGBUS when it fills up. Enlarge it (docker: --shm-size=256m).",
                    space.total_bytes >> 20,
                    space.available_bytes >> 20
                );
            }
        } else {
            eprintln!(
                "aea-shm: warning: cannot read the size of /dev/shm; iceoryx2 needs it for its shared memory"
            );
        }

        let prefix = format!("{NAME_PREFIX}/{instance}/");
        let stale_removed = remove_stale_resources(&prefix)?;

        let node_name = format!("{prefix}{role}");
        let name = NodeName::new(&node_name).map_err(|e| OpenError::Node {
            name: node_name.clone(),
            reason: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            // The processes of the rig handle their own signals (Ctrl-C of `aea run`).
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| OpenError::Node {
                name: node_name.clone(),
                reason: format!("{e:?}"),
            })?;
        Ok(Self {
            instance: instance.to_owned(),
            role: role.to_owned(),
            options,
            node,
            stale_removed,
            dev_shm,
        })
    }

    /// The instance name.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// The role of this process.
    pub fn role(&self) -> &str {
        &self.role
    }

    /// The node name of this process, `aea-hil/<instance>/<role>`.
    pub fn node_name(&self) -> String {
        format!("{NAME_PREFIX}/{}/{}", self.instance, self.role)
    }

    /// The options in force.
    pub fn options(&self) -> &RigOptions {
        &self.options
    }

    /// Dead processes of this instance whose stale resources [`Rig::open`] removed.
    pub fn stale_removed(&self) -> &[DeadNode] {
        &self.stale_removed
    }

    /// The size of `/dev/shm` when the rig was opened.
    pub fn dev_shm(&self) -> Option<DevShmSpace> {
        self.dev_shm
    }

    /// Removes the stale resources of dead processes now and returns the dead nodes of this
    /// instance (the blocking waits do this by themselves when traffic stops).
    pub fn check_dead_peers(&self) -> Result<Vec<DeadNode>, OpenError> {
        remove_stale_resources(&self.peer_prefix())
    }

    /// The iceoryx2 service name of a channel, `aea-hil/<instance>/<channel>`.
    pub fn service_name(&self, channel: &str) -> String {
        format!("{NAME_PREFIX}/{}/{channel}", self.instance)
    }

    /// A publisher of any payload of this crate.
    pub fn publisher<T: crate::Payload>(&self) -> Result<Publisher<T>, OpenError> {
        Publisher::new(self)
    }

    /// A subscriber of any payload of this crate.
    pub fn subscriber<T: crate::Payload>(&self) -> Result<Subscriber<T>, OpenError> {
        Subscriber::new(self)
    }

    /// Publisher of the fast analog channel (plant side).
    pub fn analog_publisher(&self) -> Result<Publisher<AnalogSample>, OpenError> {
        self.publisher()
    }

    /// Subscriber of the fast analog channel (EMS board, recorder).
    pub fn analog_subscriber(&self) -> Result<Subscriber<AnalogSample>, OpenError> {
        self.subscriber()
    }

    /// Publisher of the telemetry records (plant side).
    pub fn telemetry_publisher(&self) -> Result<Publisher<TelemetryRecord>, OpenError> {
        self.publisher()
    }

    /// Subscriber of the telemetry records (recorder).
    pub fn telemetry_subscriber(&self) -> Result<Subscriber<TelemetryRecord>, OpenError> {
        self.subscriber()
    }

    pub(crate) fn node(&self) -> &Node<Svc> {
        &self.node
    }

    pub(crate) fn peer_prefix(&self) -> String {
        format!("{NAME_PREFIX}/{}/", self.instance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked() {
        assert!(check_name("instance", "aea").is_ok());
        assert!(check_name("instance", "rig-2_b").is_ok());
        assert!(check_name("instance", "").is_err());
        assert!(check_name("instance", "a/b").is_err());
        assert!(check_name("instance", "a b").is_err());
        assert!(check_name("instance", &"x".repeat(MAX_NAME_LEN + 1)).is_err());
        assert!(matches!(
            Rig::open("bad name", "plant"),
            Err(OpenError::InvalidName {
                what: "instance",
                ..
            })
        ));
    }

    #[test]
    fn dev_shm_is_readable_here() {
        let space = dev_shm_space().expect("/dev/shm");
        assert!(space.total_bytes >= space.available_bytes);
    }

    #[test]
    fn dev_shm_too_small_is_an_error() {
        let options = RigOptions {
            min_dev_shm_bytes: u64::MAX,
            ..RigOptions::default()
        };
        assert!(matches!(
            Rig::open_with("unit-devshm", "plant", options),
            Err(OpenError::DevShmTooSmall { .. })
        ));
    }
}
