//! ROS 2 interface definitions of the messages baryon publishes and records:
//! their `.msg` text, the REP-2016 type description and its `RIHS01` hash (what
//! rmw_zenoh puts in every key expression; ros2-client does not expose it), the
//! rosbag2 MCAP schema text, and the messages as serde types, encoded to CDR by
//! `cdr-encoding` ([`messages`]).
//!
//! The standard definitions are the field lines of the ROS 2 Jazzy packages
//! (`builtin_interfaces`, `std_msgs`, `sensor_msgs`, `rosgraph_msgs`), comments
//! dropped; the custom one is `msgs/msg/GalaxyStats.msg`.

pub mod messages;

use sha2::{Digest, Sha256};

/// One message definition: full ROS 2 name (`pkg/msg/Name`) and `.msg` text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MsgDef {
    /// Full name, e.g. `sensor_msgs/msg/PointCloud2`.
    pub name: &'static str,
    /// The `.msg` text.
    pub text: &'static str,
}

/// Every definition baryon knows.
pub const DEFINITIONS: &[MsgDef] = &[
    MsgDef {
        name: "builtin_interfaces/msg/Time",
        text: "int32 sec\nuint32 nanosec\n",
    },
    MsgDef {
        name: "std_msgs/msg/Header",
        text: "builtin_interfaces/Time stamp\nstring frame_id\n",
    },
    MsgDef {
        name: "std_msgs/msg/Float64",
        text: "float64 data\n",
    },
    MsgDef {
        name: "std_msgs/msg/String",
        text: "string data\n",
    },
    MsgDef {
        name: "sensor_msgs/msg/PointField",
        text: "uint8 INT8    = 1\nuint8 UINT8   = 2\nuint8 INT16   = 3\nuint8 UINT16  = 4\nuint8 INT32   = 5\nuint8 UINT32  = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8  datatype\nuint32 count\n",
    },
    MsgDef {
        name: "sensor_msgs/msg/PointCloud2",
        text: "std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\nbool    is_bigendian\nuint32  point_step\nuint32  row_step\nuint8[] data\nbool is_dense\n",
    },
    MsgDef {
        name: "rosgraph_msgs/msg/Clock",
        text: "builtin_interfaces/Time clock\n",
    },
    MsgDef {
        name: "rcl_interfaces/msg/ParameterValue",
        text: "uint8 type\nbool bool_value\nint64 integer_value\nfloat64 double_value\nstring string_value\nbyte[] byte_array_value\nbool[] bool_array_value\nint64[] integer_array_value\nfloat64[] double_array_value\nstring[] string_array_value\n",
    },
    MsgDef {
        name: "rcl_interfaces/msg/Parameter",
        text: "string name\nParameterValue value\n",
    },
    MsgDef {
        name: "rcl_interfaces/msg/ParameterEvent",
        text: "builtin_interfaces/Time stamp\nstring node\nParameter[] new_parameters\nParameter[] changed_parameters\nParameter[] deleted_parameters\n",
    },
    MsgDef {
        name: "baryon_msgs/msg/GalaxyStats",
        text: include_str!("../../msgs/msg/GalaxyStats.msg"),
    },
    MsgDef {
        name: "baryon_msgs/msg/BranchComparison",
        text: include_str!("../../msgs/msg/BranchComparison.msg"),
    },
    // In every service's event message (REP-2016); rosidl types the .msg's
    // `char[16] client_gid` as uint8[16].
    MsgDef {
        name: "service_msgs/msg/ServiceEventInfo",
        text: "uint8 event_type\nbuiltin_interfaces/Time stamp\nuint8[16] client_gid\nint64 sequence_number\n",
    },
];

/// Every service definition baryon knows (`.srv` text: request `---` response).
pub const SERVICES: &[MsgDef] = &[
    MsgDef {
        name: "baryon_msgs/srv/Branch",
        text: include_str!("../../msgs/srv/Branch.srv"),
    },
    // The service of ROS 2's tutorials, whose Jazzy hash checks the service hashing.
    MsgDef {
        name: "example_interfaces/srv/AddTwoInts",
        text: "int64 a\nint64 b\n---\nint64 sum\n",
    },
];

/// The definition of a full name.
pub fn definition(name: &str) -> Option<&'static MsgDef> {
    DEFINITIONS.iter().find(|d| d.name == name)
}

