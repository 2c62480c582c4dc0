//! Typed messages of the channel contract (see `schemas/` and docs/channels.md).
//!
//! Each struct serialises to JSON that satisfies its embedded schema; a test checks every one
//! against the schema compiled from `schemas/`.

use serde::{Deserialize, Serialize};

/// A message type with an embedded schema.
pub trait MessageType: Serialize + serde::de::DeserializeOwned {
    /// Name of the schema registered for this type (see [`crate::schema::SCHEMAS`]).
    const SCHEMA: &'static str;

    /// Appends the message's JSON text to `out`: exactly what `serde_json::to_vec` gives. The
    /// types written at every sample encode themselves directly (see the `json` module); the rest go
    /// through serde_json.
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        serde_json::to_writer(out, self)
    }
}

/// Direct JSON encoding of the high-rate messages, byte for byte the text serde_json writes
/// for their derived `Serialize`: fields in declaration order, numbers through serde_json's own
/// formatter, non-finite floats as `null`, strings escaped by serde_json whenever they hold a
/// character that needs it.
mod json {
    use serde_json::ser::{CompactFormatter, Formatter};

    const IN_MEMORY: &str = "writing to a Vec cannot fail";

    pub fn raw(out: &mut Vec<u8>, text: &[u8]) {
        out.extend_from_slice(text);
    }

    pub fn u32(out: &mut Vec<u8>, v: u32) {
        CompactFormatter.write_u32(out, v).expect(IN_MEMORY);
    }

    pub fn f32(out: &mut Vec<u8>, v: f32) {
        if v.is_finite() {
            CompactFormatter.write_f32(out, v).expect(IN_MEMORY);
        } else {
            out.extend_from_slice(b"null");
        }
    }

    pub fn f64(out: &mut Vec<u8>, v: f64) {
        if v.is_finite() {
            CompactFormatter.write_f64(out, v).expect(IN_MEMORY);
        } else {
            out.extend_from_slice(b"null");
        }
    }

    /// `[a,b,...]` of doubles, as serde writes a fixed-size array.
    pub fn f64_array(out: &mut Vec<u8>, v: &[f64]) {
        out.push(b'[');
        for (i, x) in v.iter().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            f64(out, *x);
        }
        out.push(b']');
    }

    pub fn str(out: &mut Vec<u8>, s: &str) {
        if s.bytes().all(|b| b >= 0x20 && b != b'"' && b != b'\\') {
            out.push(b'"');
            out.extend_from_slice(s.as_bytes());
            out.push(b'"');
        } else {
            serde_json::to_writer(&mut *out, s).expect(IN_MEMORY);
        }
    }

    pub fn time(out: &mut Vec<u8>, t: super::Time) {
        raw(out, b"{\"sec\":");
        u32(out, t.sec);
        raw(out, b",\"nsec\":");
        u32(out, t.nsec);
        out.push(b'}');
    }

    /// A vector stored at double precision.
    pub fn vector(out: &mut Vec<u8>, v: &super::Vector3) {
        raw(out, b"{\"x\":");
        f64(out, v.x);
        raw(out, b",\"y\":");
        f64(out, v.y);
        raw(out, b",\"z\":");
        f64(out, v.z);
        out.push(b'}');
    }

    /// A vector stored at single precision (see [`super::single`]).
    pub fn vector_single(out: &mut Vec<u8>, v: &super::Vector3) {
        raw(out, b"{\"x\":");
        f32(out, v.x as f32);
        raw(out, b",\"y\":");
        f32(out, v.y as f32);
        raw(out, b",\"z\":");
        f32(out, v.z as f32);
        out.push(b'}');
    }
}

/// Time as Foxglove writes it: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds \[s\].
    pub sec: u32,
    /// Nanoseconds past `sec`, 0 to 999 999 999 \[ns\].
    pub nsec: u32,
}

impl Time {
    /// From MCAP log time in nanoseconds.
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: (ns / 1_000_000_000) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }

    /// MCAP log time in nanoseconds.
    pub fn nanos(self) -> u64 {
        u64::from(self.sec) * 1_000_000_000 + u64::from(self.nsec)
    }

    /// Seconds as a float.
    pub fn seconds(self) -> f64 {
        f64::from(self.sec) + f64::from(self.nsec) * 1e-9
    }
}

/// Seconds to MCAP nanoseconds, rounded to the nearest nanosecond.
pub fn seconds_to_nanos(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// A vector of three components; the field that holds it says its frame and unit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// Component along the frame's x axis (north in {n}, towards the bow in {b}).
    pub x: f64,
    /// Component along the frame's y axis (east in {n}, towards starboard in {b}).
    pub y: f64,
    /// Component along the frame's z axis (down in {n} and in {b}).
    pub z: f64,
}

impl Vector3 {
    /// The vector of components x, y, z.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
    /// The vector of `[x, y, z]`.
    pub fn from_arr(v: [f64; 3]) -> Self {
        Self::new(v[0], v[1], v[2])
    }
    /// The components as `[x, y, z]`.
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

impl From<[f64; 3]> for Vector3 {
    fn from(v: [f64; 3]) -> Self {
        Self::new(v[0], v[1], v[2])
    }
}

/// A unit quaternion in Foxglove's order: the vector part x, y, z, then the scalar part w.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// Vector part, x.
    pub x: f64,
    /// Vector part, y.
    pub y: f64,
    /// Vector part, z.
    pub z: f64,
    /// Scalar part.
    pub w: f64,
}

