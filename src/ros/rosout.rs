//! `/rosout`: the node's log as `rcl_interfaces/msg/Log`, as rclcpp nodes
//! publish theirs (reliable, transient local, keep last 1000: ros2-client's
//! rosout profile), so `ros2 topic echo /rosout`, rqt_console and Foxglove's
//! Log panel show what the twin says.
//!
//! The process's logger ([`Tee`]) writes every record to stderr as before
//! and, for the twin's own records (targets `twin...`) that pass the same
//! filter, also to the `/rosout` publisher of the node attached last
//! ([`attach`]). A record logged while one is being published (RustDDS
//! logging from inside the publish) goes to stderr only.

use ros2_client::log::LogLevel;
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use ros2_client::Node;
use std::cell::Cell;
use std::sync::RwLock;

/// The node whose `/rosout` the log goes to, with its logger name
/// (`tag.touchdown_twin` for `/tag/touchdown_twin`, as rcl names it).
static SINK: RwLock<Option<(NodeLoggingHandle, String)>> = RwLock::new(None);

thread_local! {
    static PUBLISHING: Cell<bool> = const { Cell::new(false) };
}

/// From now on the twin's log records also go to `node`'s `/rosout` (a node
/// created with rosout enabled), named `logger`.
pub fn attach(node: &Node, logger: String) {
    if let Ok(mut s) = SINK.write() {
        *s = Some((node.logging_handle(), logger));
    }
}

/// The process's logger: `inner` (stderr) and, for the twin's records, the
/// attached node's `/rosout`.
pub struct Tee {
    pub inner: env_logger::Logger,
}

/// Marks this thread as publishing a record until dropped (also on a panic).
struct Publishing;

impl Drop for Publishing {
    fn drop(&mut self) {
        PUBLISHING.with(|p| p.set(false));
    }
}

impl log::Log for Tee {
    fn enabled(&self, m: &log::Metadata<'_>) -> bool {
        self.inner.enabled(m)
    }

    fn log(&self, r: &log::Record<'_>) {
        self.inner.log(r);
        // the same filter as stderr's, message patterns included
        if !self.inner.matches(r) || !r.target().starts_with("twin") {
            return;
        }
        if PUBLISHING.with(|p| p.replace(true)) {
            return;
        }
        let _publishing = Publishing;
        if let Ok(s) = SINK.try_read() {
            if let Some((h, name)) = s.as_ref() {
                h.rosout_raw(
                    ros2_client::builtin_interfaces::Time::now(),
                    level(r.level()),
                    name,
                    &r.args().to_string(),
                    r.file().unwrap_or(""),
                    r.module_path().unwrap_or(""),
                    r.line().unwrap_or(0),
                );
            }
        }
    }

    fn flush(&self) {
        self.inner.flush()
    }
}

/// ROS 2's severity for a `log` level (trace and debug are both DEBUG).
pub fn level(l: log::Level) -> LogLevel {
    match l {
        log::Level::Error => LogLevel::Error,
        log::Level::Warn => LogLevel::Warn,
        log::Level::Info => LogLevel::Info,
        log::Level::Debug | log::Level::Trace => LogLevel::Debug,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_map_onto_ros_severities() {
        assert_eq!(level(log::Level::Error) as u8, 40);
        assert_eq!(level(log::Level::Warn) as u8, 30);
        assert_eq!(level(log::Level::Info) as u8, 20);
        assert_eq!(level(log::Level::Trace) as u8, 10);
    }
}
