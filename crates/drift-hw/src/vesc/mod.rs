//! The VESC serial protocol, sans-IO: framing ([`packet`]) and commands and replies
//! ([`command`]). A transport writes [`Command::encode_frame`]'s bytes and feeds what it reads
//! to a [`Decoder`], then decodes each payload with [`Reply::decode`].

pub mod command;
pub mod packet;

pub use command::{
    Command, Dialect, FwVersion, ImuData, Reply, Values, ValuesLayout, ValuesStatus, fault_name,
};
pub use packet::{Decoder, DecoderStats, crc16, encode, encode_into};