impl Quaternion {
    /// Unit quaternion of zyx Euler angles (roll phi, pitch theta, yaw psi), Fossen (2011) eq. 2.67.
    pub fn from_euler_zyx(phi: f64, theta: f64, psi: f64) -> Self {
        let (sr, cr) = (0.5 * phi).sin_cos();
        let (sp, cp) = (0.5 * theta).sin_cos();
        let (sy, cy) = (0.5 * psi).sin_cos();
        Self {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        }
    }

    /// zyx Euler angles (phi, theta, psi) of this unit quaternion.
    pub fn to_euler_zyx(self) -> [f64; 3] {
        let Self { x, y, z, w } = self;
        let phi = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let theta = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let psi = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        [phi, theta, psi]
    }
}

/// Position and orientation of a frame or a primitive in its parent frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position of the origin in the parent frame \[m\].
    pub position: Vector3,
    /// Orientation relative to the parent frame's axes.
    pub orientation: Quaternion,
}

/// Serialises numbers at single precision (7 significant digits): sensor samples and
/// accelerations. 1e-7 relative is a thousand times below the noise of any IMU the project
/// models, and halves the size of a recording. Reads any JSON number back as f64.
pub mod single {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Writes the vector's components as f32 numbers.
    pub fn serialize<S: Serializer>(v: &super::Vector3, s: S) -> Result<S::Ok, S::Error> {
        super::Vector3Single {
            x: v.x as f32,
            y: v.y as f32,
            z: v.z as f32,
        }
        .serialize(s)
    }

    /// Reads a vector, any JSON number as f64.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<super::Vector3, D::Error> {
        super::Vector3::deserialize(d)
    }

    /// The same for an optional vector.
    pub mod option {
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        /// Writes the vector's components as f32 numbers, `None` as `null`.
        pub fn serialize<S: Serializer>(v: &Option<super::super::Vector3>, s: S) -> Result<S::Ok, S::Error> {
            v.map(|v| super::super::Vector3Single {
                x: v.x as f32,
                y: v.y as f32,
                z: v.z as f32,
            })
            .serialize(s)
        }

        /// Reads an optional vector, any JSON number as f64.
        pub fn deserialize<'de, D: Deserializer<'de>>(
            d: D,
        ) -> Result<Option<super::super::Vector3>, D::Error> {
            Option::<super::super::Vector3>::deserialize(d)
        }
    }

    /// The same for a single number.
    pub mod scalar {
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        /// Writes the number as an f32.
        pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
            (*v as f32).serialize(s)
        }

        /// Reads any JSON number as f64.
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
            f64::deserialize(d)
        }
    }
}

#[derive(Serialize)]
struct Vector3Single {
    x: f32,
    y: f32,
    z: f32,
}

/// `foxglove.FrameTransform` on `/tf`: where a child frame sits in its parent, so Foxglove's 3D
/// panel connects the frames: `ned` (simulation) or `basin` (lab) → `body` (CO, from the pose)
/// → each IMU's sensor frame (from the rig: lever arm l and the zyx mounting angles).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransform {
    /// Time of the transform: the pose's, or the recording's start for the rig's frames.
    pub timestamp: Time,
    /// The parent frame: `ned` or `basin` for the body, `body` for an IMU.
    pub parent_frame_id: String,
    /// The child frame: `body`, or the IMU's id.
    pub child_frame_id: String,
    /// Position of the child frame's origin in the parent frame \[m\] (an IMU's: its lever arm l).
    pub translation: Vector3,
    /// Orientation of the child frame in the parent frame.
    pub rotation: Quaternion,
}
impl MessageType for FrameTransform {
    const SCHEMA: &'static str = "foxglove.FrameTransform";
}

impl FrameTransform {
    /// The body frame in the pose's frame: the transform Foxglove needs to place the vessel.
    pub fn of_pose(p: &PoseInFrame) -> Self {
        Self {
            timestamp: p.timestamp,
            parent_frame_id: p.frame_id.clone(),
            child_frame_id: BODY_FRAME.into(),
            translation: p.pose.position,
            rotation: p.pose.orientation,
        }
    }

    /// Each IMU's sensor frame {s} in the body frame {b}: translation l, rotation R_bs of its
    /// zyx mounting angles (the rig as described, reference thesis Table 10).
    pub fn of_rig(rig: &crate::simulate::imu::Rig, t: Time) -> Vec<Self> {
        rig.imus
            .iter()
            .map(|i| {
                let [phi, theta, psi] = i.orientation_deg.map(f64::to_radians);
                Self {
                    timestamp: t,
                    parent_frame_id: BODY_FRAME.into(),
                    child_frame_id: i.id.clone(),
                    translation: Vector3::from_arr(i.position_m),
                    rotation: Quaternion::from_euler_zyx(phi, theta, psi),
                }
            })
            .collect()
    }
}