/// A field type as REP-2016 describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldType {
    /// Type id (primitive id, + 48 fixed array, + 96 bounded, + 144 unbounded sequence).
    pub type_id: u8,
    /// Array length or sequence bound (0 otherwise).
    pub capacity: u64,
    /// Bound of a bounded string (0 otherwise).
    pub string_capacity: u64,
    /// Full name of a nested type (empty otherwise).
    pub nested_type_name: String,
}

/// One field of a message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    /// Field name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
}

fn primitive_id(t: &str) -> Option<u8> {
    Some(match t {
        "int8" => 2,
        "uint8" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "char" => 13,
        "wchar" => 14,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

/// The fields of a `.msg` text (constants, comments and blank lines skipped);
/// nested names are resolved to `pkg/msg/Name`, relative to `package`.
pub fn parse_fields(text: &str, package: &str) -> Result<Vec<Field>, String> {
    let mut out = Vec::new();
    for (lineno, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let (Some(ty), Some(rest)) = (parts.next(), parts.next()) else {
            return Err(format!("line {}: expected `type name`: {raw}", lineno + 1));
        };
        if line.contains('=') && rest.chars().next().is_some_and(|c| c.is_ascii_uppercase()) {
            continue; // a constant
        }
        let name = rest.split('=').next().unwrap_or(rest).to_string();
        let (base, suffix) = match ty.find('[') {
            Some(i) => (&ty[..i], Some(&ty[i + 1..ty.len() - 1])),
            None => (ty, None),
        };
        let (base, string_capacity) = match base.split_once("<=") {
            Some((b, n)) => (b, n.parse().map_err(|_| format!("bad bound in {ty}"))?),
            None => (base, 0u64),
        };
        let (mut type_id, nested_type_name) = match primitive_id(base) {
            Some(id) if string_capacity > 0 => (id + 4, String::new()), // bounded (w)string: 21/22
            Some(id) => (id, String::new()),
            None => {
                let full = match base.split_once('/') {
                    Some((pkg, n)) => format!("{pkg}/msg/{n}"),
                    None => format!("{package}/msg/{base}"),
                };
                (1, full)
            }
        };
        let mut capacity = 0;
        if let Some(s) = suffix {
            if s.is_empty() {
                type_id += 144;
            } else if let Some(n) = s.strip_prefix("<=") {
                type_id += 96;
                capacity = n.parse().map_err(|_| format!("bad bound in {ty}"))?;
            } else {
                type_id += 48;
                capacity = s.parse().map_err(|_| format!("bad array length in {ty}"))?;
            }
        }
        out.push(Field {
            name,
            ty: FieldType {
                type_id,
                capacity,
                string_capacity,
                nested_type_name,
            },
        });
    }
    Ok(out)
}

fn package_of(name: &str) -> &str {
    name.split('/').next().unwrap_or("")
}

/// A nested field of type `ty` (`capacity` > 0: a sequence of at most that many).
fn nested_field(name: &str, ty: String, capacity: u64) -> Field {
    Field {
        name: name.into(),
        ty: FieldType {
            type_id: if capacity > 0 { 1 + 96 } else { 1 },
            capacity,
            string_capacity: 0,
            nested_type_name: ty,
        },
    }
}

/// The fields of a known definition: a message, or a part of a service as
/// REP-2016 describes it (`pkg/srv/S` holds `request_message`,
/// `response_message` and `event_message`; `S_Event` holds the event info
/// and at most one request and one response).
pub fn fields_of(name: &str) -> Result<Vec<Field>, String> {
    if let Some(def) = definition(name) {
        return parse_fields(def.text, package_of(name));
    }
    let unknown = || format!("unknown message type {name}");
    let srv = |n: &str| SERVICES.iter().find(|d| d.name == n);
    if srv(name).is_some() {
        return Ok(["request_message", "response_message", "event_message"]
            .iter()
            .zip(["_Request", "_Response", "_Event"])
            .map(|(f, part)| nested_field(f, format!("{name}{part}"), 0))
            .collect());
    }
    for part in ["_Request", "_Response", "_Event"] {
        let Some(base) = name.strip_suffix(part) else {
            continue;
        };
        let def = srv(base).ok_or_else(unknown)?;
        let (request, response) = def
            .text
            .split_once("\n---")
            .ok_or_else(|| format!("{base}: no `---` between request and response"))?;
        return match part {
            "_Request" => parse_fields(request, package_of(name)),
            "_Response" => parse_fields(response, package_of(name)),
            _ => Ok(vec![
                nested_field("info", "service_msgs/msg/ServiceEventInfo".into(), 0),
                nested_field("request", format!("{base}_Request"), 1),
                nested_field("response", format!("{base}_Response"), 1),
            ]),
        };
    }
    Err(unknown())
}

/// Every type `name` depends on, directly or not, sorted by name.
pub fn dependencies(name: &str) -> Result<Vec<String>, String> {
    let mut seen = std::collections::BTreeSet::new();
    let mut todo = vec![name.to_string()];
    while let Some(n) = todo.pop() {
        for f in fields_of(&n)? {
            let nested = f.ty.nested_type_name;
            if !nested.is_empty() && seen.insert(nested.clone()) {
                todo.push(nested);
            }
        }
    }
    Ok(seen.into_iter().collect())
}

fn json_string(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\u{:04x}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

fn individual_json(name: &str) -> Result<String, String> {
    let fields: Vec<String> = fields_of(name)?
        .iter()
        .map(|f| {
            format!(
                "{{\"name\": {}, \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": {}}}}}",
                json_string(&f.name),
                f.ty.type_id,
                f.ty.capacity,
                f.ty.string_capacity,
                json_string(&f.ty.nested_type_name)
            )
        })
        .collect();
    Ok(format!(
        "{{\"type_name\": {}, \"fields\": [{}]}}",
        json_string(name),
        fields.join(", ")
    ))
}

