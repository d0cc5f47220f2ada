//! `baryon replay`: republish a recorded run.mcap over Zenoh with its recorded timing.

#[cfg(all(feature = "ros2", feature = "mcap"))]
use anyhow::Context;
use std::path::PathBuf;
#[cfg(all(feature = "ros2", feature = "mcap"))]
use std::time::Instant;

pub fn replay(
    path: PathBuf,
    rate: f64,
    looping: bool,
    listen: String,
    delay: f64,
) -> anyhow::Result<()> {
    #[cfg(all(feature = "ros2", feature = "mcap"))]
    {
        anyhow::ensure!(
            rate.is_finite() && rate > 0.0,
            "--rate {rate}: expected a number > 0"
        );
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let cfg = baryon::config::LiveConfig {
            zenoh_listen: vec![listen.clone()],
            ..Default::default()
        };
        let mut publisher = baryon::adapters::zenoh_node::RawPublisher::open(&cfg)?;
        eprintln!(
            "replay: {} on {listen} at {rate}x{}",
            path.display(),
            if looping { ", looping" } else { "" }
        );
        std::thread::sleep(std::time::Duration::from_secs_f64(delay.max(0.0)));
        loop {
            let start = Instant::now();
            let mut t0 = None;
            let mut count = 0u64;
            for m in mcap::MessageStream::new(&bytes)
                .with_context(|| format!("reading {}", path.display()))?
            {
                let m = m.with_context(|| format!("reading {}", path.display()))?;
                let first = *t0.get_or_insert(m.log_time);
                let due = (m.log_time.saturating_sub(first)) as f64 * 1e-9 / rate;
                let wait = due - start.elapsed().as_secs_f64();
                if wait > 0.0 {
                    std::thread::sleep(std::time::Duration::from_secs_f64(wait));
                }
                let ty = m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .with_context(|| format!("channel {} has no schema", m.channel.topic))?;
                publisher.publish(&m.channel.topic, &ty, m.data.into_owned())?;
                count += 1;
            }
            eprintln!(
                "replay: {count} messages in {:.2} s",
                start.elapsed().as_secs_f64()
            );
            if !looping {
                break;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        Ok(())
    }
    #[cfg(not(all(feature = "ros2", feature = "mcap")))]
    {
        let _ = (path, rate, looping, listen, delay);
        anyhow::bail!("replay needs the ros2 and mcap features")
    }
}