/// `foxglove.SceneUpdate` on `/scene`: what Foxglove's 3D panel draws besides the frames: the
/// hull as a box of the vessel's length, breadth and draught in `body`, and an arrow in `body`
/// that points where the waves go (relative direction β: 0 following, 90 towards starboard).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// Foxglove's deletion commands; seastate writes none.
    pub deletions: Vec<serde_json::Value>,
    /// Entities to add or replace: the hull and, when the sea has a direction, the wave arrow.
    pub entities: Vec<SceneEntity>,
}
impl MessageType for SceneUpdate {
    const SCHEMA: &'static str = "foxglove.SceneUpdate";
}

/// One entity of a [`SceneUpdate`]; the primitives seastate draws are boxes, arrows and text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEntity {
    /// Time of the entity.
    pub timestamp: Time,
    /// Frame its primitives are placed in: `body`.
    pub frame_id: String,
    /// Identifier (`hull`, `waves`); an entity replaces an earlier one of the same id.
    pub id: String,
    /// How long it stays; zero is for ever.
    pub lifetime: Time,
    /// Whether it follows `frame_id` as that frame moves (true) or stays put in the fixed frame.
    pub frame_locked: bool,
    /// Foxglove's key-value pairs; seastate writes none.
    pub metadata: Vec<serde_json::Value>,
    /// Arrows: the direction the waves go.
    pub arrows: Vec<ArrowPrimitive>,
    /// Boxes: the hull.
    pub cubes: Vec<CubePrimitive>,
    /// Foxglove's sphere primitives; seastate draws none.
    pub spheres: Vec<serde_json::Value>,
    /// Foxglove's cylinder primitives; seastate draws none.
    pub cylinders: Vec<serde_json::Value>,
    /// Foxglove's line primitives; seastate draws none.
    pub lines: Vec<serde_json::Value>,
    /// Foxglove's triangle-list primitives; seastate draws none.
    pub triangles: Vec<serde_json::Value>,
    /// Text labels: the wave arrow's.
    pub texts: Vec<TextPrimitive>,
    /// Foxglove's 3D-model primitives; seastate draws none.
    pub models: Vec<serde_json::Value>,
}

/// An RGBA colour, each channel in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red, in [0, 1].
    pub r: f64,
    /// Green, in [0, 1].
    pub g: f64,
    /// Blue, in [0, 1].
    pub b: f64,
    /// Opacity, in [0, 1]; 1 is opaque.
    pub a: f64,
}

/// A box in a [`SceneEntity`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubePrimitive {
    /// Centre and orientation of the box in the entity's frame.
    pub pose: Pose,
    /// Edge lengths along the box's x, y and z axes \[m\].
    pub size: Vector3,
    /// Colour of the box.
    pub color: Color,
}

/// An arrow in a [`SceneEntity`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArrowPrimitive {
    /// Position of the tail and orientation in the entity's frame; the identity points along +x.
    pub pose: Pose,
    /// Length of the shaft \[m\].
    pub shaft_length: f64,
    /// Diameter of the shaft \[m\].
    pub shaft_diameter: f64,
    /// Length of the head \[m\].
    pub head_length: f64,
    /// Diameter of the head at its base \[m\].
    pub head_diameter: f64,
    /// Colour of the arrow.
    pub color: Color,
}

/// A text label in a [`SceneEntity`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextPrimitive {
    /// Centre of the text box and orientation of the text in the entity's frame.
    pub pose: Pose,
    /// Whether the text always faces the camera (true) or keeps `pose.orientation` (false).
    pub billboard: bool,
    /// Height of one line of text: screen pixels when `scale_invariant`, else \[m\].
    pub font_size: f64,
    /// Whether `font_size` is in screen pixels (true) or in the frame's units (false).
    pub scale_invariant: bool,
    /// Colour of the text.
    pub color: Color,
    /// The text.
    pub text: String,
}

