//! Vicon Tracker's "UDP Object Stream" (protocols.md §2.6; no official byte-level spec, the
//! layout three independent implementations agree on). Little-endian, packed:
//!
//! ```text
//! u32 FrameNumber, u8 ItemsInBlock, then per item:
//!   u8 ItemID (0 = object), u16 ItemDataSize (72 for an object),
//!   char ItemName[24] (NUL-padded), f64 TransX, TransY, TransZ [mm], f64 RotX, RotY, RotZ [rad]
//! ```
//! Items of other types are skipped by their size. Tracker streams Z-up; the Euler angles are
//! taken as R = Rx·Ry·Rz ([`Quaternion::from_euler_xyz`]). Validate that on the rig against a
//! known orientation before using the yaw for control.

use super::{Pose2, Quaternion, UpAxis};
use crate::error::{Error, Result};
use crate::units;
use crate::wire::Reader;

/// The item ID of a tracked object.
pub const ITEM_OBJECT: u8 = 0;
/// The data size of an object item \[bytes\].
pub const OBJECT_DATA_LEN: usize = 72;
/// The usual destination port of the stream (set in Tracker).
pub const DEFAULT_PORT: u16 = 51001;

/// One tracked object.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// The object's name in Tracker.
    pub name: String,
    /// Position (x, y, z) in Tracker's axes \[mm\].
    pub position_mm: [f64; 3],
    /// Euler angles (x, y, z) \[rad\].
    pub rotation: [f64; 3],
}

impl Object {
    /// The world-frame pose, with the stream's up axis `up` (Tracker's is [`UpAxis::ZUp`]);
    /// `None` if a value is not finite.
    #[must_use]
    pub fn pose(&self, up: UpAxis) -> Option<Pose2> {
        let [rx, ry, rz] = self.rotation;
        let q = Quaternion::from_euler_xyz(rx, ry, rz);
        let pose = up.pose(self.position_mm.map(units::mm_to_m), &q);
        (pose.x.is_finite() && pose.y.is_finite() && pose.yaw.is_finite()).then_some(pose)
    }
}

/// One datagram of the object stream.
#[derive(Debug, Clone, PartialEq)]
pub struct Packet {
    /// Tracker's frame number.
    pub frame_number: u32,
    /// The objects of the datagram, in order.
    pub objects: Vec<Object>,
}

impl Packet {
    /// The object named `name`, if the datagram has it.
    #[must_use]
    pub fn object(&self, name: &str) -> Option<&Object> {
        self.objects.iter().find(|o| o.name == name)
    }
}

/// Parses one datagram. Bytes after the last item are ignored (Tracker may pad).
///
/// # Errors
/// [`Error::Truncated`] when an item does not fit, [`Error::Malformed`] for an object item
/// whose size is not [`OBJECT_DATA_LEN`].
pub fn parse(datagram: &[u8]) -> Result<Packet> {
    let mut r = Reader::new(datagram);
    let frame_number = r.u32_le("frame number")?;
    let items = r.u8("item count")?;
    let mut objects = Vec::with_capacity(usize::from(items));
    for _ in 0..items {
        let item_id = r.u8("item header")?;
        let offset = r.position();
        let size = usize::from(r.u16_le("item header")?);
        let mut data = Reader::new(r.bytes(size, "item data")?);
        if item_id != ITEM_OBJECT {
            continue;
        }
        if size != OBJECT_DATA_LEN {
            return Err(Error::Malformed {
                what: "object item size",
                offset,
                reason: format!("{size} bytes, expected {OBJECT_DATA_LEN}"),
            });
        }
        let name = data.bytes(24, "object name")?;
        let name = String::from_utf8_lossy(name.split(|&b| b == 0).next().unwrap_or_default())
            .into_owned();
        let mut v = [0.0; 6];
        for x in &mut v {
            *x = data.f64_le("object pose")?;
        }
        objects.push(Object {
            name,
            position_mm: [v[0], v[1], v[2]],
            rotation: [v[3], v[4], v[5]],
        });
    }
    Ok(Packet {
        frame_number,
        objects,
    })
}

/// Length of an object's name field \[bytes\].
const NAME_LEN: usize = 24;

/// Encodes one datagram of the object stream: the frame number, the item count and one object
/// item per [`Object`] (item ID [`ITEM_OBJECT`], [`OBJECT_DATA_LEN`] bytes), as Tracker sends
/// it. [`parse`] reads it back equal.
///
/// # Errors
/// [`Error::InvalidCommand`] for more than 255 objects, or a name that is empty, longer than
/// 24 bytes (UTF-8) or contains a NUL.
pub fn encode(packet: &Packet) -> Result<Vec<u8>> {
    let items = u8::try_from(packet.objects.len()).map_err(|_| Error::InvalidCommand {
        name: "objects",
        value: packet.objects.len() as f64,
        reason: "a datagram carries at most 255 items",
    })?;
    let mut d = Vec::with_capacity(5 + packet.objects.len() * (3 + OBJECT_DATA_LEN));
    d.extend(packet.frame_number.to_le_bytes());
    d.push(items);
    for o in &packet.objects {
        let name = o.name.as_bytes();
        if name.is_empty() || name.len() > NAME_LEN || name.contains(&0) {
            return Err(Error::InvalidCommand {
                name: "object name",
                value: name.len() as f64,
                reason: "must be 1 to 24 bytes (UTF-8) without NUL",
            });
        }
        d.push(ITEM_OBJECT);
        d.extend((OBJECT_DATA_LEN as u16).to_le_bytes());
        let mut field = [0u8; NAME_LEN];
        field[..name.len()].copy_from_slice(name);
        d.extend(field);
        for v in o.position_mm.iter().chain(&o.rotation) {
            d.extend(v.to_le_bytes());
        }
    }
    Ok(d)
}
