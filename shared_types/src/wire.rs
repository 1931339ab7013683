//! The stack's messages off the host: one frame per message, as the zenoh bridges carry them
//! (`auv-stack bridge`).
//!
//! A frame is the message's own `#[repr(C)]` bytes, header and MAC included (so the receiver
//! authenticates exactly what the publisher signed), behind a 16-byte prefix:
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | magic `AUVZ` |
//! | 4..6 | [`WIRE_VERSION`] (little-endian) |
//! | 6..8 | topic code: index into [`BRIDGED_TOPICS`] |
//! | 8..16 | layout hash of the topic's payload type ([`layout_hash`]) |
//!
//! A peer built with another layout (a different stack version) is refused before anything
//! is decoded: its layout hash differs, and the error names the topic.

use std::mem::{MaybeUninit, align_of, size_of};

use crate::messages::{
    FleetState, FleetTick, LocalPath, Message, MissionProgress, ObstacleSnapshot, PathAck, Route,
    VehicleStates,
};

/// Bump when any bridged payload changes meaning without changing its size.
pub const WIRE_VERSION: u16 = 1;
const MAGIC: [u8; 4] = *b"AUVZ";
/// Bytes before the payload.
pub const PREFIX: usize = 16;

/// The topics a bridge can carry, in topic-code order (heartbeats stay on their host: each
/// side's supervisor watches its own processes): a vehicle's own ([`MISSION_TOPICS`]), then
/// its fleet's ([`FLEET_TOPICS`]).
pub const BRIDGED_TOPICS: [&str; 8] = [
    Route::TOPIC,
    LocalPath::TOPIC,
    PathAck::TOPIC,
    MissionProgress::TOPIC,
    ObstacleSnapshot::TOPIC,
    VehicleStates::TOPIC,
    FleetState::TOPIC,
    FleetTick::TOPIC,
];

/// What one vehicle's processes say to each other (and a shore station watches).
pub const MISSION_TOPICS: &[&str] = BRIDGED_TOPICS.split_at(6).0;

/// What a vehicle and its fleet's allocator say to each other (`fleet run`).
pub const FLEET_TOPICS: &[&str] = BRIDGED_TOPICS.split_at(6).1;

/// The topic's code on the wire.
pub fn topic_code(topic: &str) -> Option<u16> {
    BRIDGED_TOPICS
        .iter()
        .position(|t| *t == topic)
        .map(|i| i as u16)
}

/// What a frame's layout hash covers: the wire version, the topic, the payload type's name,
/// size and alignment. Two builds agree on it exactly when they agree on the bytes.
pub fn layout_hash<T: Message>(topic: &str) -> u64 {
    layout_hash_of(topic, T::NAME, size_of::<T>(), align_of::<T>())
}

fn layout_hash_of(topic: &str, name: &str, size: usize, align: usize) -> u64 {
    let text = format!("auv-wire {WIRE_VERSION} {topic} {name} {size} {align}");
    let digest = blake3::hash(text.as_bytes());
    u64::from_le_bytes(digest.as_bytes()[..8].try_into().unwrap_or([0; 8]))
}

/// Why a frame was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("frame of {len} bytes is shorter than its {PREFIX}-byte prefix")]
    Short { len: usize },
    #[error("not a stack frame (magic {found:02x?}, expected \"AUVZ\")")]
    Magic { found: [u8; 4] },
    #[error(
        "wire version {found}, this build speaks {WIRE_VERSION}: the peer runs another version of the stack"
    )]
    Version { found: u16 },
    #[error("unknown topic code {code}")]
    UnknownTopic { code: u16 },
    #[error("frame for topic {found} where {expected} was expected")]
    WrongTopic {
        found: &'static str,
        expected: &'static str,
    },
    #[error(
        "topic {topic}: the peer's payload layout {found:016x} differs from this build's {expected:016x} (another version of the stack); refused, not decoded"
    )]
    Layout {
        topic: &'static str,
        found: u64,
        expected: u64,
    },
    #[error("topic {topic}: {len} payload bytes, this build's {name} has {expected}")]
    Size {
        topic: &'static str,
        name: &'static str,
        len: usize,
        expected: usize,
    },
}

impl WireError {
    /// Counter name for `report.json` → `rejected`.
    pub fn kind(&self) -> &'static str {
        match self {
            WireError::Short { .. } | WireError::Magic { .. } => "not_a_frame",
            WireError::Version { .. } => "wire_version",
            WireError::UnknownTopic { .. } | WireError::WrongTopic { .. } => "wire_topic",
            WireError::Layout { .. } | WireError::Size { .. } => "layout_mismatch",
        }
    }
}

/// A frame's prefix, read without touching the payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHead {
    pub topic: &'static str,
    pub layout: u64,
}

/// Read and check a frame's prefix: magic, version, topic code.
pub fn frame_head(bytes: &[u8]) -> Result<FrameHead, WireError> {
    if bytes.len() < PREFIX {
        return Err(WireError::Short { len: bytes.len() });
    }
    let magic: [u8; 4] = bytes[0..4].try_into().unwrap_or([0; 4]);
    if magic != MAGIC {
        return Err(WireError::Magic { found: magic });
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != WIRE_VERSION {
        return Err(WireError::Version { found: version });
    }
    let code = u16::from_le_bytes([bytes[6], bytes[7]]);
    let topic = *BRIDGED_TOPICS
        .get(code as usize)
        .ok_or(WireError::UnknownTopic { code })?;
    let layout = u64::from_le_bytes(bytes[8..16].try_into().unwrap_or([0; 8]));
    Ok(FrameHead { topic, layout })
}

/// `msg` as a frame on `T`'s topic: prefix, then its bytes exactly as they are.
pub fn encode<T: Message>(msg: &T, out: &mut Vec<u8>) {
    let code = topic_code(T::TOPIC).unwrap_or(u16::MAX);
    out.clear();
    out.reserve(PREFIX + size_of::<T>());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&WIRE_VERSION.to_le_bytes());
    out.extend_from_slice(&code.to_le_bytes());
    out.extend_from_slice(&layout_hash::<T>(T::TOPIC).to_le_bytes());
    // SAFETY: T is Pod (repr(C) numbers and arrays): its bytes may be read as bytes.
    let bytes =
        unsafe { std::slice::from_raw_parts((msg as *const T).cast::<u8>(), size_of::<T>()) };
    out.extend_from_slice(bytes);
}