impl SceneEntity {
    fn new(t: Time, id: &str) -> Self {
        Self {
            timestamp: t,
            frame_id: BODY_FRAME.into(),
            id: id.into(),
            lifetime: Time::from_nanos(0),
            frame_locked: true,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

impl SceneUpdate {
    /// The hull (a box Lpp × B × 2T centred on CO: the draught below the waterline, as much
    /// above) and, when the sea has a direction, an arrow of length Lpp starting 1.5 Lpp
    /// upstream of CO and pointing where the waves go, with `label` at its start.
    pub fn vessel(
        t: Time,
        lpp: f64,
        breadth: f64,
        draught: f64,
        direction_deg: Option<f64>,
        label: &str,
    ) -> Self {
        let level = Quaternion::from_euler_zyx(0.0, 0.0, 0.0);
        let mut hull = SceneEntity::new(t, "hull");
        hull.cubes.push(CubePrimitive {
            pose: Pose {
                position: Vector3::new(0.0, 0.0, 0.0),
                orientation: level,
            },
            size: Vector3::new(lpp, breadth, 2.0 * draught),
            color: Color {
                r: 0.55,
                g: 0.57,
                b: 0.6,
                a: 0.8,
            },
        });
        let mut entities = vec![hull];
        if let Some(beta) = direction_deg {
            // The arrow runs along (cos β, sin β) in {b}, from 1.5 Lpp upstream of CO.
            let b = beta.to_radians();
            let start = Vector3::new(-1.5 * lpp * b.cos(), -1.5 * lpp * b.sin(), 0.0);
            let mut waves = SceneEntity::new(t, "waves");
            waves.arrows.push(ArrowPrimitive {
                pose: Pose {
                    position: start,
                    orientation: Quaternion::from_euler_zyx(0.0, 0.0, b),
                },
                shaft_length: 0.8 * lpp,
                shaft_diameter: 0.05 * lpp,
                head_length: 0.2 * lpp,
                head_diameter: 0.12 * lpp,
                color: Color {
                    r: 0.14,
                    g: 0.56,
                    b: 1.0,
                    a: 1.0,
                },
            });
            waves.texts.push(TextPrimitive {
                pose: Pose {
                    position: start,
                    orientation: level,
                },
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: Color {
                    r: 1.0,
                    g: 1.0,
                    b: 1.0,
                    a: 1.0,
                },
                text: label.into(),
            });
            entities.push(waves);
        }
        Self {
            deletions: Vec::new(),
            entities,
        }
    }
}

/// Foxglove's topic of scene entities.
pub const SCENE_TOPIC: &str = "/scene";

/// The frame of the vessel's body axes at CO ({b}: x forward, y starboard, z down).
pub const BODY_FRAME: &str = "body";

/// Foxglove's topic of frame transforms.
pub const TF_TOPIC: &str = "/tf";

/// `foxglove.PoseInFrame`: pose of CO in NED (simulation) or the basin frame (lab).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseInFrame {
    /// Sample time.
    pub timestamp: Time,
    /// Frame of the pose: `ned` (simulation) or `basin` (lab).
    pub frame_id: String,
    /// Position of CO \[m\] and orientation of {b} in that frame.
    pub pose: Pose,
}
impl MessageType for PoseInFrame {
    const SCHEMA: &'static str = "foxglove.PoseInFrame";
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        json::raw(out, b"{\"timestamp\":");
        json::time(out, self.timestamp);
        json::raw(out, b",\"frame_id\":");
        json::str(out, &self.frame_id);
        json::raw(out, b",\"pose\":{\"position\":");
        json::vector(out, &self.pose.position);
        let q = &self.pose.orientation;
        json::raw(out, b",\"orientation\":{\"x\":");
        json::f64(out, q.x);
        json::raw(out, b",\"y\":");
        json::f64(out, q.y);
        json::raw(out, b",\"z\":");
        json::f64(out, q.z);
        json::raw(out, b",\"w\":");
        json::f64(out, q.w);
        json::raw(out, b"}}}");
        Ok(())
    }
}

/// `seastate.Imu`: one IMU sample in its sensor frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    /// Sample time.
    pub timestamp: Time,
    /// IMU id; its sensor frame {s} is described in the rig attachment.
    pub frame_id: String,
    /// [rad/s], stored at single precision.
    #[serde(with = "single")]
    pub angular_velocity: Vector3,
    /// Specific force [m/s²], stored at single precision.
    #[serde(with = "single")]
    pub linear_acceleration: Vector3,
}
impl MessageType for Imu {
    const SCHEMA: &'static str = "seastate.Imu";
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        json::raw(out, b"{\"timestamp\":");
        json::time(out, self.timestamp);
        json::raw(out, b",\"frame_id\":");
        json::str(out, &self.frame_id);
        json::raw(out, b",\"angular_velocity\":");
        json::vector_single(out, &self.angular_velocity);
        json::raw(out, b",\"linear_acceleration\":");
        json::vector_single(out, &self.linear_acceleration);
        out.push(b'}');
        Ok(())
    }
}

/// `seastate.BodyAcceleration`: acceleration of CO in {b}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyAcceleration {
    /// Sample time.
    pub timestamp: Time,
    /// Frame of the vectors: `body`.
    pub frame_id: String,
    /// [m/s²], gravity removed; stored at single precision.
    #[serde(with = "single")]
    pub linear: Vector3,
    /// [rad/s²], stored at single precision.
    #[serde(with = "single")]
    pub angular: Vector3,
    /// [rad/s], stored at single precision.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "single::option")]
    pub angular_velocity: Option<Vector3>,
    /// How it was obtained: `truth` (simulator) or the fusion method (`thesis`, `gyro-aided`).
    pub method: String,
}
impl MessageType for BodyAcceleration {
    const SCHEMA: &'static str = "seastate.BodyAcceleration";
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        json::raw(out, b"{\"timestamp\":");
        json::time(out, self.timestamp);
        json::raw(out, b",\"frame_id\":");
        json::str(out, &self.frame_id);
        json::raw(out, b",\"linear\":");
        json::vector_single(out, &self.linear);
        json::raw(out, b",\"angular\":");
        json::vector_single(out, &self.angular);
        if let Some(w) = &self.angular_velocity {
            json::raw(out, b",\"angular_velocity\":");
            json::vector_single(out, w);
        }
        json::raw(out, b",\"method\":");
        json::str(out, &self.method);
        out.push(b'}');
        Ok(())
    }
}

