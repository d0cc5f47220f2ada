//! `baryon interfaces ...`: the ROS 2 message types baryon publishes.

use clap::Subcommand;

#[derive(Subcommand)]
pub enum InterfacesCommand {
    /// `TYPE RIHS01_…` for every message and service type.
    Hashes,
    /// `TYPE HEX` of a sample CDR encoding of every published type.
    Samples,
    /// The rosbag2 `ros2msg` schema text of one type, e.g. sensor_msgs/msg/PointCloud2.
    Schema {
        /// Full type name.
        name: String,
    },
}

pub fn interfaces(c: InterfacesCommand) -> anyhow::Result<()> {
    use baryon::interfaces;
    match c {
        InterfacesCommand::Hashes => {
            for d in interfaces::DEFINITIONS.iter().chain(interfaces::SERVICES) {
                println!(
                    "{} {}",
                    d.name,
                    interfaces::type_hash(d.name).map_err(anyhow::Error::msg)?
                );
            }
        }
        InterfacesCommand::Samples => {
            for (ty, bytes) in interfaces::messages::samples() {
                let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
                println!("{ty} {hex}");
            }
        }
        InterfacesCommand::Schema { name } => {
            print!(
                "{}",
                interfaces::mcap_schema(&name).map_err(anyhow::Error::msg)?
            );
        }
    }
    Ok(())
}
