//! Observers that carry a run outward, each behind its cargo feature.

#[cfg(all(feature = "ros2", feature = "mcap", feature = "rerun"))]
pub mod bench_live;
#[cfg(feature = "ros2")]
pub mod dds_node;
#[cfg(feature = "ros2")]
pub mod live;
#[cfg(feature = "mcap")]
pub mod mcap_rec;
#[cfg(feature = "ros2")]
pub mod priority;
pub mod queue;
#[cfg(feature = "rerun")]
pub mod rerun_log;
#[cfg(feature = "ros2")]
pub mod zenoh_node;