/// `seastate.VesselMotion`: exact η, ν, ν̇ at CO (simulation only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VesselMotion {
    /// Sample time.
    pub timestamp: Time,
    /// η: position north, east, down in {n} \[m\] and zyx Euler angles roll, pitch, yaw \[rad\].
    pub eta: [f64; 6],
    /// ν: body velocities u, v, w [m/s] and p, q, r [rad/s] in {b}.
    pub nu: [f64; 6],
    /// ν̇: time derivative of `nu` [m/s², rad/s²].
    pub nu_dot: [f64; 6],
}
impl MessageType for VesselMotion {
    const SCHEMA: &'static str = "seastate.VesselMotion";
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        json::raw(out, b"{\"timestamp\":");
        json::time(out, self.timestamp);
        json::raw(out, b",\"eta\":");
        json::f64_array(out, &self.eta);
        json::raw(out, b",\"nu\":");
        json::f64_array(out, &self.nu);
        json::raw(out, b",\"nu_dot\":");
        json::f64_array(out, &self.nu_dot);
        out.push(b'}');
        Ok(())
    }
}

/// `seastate.WaveElevation`: undisturbed surface elevation, positive up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WaveElevation {
    /// Sample time.
    pub timestamp: Time,
    /// \[m\], stored at single precision.
    #[serde(with = "single::scalar")]
    pub elevation: f64,
    /// North position in {n} where the elevation was taken \[m\], when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub north: Option<f64>,
    /// East position in {n} where the elevation was taken \[m\], when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub east: Option<f64>,
}
impl MessageType for WaveElevation {
    const SCHEMA: &'static str = "seastate.WaveElevation";
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        json::raw(out, b"{\"timestamp\":");
        json::time(out, self.timestamp);
        json::raw(out, b",\"elevation\":");
        json::f32(out, self.elevation as f32);
        if let Some(n) = self.north {
            json::raw(out, b",\"north\":");
            json::f64(out, n);
        }
        if let Some(e) = self.east {
            json::raw(out, b",\"east\":");
            json::f64(out, e);
        }
        out.push(b'}');
        Ok(())
    }
}

/// Whether a sea-state label describes a regular or an irregular sea.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeaKind {
    /// One regular wave (or calm water): `hs` is the wave height H, `tp` the wave period.
    Regular,
    /// A sea from a spectrum: long- or short-crested, one system or two.
    Irregular,
}

/// Where a sea-state label comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LabelSource {
    /// The simulator's input (`simulation`).
    Simulation,
    /// The basin wave maker's setting (`wave-maker`).
    WaveMaker,
}

/// Spectrum and its parameters in a sea-state label.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SpectrumLabel {
    /// `regular`, `ittc`, `pierson-moskowitz`, `jonswap` or `two-peaked` (`calm` for calm water).
    pub name: String,
    /// JONSWAP peak enhancement factor γ; absent for the other spectra.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Number of wave components (1 for a regular wave, 0 for calm water), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<u32>,
    /// How the components were chosen (the simulator's realisation, or `wave maker`);
    /// absent for a regular wave and calm water.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realisation: Option<String>,
    /// cos-2s spreading exponent s of a short-crested sea, D(θ) ∝ cos^{2s}((θ − θ₀)/2);
    /// absent: long-crested (or, for a two-peaked sea, see `systems`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spreading: Option<f64>,
    /// The wave systems of a two-peaked sea (wind sea, swell); empty otherwise. The label's
    /// Hs is the total, its Tp and direction the dominant system's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub systems: Vec<WaveSystemLabel>,
}

/// One wave system of a two-peaked sea, in a sea-state label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WaveSystemLabel {
    /// "wind-sea" or "swell".
    pub role: String,
    /// Significant wave height of the system alone, 4√m0 \[m\].
    pub hs: f64,
    /// Peak period \[s\].
    pub tp: f64,
    /// Relative direction \[deg\], waves going to, as the label's.
    pub direction_deg: f64,
    /// The system's spectrum ('ittc' or 'jonswap').
    pub name: String,
    /// JONSWAP peak enhancement factor γ of the system; absent for ITTC.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// cos-2s spreading exponent s of the system; absent: long-crested.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spreading: Option<f64>,
    /// Spectral density at the peak, S(2π/Tp) [m² s/rad]: the dominant system has the larger.
    pub peak_density: f64,
    /// Whether the label's Tp and direction are this system's.
    pub dominant: bool,
}

/// `seastate.SeaState`: the label of a recording or a part of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeaState {
    /// Time the label was issued; each repetition of a label has its own.
    pub timestamp: Time,
    /// Significant wave height Hs \[m\]; for a regular wave the wave height H.
    pub hs: f64,
    /// Peak period Tp \[s\]; for a regular wave the wave period.
    pub tp: f64,
    /// Relative wave direction β \[deg\] in [0, 360), waves going to: 0 following sea,
    /// 90 beam sea towards starboard, 180 head sea.
    pub direction_deg: f64,
    /// Direction sector 1 to 12 of `direction_deg` (see [`sector_of`]).
    pub sector: u8,
    /// Regular or irregular sea.
    pub kind: SeaKind,
    /// Wave spectrum and its parameters; for a two-peaked sea, its systems.
    pub spectrum: SpectrumLabel,
    /// Sea state code of `hs` (Table 3 of the reference thesis), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sea_state: Option<u8>,
    /// Random seed of the realisation; `None` (written as `null`) when nothing was random.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Where the label comes from.
    pub source: LabelSource,
    /// Start of the interval the label describes.
    pub valid_from: Time,
    /// End of the interval the label describes.
    pub valid_to: Time,
}
impl MessageType for SeaState {
    const SCHEMA: &'static str = "seastate.SeaState";
}

