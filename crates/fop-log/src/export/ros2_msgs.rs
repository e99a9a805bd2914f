//! The ROS 2 messages of the bag export, as serde types in field order (CDR is positional),
//! and their `ros2msg` schema texts.
//!
//! The layouts are those of ROS 2 Humble and later (Iron, Jazzy, Kilted): `visualization_msgs/
//! msg/Marker` gained its texture, UV and mesh-file fields in Humble, so a Foxy subscriber
//! could not decode the markers. The schema texts are the message definitions with their
//! dependencies, in the form rosbag2 stores them: the top-level definition, then for each
//! dependency a line of 80 `=`, a line `MSG: package/Type` and its definition.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds since the Unix epoch.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The time of `t_ns` nanoseconds since the Unix epoch (saturating at the year 2038).
    pub fn from_ns(t_ns: u64) -> Time {
        Time {
            sec: i32::try_from(t_ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (t_ns % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time stamp.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3` (also the layout of `geometry_msgs/msg/Point`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Vector3 {
    /// From an array.
    pub fn of(v: [f64; 3]) -> Vector3 {
        Vector3 {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// The identity rotation.
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

/// `geometry_msgs/msg/Wrench`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Force.
    pub force: Vector3,
    /// Torque.
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The wrench, in `header.frame_id`, torque about that frame's origin.
    pub wrench: Wrench,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position (a `geometry_msgs/msg/Point`).
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `std_msgs/msg/ColorRGBA`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    /// Red, 0–1.
    pub r: f32,
    /// Green, 0–1.
    pub g: f32,
    /// Blue, 0–1.
    pub b: f32,
    /// Opacity, 0–1.
    pub a: f32,
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

/// `sensor_msgs/msg/CompressedImage` (a marker's texture; always empty here).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Header.
    pub header: Header,
    /// Image format.
    pub format: String,
    /// Image bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UvCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile` (always empty here).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// File name.
    pub filename: String,
    /// File bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker` (Humble and later).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Stamp and frame.
    pub header: Header,
    /// Namespace; `(ns, id)` names the marker.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// Marker type ([`Marker::ARROW`]).
    #[serde(rename = "type")]
    pub kind: i32,
    /// [`Marker::ADD`] or [`Marker::DELETE`].
    pub action: i32,
    /// Pose (identity for an arrow given by its points).
    pub pose: Pose,
    /// For an arrow given by points: shaft diameter, head diameter, head length.
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRgba,
    /// How long the marker lives; zero means until replaced.
    pub lifetime: Duration,
    /// Re-transform the marker every frame.
    pub frame_locked: bool,
    /// An arrow's start and end point.
    pub points: Vec<Vector3>,
    /// Per-point colours (unused).
    pub colors: Vec<ColorRgba>,
    /// Texture (unused).
    pub texture_resource: String,
    /// Texture (unused).
    pub texture: CompressedImage,
    /// Texture coordinates (unused).
    pub uv_coordinates: Vec<UvCoordinate>,
    /// Text (unused).
    pub text: String,
    /// Mesh (unused).
    pub mesh_resource: String,
    /// Mesh (unused).
    pub mesh_file: MeshFile,
    /// Mesh (unused).
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// `type` of an arrow.
    pub const ARROW: i32 = 0;
    /// `action` that adds or replaces a marker.
    pub const ADD: i32 = 0;
    /// `action` that deletes a marker.
    pub const DELETE: i32 = 2;
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Parent → child.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// Encodes a message as CDR, little endian, with its 4-byte encapsulation header (the form
/// ROS 2 puts on the wire and in bags).
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    // Every field has a fixed size or a length that fits u32, so this cannot fail.
    cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite).expect("CDR encodes fopd messages")
}

/// Decodes a CDR message with its encapsulation header (for tests and tools).
pub fn decode<T: serde::de::DeserializeOwned>(data: &[u8]) -> Result<T, cdr::Error> {
    cdr::deserialize(data)
}

const SEP: &str =
    "================================================================================\n";

/// Joins a top-level definition and its dependencies `(name, text)` in the rosbag2 form.
fn join(top: &str, deps: &[(&str, &str)]) -> String {
    let mut s = top.to_string();
    for (name, text) in deps {
        s.push_str(SEP);
        s.push_str("MSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(text);
    }
    s
}

const HEADER: (&str, &str) = (
    "std_msgs/Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
);
const TIME: (&str, &str) = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n");
const VECTOR3: (&str, &str) = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n");
const POINT: (&str, &str) = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n");
const QUATERNION: (&str, &str) = (
    "geometry_msgs/Quaternion",
    "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
);

/// Schema text of `geometry_msgs/msg/WrenchStamped`.
pub fn wrench_stamped_schema() -> String {
    join(
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
        &[
            HEADER,
            TIME,
            (
                "geometry_msgs/Wrench",
                "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n",
            ),
            VECTOR3,
        ],
    )
}

/// Schema text of `visualization_msgs/msg/MarkerArray` (the Jazzy definition; Humble's lacks
/// only the constant `ARROW_STRIP`, the layout is the same).
pub fn marker_array_schema() -> String {
    let marker = "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\n\
int32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\n\
int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n\
std_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\n\
visualization_msgs/UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n\
visualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n";
    join(
        "visualization_msgs/Marker[] markers\n",
        &[
            ("visualization_msgs/Marker", marker),
            HEADER,
            TIME,
            (
                "geometry_msgs/Pose",
                "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
            ),
            POINT,
            QUATERNION,
            VECTOR3,
            (
                "std_msgs/ColorRGBA",
                "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
            ),
            ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"),
            (
                "sensor_msgs/CompressedImage",
                "std_msgs/Header header\nstring format\nuint8[] data\n",
            ),
            ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n"),
            (
                "visualization_msgs/MeshFile",
                "string filename\nuint8[] data\n",
            ),
        ],
    )
}

/// Schema text of `tf2_msgs/msg/TFMessage`.
pub fn tf_message_schema() -> String {
    join(
        "geometry_msgs/TransformStamped[] transforms\n",
        &[
            (
                "geometry_msgs/TransformStamped",
                "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
            ),
            HEADER,
            TIME,
            (
                "geometry_msgs/Transform",
                "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
            ),
            VECTOR3,
            QUATERNION,
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrench_stamped_layout() {
        let m = WrenchStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "ab".into(),
            },
            wrench: Wrench {
                force: Vector3::of([1.0, 2.0, 3.0]),
                torque: Vector3::of([4.0, 5.0, 6.0]),
            },
        };
        let b = encode(&m);
        // Encapsulation (CDR little endian), sec, nanosec, string length 3 with its NUL,
        // "ab\0", one byte of padding (f64 align to 8 from the end of the encapsulation
        // header), then six f64.
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(&b[4..8], &1i32.to_le_bytes());
        assert_eq!(&b[8..12], &2u32.to_le_bytes());
        assert_eq!(&b[12..16], &3u32.to_le_bytes());
        assert_eq!(&b[16..19], b"ab\0");
        assert_eq!(b.len(), 4 + 16 + 48);
        assert_eq!(&b[20..28], &1.0f64.to_le_bytes());
        assert_eq!(decode::<WrenchStamped>(&b).unwrap(), m);
    }

    #[test]
    fn schemas_end_with_newlines_and_name_their_dependencies() {
        for s in [
            wrench_stamped_schema(),
            marker_array_schema(),
            tf_message_schema(),
        ] {
            assert!(s.ends_with('\n'));
            for line in s.lines().filter(|l| l.starts_with("MSG: ")) {
                assert_eq!(line.matches('/').count(), 1, "{line}");
            }
        }
    }
}