/// The message in a frame for `T`'s topic, copied out byte for byte (not yet authenticated
/// or validated: the receiver does that on the copy, as for a shared-memory sample).
pub fn decode<T: Message>(bytes: &[u8]) -> Result<T, WireError> {
    let head = frame_head(bytes)?;
    if head.topic != T::TOPIC {
        return Err(WireError::WrongTopic {
            found: head.topic,
            expected: T::TOPIC,
        });
    }
    let expected = layout_hash::<T>(T::TOPIC);
    if head.layout != expected {
        return Err(WireError::Layout {
            topic: T::TOPIC,
            found: head.layout,
            expected,
        });
    }
    let payload = &bytes[PREFIX..];
    if payload.len() != size_of::<T>() {
        return Err(WireError::Size {
            topic: T::TOPIC,
            name: T::NAME,
            len: payload.len(),
            expected: size_of::<T>(),
        });
    }
    let mut copy = MaybeUninit::<T>::uninit();
    // SAFETY: exactly size_of::<T>() bytes into a T's storage; T is Pod, so any bytes are a
    // valid T.
    let mut msg = unsafe {
        std::ptr::copy_nonoverlapping(
            payload.as_ptr(),
            copy.as_mut_ptr().cast::<u8>(),
            size_of::<T>(),
        );
        copy.assume_init()
    };
    // What no MAC covers is not taken from the network.
    crate::ipc::clear_unused(&mut msg);
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_survives_the_frame_byte_for_byte() {
        let mut ack = PathAck {
            snapshot_no: 42,
            path_id: 7,
            still_valid: 1,
            ..Default::default()
        };
        ack.header.seq = 9;
        ack.header.mac = [0xab; 32];
        let mut frame = Vec::new();
        encode(&ack, &mut frame);
        assert_eq!(frame.len(), PREFIX + size_of::<PathAck>());
        assert_eq!(frame_head(&frame).unwrap().topic, "path_ack");
        assert_eq!(decode::<PathAck>(&frame).unwrap(), ack);
    }

    #[test]
    fn another_layout_is_refused_naming_the_topic() {
        let mut frame = Vec::new();
        encode(&Route::default(), &mut frame);
        frame[8] ^= 1;
        let e = decode::<Route>(&frame).unwrap_err();
        assert_eq!(e.kind(), "layout_mismatch");
        assert!(e.to_string().contains("topic route"), "{e}");
        // A frame of one topic is never decoded as another, nor a truncated one at all.
        encode(&PathAck::default(), &mut frame);
        assert!(matches!(
            decode::<Route>(&frame),
            Err(WireError::WrongTopic { .. })
        ));
        frame.truncate(PREFIX + 3);
        assert!(matches!(
            decode::<PathAck>(&frame),
            Err(WireError::Size { .. })
        ));
        assert!(matches!(
            frame_head(b"AUVZ\x09\x00"),
            Err(WireError::Short { .. })
        ));
        let mut other = Vec::new();
        encode(&PathAck::default(), &mut other);
        other[4] = 9;
        assert_eq!(frame_head(&other).unwrap_err().kind(), "wire_version");
    }

    #[test]
    fn every_bridged_topic_has_its_own_layout_hash() {
        let hashes = [
            layout_hash::<Route>(Route::TOPIC),
            layout_hash::<LocalPath>(LocalPath::TOPIC),
            layout_hash::<PathAck>(PathAck::TOPIC),
            layout_hash::<MissionProgress>(MissionProgress::TOPIC),
            layout_hash::<ObstacleSnapshot>(ObstacleSnapshot::TOPIC),
            layout_hash::<VehicleStates>(VehicleStates::TOPIC),
            layout_hash::<FleetState>(FleetState::TOPIC),
            layout_hash::<FleetTick>(FleetTick::TOPIC),
        ];
        for (i, a) in hashes.iter().enumerate() {
            for b in &hashes[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }

    /// A build whose payload type differs only in size or alignment (a field added, a type
    /// widened) does not share a hash with this one, so its frames are refused.
    #[test]
    fn a_change_of_size_or_alignment_changes_the_layout_hash() {
        let (size, align) = (size_of::<Route>(), align_of::<Route>());
        let this = layout_hash::<Route>(Route::TOPIC);
        assert_eq!(this, layout_hash_of(Route::TOPIC, Route::NAME, size, align));
        for (s, a) in [
            (size + 8, align),
            (size - 8, align),
            (size, align * 2),
            (size, 4),
        ] {
            assert_ne!(
                this,
                layout_hash_of(Route::TOPIC, Route::NAME, s, a),
                "{s} {a}"
            );
        }
        // The type's name counts too (two types of one size on one topic).
        assert_ne!(this, layout_hash_of(Route::TOPIC, "LocalPath", size, align));
    }
}