/// Model identity in an estimate.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelId {
    /// The model's name as annotate reports it: its path, or a built-in model's display name.
    pub name: String,
    /// SHA-256 of the ONNX model's bytes, in hex.
    pub sha256: String,
}

/// `seastate.SeaStateEstimate`: one estimate per window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeaStateEstimate {
    /// Time the estimate holds for: the end of the window.
    pub timestamp: Time,
    /// First sample of the window (of a smoothed estimate: of the earliest window averaged).
    pub window_start: Time,
    /// Last sample of the window.
    pub window_end: Time,
    /// Estimated significant wave height Hs \[m\].
    pub hs: f64,
    /// Estimated peak period Tp \[s\].
    pub tp: f64,
    /// Most probable direction sector, 1 to 12.
    pub sector: u8,
    /// Probability of each sector 1 to 12, in order.
    pub sector_probabilities: [f64; 12],
    /// Continuous relative wave direction estimate β \[deg\], when the model has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction_deg: Option<f64>,
    /// Averaging horizon of a smoothed estimate \[s\]; absent for a single window.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon_s: Option<f64>,
    /// Standard deviation of ln Hs (≈ relative standard deviation of Hs), when the model gives one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hs_log_std: Option<f64>,
    /// Central 90 % interval of Hs \[m\]: hs · exp(±1.645 hs_log_std).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hs_interval_90: Option<[f64; 2]>,
    /// Standard deviation of ln Tp, when the model gives one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tp_log_std: Option<f64>,
    /// Central 90 % interval of Tp \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tp_interval_90: Option<[f64; 2]>,
    /// Whether the window lies in the model's domain; absent when the model has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub in_domain: Option<bool>,
    /// Why it does not (docs/annotate.md, "The domain flag").
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flags: Vec<String>,
    /// The model that produced the estimate.
    pub model: ModelId,
}
impl MessageType for SeaStateEstimate {
    const SCHEMA: &'static str = "seastate.SeaStateEstimate";
}

/// One IMU's residual in [`FusionDiagnostics`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImuResidual {
    /// IMU id.
    pub imu: String,
    /// Measured minus fitted specific force in {b} [m/s²], stored at single precision.
    #[serde(with = "single")]
    pub residual: Vector3,
    /// Length of `residual` [m/s²].
    pub norm: f64,
}

/// `seastate.FusionDiagnostics`: each IMU's residual at one fused sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FusionDiagnostics {
    /// Time of the fused sample.
    pub timestamp: Time,
    /// Fusion method: `thesis` or `gyro-aided`.
    pub method: String,
    /// One residual per IMU, in rig order.
    pub residuals: Vec<ImuResidual>,
    /// Whether the sample leans on IMU values interpolated across a gap.
    pub filled: bool,
}
impl MessageType for FusionDiagnostics {
    const SCHEMA: &'static str = "seastate.FusionDiagnostics";
}

/// `seastate.QualisysBody`: one raw QTM 6DOF sample as exported; `None` where untracked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QualisysBody {
    /// Sample time.
    pub timestamp: Time,
    /// Rigid body name in QTM.
    pub body: String,
    /// QTM frame number.
    pub frame: u64,
    /// False when QTM lost the body in this frame.
    pub tracked: bool,
    /// X, Y, Z in the basin frame, as exported \[mm\].
    pub position_mm: [Option<f64>; 3],
    /// Roll, pitch, yaw as exported \[deg\].
    pub euler_deg: [Option<f64>; 3],
    /// QTM residual \[mm\].
    pub residual: Option<f64>,
    /// Rotation matrix as exported, `Rot[0]` to `Rot[8]`.
    pub rotation: [Option<f64>; 9],
}
impl MessageType for QualisysBody {
    const SCHEMA: &'static str = "seastate.QualisysBody";
}

/// `seastate.DpGuidance`: reference model output (3 DOF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpGuidance {
    /// Sample time.
    pub timestamp: Time,
    /// η_d: desired position north, east \[m\] and heading \[rad\] in {n}.
    pub eta_d: [f64; 3],
    /// η̇_d: first time derivative of `eta_d` [m/s, m/s, rad/s].
    pub eta_d_dot: [f64; 3],
    /// η̈_d: second time derivative of `eta_d` [m/s², m/s², rad/s²].
    pub eta_d_ddot: [f64; 3],
}
impl MessageType for DpGuidance {
    const SCHEMA: &'static str = "seastate.DpGuidance";
}

/// `seastate.DpObserver`: observer estimate (3 DOF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpObserver {
    /// Sample time.
    pub timestamp: Time,
    /// η̂: estimated position north, east \[m\] and heading \[rad\] in {n}.
    pub eta_hat: [f64; 3],
    /// ν̂: estimated body velocities u, v [m/s] and r [rad/s] in {b}.
    pub nu_hat: [f64; 3],
    /// b̂: estimated slowly varying force bias in {n} [N, N, N·m].
    pub bias_hat: [f64; 3],
}
impl MessageType for DpObserver {
    const SCHEMA: &'static str = "seastate.DpObserver";
}

