//! Which clients are still there, found off the tick thread.
//!
//! Listing iceoryx2's nodes reads a directory and a file per node: about 2 ms on the dev machine
//! with ten nodes. On the thread that answers wheel states that was a 2 ms hole twice a second,
//! the real-time runs' p99.9 (BENCHMARKS.md). A watcher thread lists the nodes every
//! `dead_client_check_s` (cleaning up after the dead ones) and hands the tick thread the newest
//! listing; the tick thread only compares ids.

use iceoryx2::node::{Node, NodeState, NodeView};
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One listing of the nodes.
#[derive(Debug, Clone)]
pub struct Listing {
    /// When the listing began: a node made after it may be missing from `alive`.
    pub started: Instant,
    /// The nodes alive (and those whose state could not be read, taken as alive).
    pub alive: Vec<u128>,
    /// The nodes found dead (their resources cleaned up).
    pub dead: Vec<u128>,
}

impl Listing {
    /// Whether a client that registered at `registered_at` with node `owner` has left: it
    /// registered before the listing began (so its node was made before it too) and is not
    /// alive in it. False for any client of an incomplete listing (one without `own_node`).
    pub fn departed(&self, own_node: u128, owner: u128, registered_at: Instant) -> bool {
        self.alive.contains(&own_node) && registered_at < self.started && !self.alive.contains(&owner)
    }
}

/// The node lister on its own thread; it stops when this is dropped (within one period).
#[derive(Debug)]
pub struct NodeWatch {
    listings: Receiver<Listing>,
    stop: Arc<AtomicBool>,
}

impl NodeWatch {
    /// Lists the nodes every `every` on a thread named `vti-nodes`.
    pub fn start<S: Service>(every: Duration) -> std::io::Result<NodeWatch> {
        let (tx, listings) = sync_channel(1);
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = stop.clone();
        std::thread::Builder::new().name("vti-nodes".into()).spawn(move || {
            while !stopped.load(Ordering::Relaxed) {
                // A failed listing is tried again next period; a full channel (the tick thread
                // has not taken the last listing yet) drops this one.
                if let Some(listing) = list::<S>() {
                    if let Err(TrySendError::Disconnected(_)) = tx.try_send(listing) {
                        return;
                    }
                }
                std::thread::sleep(every);
            }
        })?;
        Ok(NodeWatch { listings, stop })
    }

    /// The newest listing since the last call, if any.
    pub fn latest(&self) -> Option<Listing> {
        self.listings.try_iter().last()
    }
}

impl Drop for NodeWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Lists the nodes now (`None`: the listing failed).
pub fn list<S: Service>() -> Option<Listing> {
    let started = Instant::now();
    let (mut alive, mut dead) = (Vec::new(), Vec::new());
    let listed = Node::<S>::list(Config::global_config(), |state| {
        match state {
            NodeState::Alive(view) => alive.push(view.id().value()),
            NodeState::Dead(view) => {
                dead.push(view.id().value());
                if let Err(e) = view.try_remove_stale_resources() {
                    tracing::warn!("cleaning up a dead node: {e:?}");
                }
            }
            NodeState::Inaccessible(id) | NodeState::Undefined(id) => alive.push(id.value()),
        }
        CallbackProgression::Continue
    });
    listed.ok().map(|_| Listing { started, alive, dead })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_client_registered_before_a_complete_listing_and_absent_from_it_departed() {
        let t0 = Instant::now();
        let later = t0 + Duration::from_millis(5);
        let l = Listing { started: later, alive: vec![1, 2], dead: vec![3] };
        assert!(!l.departed(1, 2, t0), "alive");
        assert!(l.departed(1, 3, t0), "dead");
        assert!(l.departed(1, 4, t0), "gone without a trace");
        assert!(!l.departed(1, 4, later + Duration::from_millis(1)), "registered after the listing began");
        assert!(!l.departed(9, 4, t0), "a listing without the daemon's own node is incomplete");
    }

    fn watcher_threads() -> usize {
        std::fs::read_dir("/proc/self/task")
            .map(|d| {
                d.flatten()
                    .filter(|t| std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.trim() == "vti-nodes"))
                    .count()
            })
            .unwrap_or(0)
    }

    #[test]
    fn the_watcher_lists_this_process_node_and_its_thread_ends_when_dropped() {
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let me = node.id().value();
        let watch = NodeWatch::start::<ipc::Service>(Duration::from_millis(10)).unwrap();
        // Watchdog waits, not timings: a listing holding this node comes, and the thread goes.
        let start = Instant::now();
        let listing = loop {
            match watch.latest() {
                Some(l) if l.alive.contains(&me) => break l,
                _ if start.elapsed() > Duration::from_secs(30) => panic!("no listing with this process's node in 30 s"),
                _ => std::thread::sleep(Duration::from_millis(5)),
            }
        };
        assert!(!listing.departed(me, me, start), "this node is alive");
        assert_eq!(watcher_threads(), 1);
        drop(watch);
        let start = Instant::now();
        while watcher_threads() > 0 {
            assert!(start.elapsed() < Duration::from_secs(30), "the watcher thread outlived its NodeWatch");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}