/// The REP-2016 hashable JSON of a type description: the type, then its
/// dependencies sorted by name, default values left out, in the compact form
/// rosidl hashes (`", "` and `": "` separators).
pub fn hashable_json(name: &str) -> Result<String, String> {
    let refs: Result<Vec<String>, String> = dependencies(name)?
        .iter()
        .map(|d| individual_json(d))
        .collect();
    Ok(format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        individual_json(name)?,
        refs?.join(", ")
    ))
}

/// The `RIHS01_<sha256 hex>` type hash of a known message or service type.
pub fn type_hash(name: &str) -> Result<String, String> {
    let digest = Sha256::digest(hashable_json(name)?.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("RIHS01_{hex}"))
}

/// The DDS-form type name: `sensor_msgs/msg/PointCloud2` → `sensor_msgs::msg::dds_::PointCloud2_`.
pub fn dds_type_name(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    format!("{}::{}::dds_::{}_", parts[0], parts[1], parts[2])
}

/// The rosbag2 `ros2msg` schema: the type's text, then each dependency's text
/// under a `MSG: pkg/Name` separator line, as rosbag2 concatenates them.
pub fn mcap_schema(name: &str) -> Result<String, String> {
    let mut s = definition(name)
        .ok_or_else(|| format!("unknown message type {name}"))?
        .text
        .to_string();
    for d in dependencies(name)? {
        let def = definition(&d).ok_or_else(|| format!("unknown message type {d}"))?;
        let short = d.replace("/msg/", "/");
        s.push_str(&format!(
            "\n================================================================================\nMSG: {short}\n{}",
            def.text
        ));
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// std_msgs/Float64's hash is the one ros2-client and rmw_zenoh use
    /// (DESIGN.md: `RIHS01_705b…`).
    #[test]
    fn float64_hash_is_known_value() {
        assert!(type_hash("std_msgs/msg/Float64")
            .unwrap()
            .starts_with("RIHS01_705b"));
    }

    /// A service's hash covers its request, response and event messages:
    /// AddTwoInts' is the one in Jazzy's installed
    /// `example_interfaces/srv/AddTwoInts.json`.
    #[test]
    fn service_hash_is_jazzys() {
        assert_eq!(
            type_hash("example_interfaces/srv/AddTwoInts").unwrap(),
            "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
        );
        assert_eq!(
            fields_of("baryon_msgs/srv/Branch_Response").unwrap().len(),
            4
        );
    }

    /// Constants and comments are not fields; arrays and nested types are typed.
    #[test]
    fn parser_reads_point_cloud() {
        let f = fields_of("sensor_msgs/msg/PointCloud2").unwrap();
        assert_eq!(f.len(), 9);
        assert_eq!(f[3].ty.type_id, 145);
        assert_eq!(f[3].ty.nested_type_name, "sensor_msgs/msg/PointField");
        assert_eq!(f[7].ty.type_id, 147);
        assert_eq!(fields_of("sensor_msgs/msg/PointField").unwrap().len(), 4);
        assert_eq!(
            dependencies("sensor_msgs/msg/PointCloud2").unwrap(),
            vec![
                "builtin_interfaces/msg/Time",
                "sensor_msgs/msg/PointField",
                "std_msgs/msg/Header"
            ]
        );
    }
}