/// `seastate.DpThrust`: commanded and produced forces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpThrust {
    /// Sample time.
    pub timestamp: Time,
    /// Commanded generalised force in {b}, after saturation and rate limit: surge, sway \[N\]
    /// and yaw [N·m].
    pub tau_commanded: [f64; 3],
    /// Generalised force the thrusters produce in {b} [N, N, N·m].
    pub tau_actual: [f64; 3],
    /// Commanded thrust per thruster \[N\].
    pub thrust_commanded: Vec<f64>,
    /// Thrust per thruster after saturation, rate limit and thruster dynamics \[N\].
    pub thrust_actual: Vec<f64>,
}
impl MessageType for DpThrust {
    const SCHEMA: &'static str = "seastate.DpThrust";
}

/// Direction sector k ∈ 1..=12 of a relative wave direction β \[deg\]: sector k covers
/// [(k−1)·30 − 15, (k−1)·30 + 15), so sector 1 is centred on following sea (design notes).
pub fn sector_of(direction_deg: f64) -> u8 {
    let beta = (direction_deg + 15.0).rem_euclid(360.0);
    (beta / 30.0).floor() as u8 % 12 + 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::embedded_validator;
    use rand::{Rng, SeedableRng};

    fn check<T: MessageType>(m: &T) {
        let v = embedded_validator(T::SCHEMA).expect("schema embedded");
        let json = serde_json::to_vec(m).unwrap();
        v.check(&json)
            .unwrap_or_else(|e| panic!("{}: {e}\n{}", T::SCHEMA, String::from_utf8_lossy(&json)));
        let back: T = serde_json::from_slice(&json).unwrap();
        assert_eq!(
            serde_json::to_vec(&back).unwrap(),
            json,
            "{} round trip",
            T::SCHEMA
        );
    }

    #[test]
    fn every_message_type_satisfies_its_schema() {
        let t = Time::from_nanos(1_250_000_000);
        let v = Vector3::new(0.1, -0.2, 9.81);
        check(&PoseInFrame {
            timestamp: t,
            frame_id: "ned".into(),
            pose: Pose {
                position: v,
                orientation: Quaternion::from_euler_zyx(0.01, 0.02, 0.3),
            },
        });
        check(&Imu {
            timestamp: t,
            frame_id: "imu1".into(),
            angular_velocity: v,
            linear_acceleration: v,
        });
        check(&BodyAcceleration {
            timestamp: t,
            frame_id: "body".into(),
            linear: v,
            angular: v,
            angular_velocity: Some(v),
            method: "truth".into(),
        });
        check(&VesselMotion {
            timestamp: t,
            eta: [0.0; 6],
            nu: [1.0; 6],
            nu_dot: [2.0; 6],
        });
        check(&WaveElevation {
            timestamp: t,
            elevation: 0.02,
            north: Some(0.0),
            east: None,
        });
        check(&SeaState {
            timestamp: t,
            hs: 0.05,
            tp: 1.2,
            direction_deg: 359.0,
            sector: sector_of(359.0),
            kind: SeaKind::Irregular,
            spectrum: SpectrumLabel {
                name: "jonswap".into(),
                gamma: Some(3.3),
                components: Some(120),
                realisation: None,
                ..Default::default()
            },
            sea_state: Some(5),
            seed: Some(7),
            source: LabelSource::Simulation,
            valid_from: Time::default(),
            valid_to: t,
        });
        let system = |role: &str, dominant| WaveSystemLabel {
            role: role.into(),
            hs: 0.03,
            tp: 1.0,
            direction_deg: 150.0,
            name: "jonswap".into(),
            gamma: Some(3.3),
            spreading: Some(4.0),
            peak_density: 1e-4,
            dominant,
        };
        check(&SeaState {
            timestamp: t,
            hs: 0.05,
            tp: 1.2,
            direction_deg: 150.0,
            sector: sector_of(150.0),
            kind: SeaKind::Irregular,
            spectrum: SpectrumLabel {
                name: "two-peaked".into(),
                gamma: None,
                components: Some(400),
                realisation: Some("binned".into()),
                spreading: None,
                systems: vec![system("wind-sea", true), system("swell", false)],
            },
            sea_state: Some(3),
            seed: Some(7),
            source: LabelSource::Simulation,
            valid_from: Time::default(),
            valid_to: t,
        });
        let mut p = [0.0; 12];
        p[3] = 1.0;
        check(&SeaStateEstimate {
            timestamp: t,
            window_start: Time::default(),
            window_end: t,
            hs: 0.05,
            tp: 1.1,
            sector: 4,
            sector_probabilities: p,
            direction_deg: None,
            horizon_s: Some(1200.0),
            hs_log_std: Some(0.06),
            hs_interval_90: Some([0.045, 0.055]),
            tp_log_std: Some(0.02),
            tp_interval_90: Some([1.06, 1.14]),
            in_domain: Some(false),
            flags: vec!["looks-regular".into()],
            model: ModelId {
                name: "m".into(),
                sha256: "00".into(),
            },
        });
        check(&QualisysBody {
            timestamp: t,
            body: "CSAD".into(),
            frame: 12,
            tracked: false,
            position_mm: [None, Some(1.0), None],
            euler_deg: [None; 3],
            residual: None,
            rotation: [Some(1.0); 9],
        });
        check(&DpGuidance {
            timestamp: t,
            eta_d: [0.0; 3],
            eta_d_dot: [0.0; 3],
            eta_d_ddot: [0.0; 3],
        });
        check(&DpObserver {
            timestamp: t,
            eta_hat: [0.0; 3],
            nu_hat: [0.0; 3],
            bias_hat: [0.0; 3],
        });
        check(&DpThrust {
            timestamp: t,
            tau_commanded: [0.0; 3],
            tau_actual: [0.0; 3],
            thrust_commanded: vec![0.1; 6],
            thrust_actual: vec![0.1; 6],
        });
    }

    /// Doubles that exercise every branch of the number formatting: signed zeros, subnormals
    /// (of f64 and of f32), the extremes of both types, values that round to f32's limits or
    /// overflow it, integers, exponent boundaries of the shortest representation, non-finite.
    fn awkward_doubles() -> Vec<f64> {
        let mut v = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            9.81,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            1e-5,
            1e-6,
            1e-7,
            123456789.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            f64::from(f32::MIN_POSITIVE),
            f64::from(f32::MIN_POSITIVE) / 3.0,
            1e-45,
            1.4e-45,
            -1e-46,
            f64::from(f32::MAX),
            -f64::from(f32::MAX),
            3.5e38,
            1e39,
            f64::from(f32::EPSILON),
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..2000 {
            // Random bit patterns (every exponent) and random f32 bit patterns widened.
            v.push(f64::from_bits(rng.random()));
            v.push(f64::from(f32::from_bits(rng.random())));
            v.push(rng.random_range(-20.0..20.0));
        }
        v
    }

    fn encodes_like_serde_json<T: MessageType>(m: &T) {
        let mut fast = b"prefix".to_vec();
        m.write_json(&mut fast).unwrap();
        let reference = serde_json::to_vec(m).unwrap();
        assert_eq!(
            String::from_utf8_lossy(&fast[6..]),
            String::from_utf8_lossy(&reference),
            "{}",
            T::SCHEMA
        );
        assert_eq!(&fast[..6], b"prefix", "appends to what the buffer holds");
    }

    #[test]
    fn direct_json_encoding_is_serde_jsons_text() {
        let values = awkward_doubles();
        let frames = [
            "imu1",
            "",
            "a \"quoted\" \\ frame",
            "tab\there\nnew",
            "ünïcödé ✓",
            "\u{1}\u{1f}\u{7f}",
        ];
        let times = [
            Time::default(),
            Time::from_nanos(40_010_000_000),
            Time {
                sec: u32::MAX,
                nsec: 999_999_999,
            },
        ];
        for (k, w) in values.windows(4).enumerate() {
            let t = times[k % times.len()];
            let frame = frames[k % frames.len()].to_string();
            let v = Vector3::new(w[0], w[1], w[2]);
            let u = Vector3::new(w[3], w[0], w[1]);
            encodes_like_serde_json(&Imu {
                timestamp: t,
                frame_id: frame.clone(),
                angular_velocity: v,
                linear_acceleration: u,
            });
            encodes_like_serde_json(&BodyAcceleration {
                timestamp: t,
                frame_id: frame.clone(),
                linear: v,
                angular: u,
                angular_velocity: (k % 2 == 0).then_some(v),
                method: frames[(k + 1) % frames.len()].to_string(),
            });
            encodes_like_serde_json(&WaveElevation {
                timestamp: t,
                elevation: w[0],
                north: (k % 3 != 0).then_some(w[1]),
                east: (k % 4 != 1).then_some(w[2]),
            });
            encodes_like_serde_json(&PoseInFrame {
                timestamp: t,
                frame_id: frame,
                pose: Pose {
                    position: v,
                    orientation: Quaternion {
                        x: w[3],
                        y: w[2],
                        z: w[1],
                        w: w[0],
                    },
                },
            });
            encodes_like_serde_json(&VesselMotion {
                timestamp: t,
                eta: [w[0], w[1], w[2], w[3], w[0], w[1]],
                nu: [w[3], w[2], w[1], w[0], w[3], w[2]],
                nu_dot: [w[1], w[3], w[0], w[2], w[1], w[3]],
            });
        }
    }

    #[test]
    fn sectors_follow_the_design_convention() {
        // Sector 1 is centred on following sea (0 deg), sector 7 on head sea (180 deg).
        assert_eq!(sector_of(0.0), 1);
        assert_eq!(sector_of(14.999), 1);
        assert_eq!(sector_of(15.0), 2);
        assert_eq!(sector_of(345.0), 1);
        assert_eq!(sector_of(344.999), 12);
        assert_eq!(sector_of(90.0), 4);
        assert_eq!(sector_of(180.0), 7);
        assert_eq!(sector_of(-10.0), 1);
        for k in 1..=12u8 {
            assert_eq!(sector_of(f64::from(k - 1) * 30.0), k);
        }
    }

    #[test]
    fn time_round_trips_nanoseconds() {
        for ns in [0u64, 1, 999_999_999, 1_000_000_000, 40_010_000_000] {
            assert_eq!(Time::from_nanos(ns).nanos(), ns);
        }
        assert_eq!(seconds_to_nanos(0.01), 10_000_000);
    }

    #[test]
    fn quaternion_inverts_euler_angles() {
        let e = [0.1, -0.2, 2.5];
        let q = Quaternion::from_euler_zyx(e[0], e[1], e[2]);
        let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        assert!((n - 1.0).abs() < 1e-12);
        let back = q.to_euler_zyx();
        for i in 0..3 {
            assert!((back[i] - e[i]).abs() < 1e-12);
        }
    }
}
