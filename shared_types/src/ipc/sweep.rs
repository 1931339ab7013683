//! What finished runs leave in shared memory, and its removal.
//!
//! Every run is its own iceoryx2 domain (a file prefix). A process that is SIGKILLed leaves
//! its node and port files behind until someone of its domain cleans up, and iceoryx2 keeps
//! a node counter per domain for good: on a machine that ran the fault tests a few times,
//! 541 dead nodes and 2148 counters had piled up under `/dev/shm`. They cost every later run:
//! iceoryx2 walks the whole node directory whenever a node is created or dropped (a role's
//! shutdown took 20 ms instead of 3). So a run removes its own domain when it ends
//! ([`retire`]), and a launcher sweeps the domains of runs that ended without doing so
//! ([`sweep_finished_runs`]). Only what is dead goes: a node counts as alive while its
//! process holds its liveness lock, and a domain with a live node is left whole.

use iceoryx2::prelude::*;

use super::{ICEORYX2_ROOT, Ipc, IpcError, Sleepers, config_of_prefix, remove_dead_nodes};

/// Every file prefix of this stack starts so.
const STACK_PREFIX: &str = "auv_";
/// The end of iceoryx2's per-domain node counter segment (its name, version and suffix).
const NODE_COUNTER_END: &str = "_node.0_10_0.global_mgmt";

/// Remove the dead nodes of the domain `prefix` and, once no node of it is left, the rest of
/// it: its node counter and wake words. Returns whether the domain is gone.
pub fn retire(prefix: &str) -> Result<bool, IpcError> {
    let config = config_of_prefix(prefix)?;
    remove_dead_nodes(&config)?;
    let mut nodes = 0usize;
    Node::<Ipc>::list(&config, |_| {
        nodes += 1;
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Node {
        node: "<list>".into(),
        reason: format!("{e:?}"),
    })?;
    if nodes > 0 {
        return Ok(false);
    }
    remove_node_counter(&config);
    Sleepers::sweep_prefix(prefix);
    Ok(true)
}

/// Remove the node counter of the domain `prefix`, by iceoryx2's own call for it (`testing::
/// remove_global_mgmt_segment`). Its condition, that no process uses the domain, matters
/// less than it says: the counter only makes node ids unique together with the process id
/// and the creation time, so a process creating a node in the same instant keeps a unique
/// id from a fresh count.
fn remove_node_counter(config: &iceoryx2::config::Config) {
    // SAFETY: see above; a failed removal (already gone) changes nothing.
    let _ = unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Ipc>(config) };
}

/// Retire every domain of this stack whose nodes are all dead, remove the node counters of
/// domains without nodes and every wake word nobody holds; the live domains stay. Returns
/// how many domains were removed.
pub fn sweep_finished_runs() -> usize {
    let prefixes_in = |dir: &str, of_name: fn(&str) -> Option<&str>| {
        let mut found = std::collections::BTreeSet::new();
        if let Ok(entries) = std::fs::read_dir(dir) {
            for entry in entries.flatten() {
                if let Some(prefix) = entry.file_name().to_str().and_then(of_name) {
                    found.insert(prefix.to_string());
                }
            }
        }
        found
    };
    let with_nodes = prefixes_in(&format!("{ICEORYX2_ROOT}nodes"), node_monitor_prefix);
    let counters = prefixes_in("/dev/shm", node_counter_prefix);
    // One walk of the node directory per domain with nodes; none for the others.
    let mut removed = with_nodes
        .iter()
        .filter(|p| retire(p).unwrap_or(false))
        .count();
    for prefix in counters.difference(&with_nodes) {
        if let Ok(config) = config_of_prefix(prefix) {
            remove_node_counter(&config);
            removed += 1;
        }
    }
    Sleepers::sweep_where(|file| file.starts_with(STACK_PREFIX) && file.contains("_wake."));
    removed
}

/// `auv_<run>_` of `auv_<run>_<node id>.node_monitor`.
fn node_monitor_prefix(file: &str) -> Option<&str> {
    let stem = file.strip_suffix(".node_monitor")?;
    let (prefix, id) = stem.rsplit_once('_')?;
    let ok = prefix.starts_with(STACK_PREFIX) && id.bytes().all(|b| b.is_ascii_digit());
    ok.then(|| &file[..prefix.len() + 1])
}

/// `auv_<run>_` of `auv_<run>_<40 hex digits>_node.0_10_0.global_mgmt`.
fn node_counter_prefix(file: &str) -> Option<&str> {
    let stem = file.strip_suffix(NODE_COUNTER_END)?;
    let (prefix, hash) = stem.rsplit_once('_')?;
    let ok = prefix.starts_with(STACK_PREFIX) && hash.bytes().all(|b| b.is_ascii_hexdigit());
    ok.then(|| &file[..prefix.len() + 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains_are_found_by_the_names_iceoryx2_gives_their_files() {
        assert_eq!(
            node_monitor_prefix("auv_s1-05cb3f11_158456415140985296011699173851.node_monitor"),
            Some("auv_s1-05cb3f11_")
        );
        assert_eq!(
            node_monitor_prefix("auv_t-sock-5691-17-37662abb.front_1267650710744.node_monitor"),
            Some("auv_t-sock-5691-17-37662abb.front_")
        );
        assert_eq!(
            node_counter_prefix(
                "auv_s1-001c0072_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt"
            ),
            Some("auv_s1-001c0072_")
        );
        // Another program's domain, another file of ours, a name that only looks alike.
        assert_eq!(node_monitor_prefix("iox2_12345.node_monitor"), None);
        assert_eq!(
            node_monitor_prefix("auv_s1-05cb3f11_1584.node_monitor_context"),
            None
        );
        assert_eq!(
            node_counter_prefix("auv_s1-1_xyz_node.0_10_0.global_mgmt"),
            None
        );
    }
}
