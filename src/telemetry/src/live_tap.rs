//! A live copy of what the session writer logs, for a viewer beside the file (the binary's
//! Foxglove server). The writer offers each channel once and then every message it wrote, in
//! the file's order, with the file's log time; the tap must never block (a viewer that falls
//! behind loses its own backlog, never the file's messages).

use crate::schema::Topic;

/// One channel as the file declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveChannel {
    pub topic: Topic,
    /// `protobuf` or `json`.
    pub message_encoding: &'static str,
    pub schema_name: String,
    /// `protobuf` (a FileDescriptorSet) or `jsonschema`.
    pub schema_encoding: &'static str,
    pub schema_data: Vec<u8>,
}

pub trait LiveTap: Send + std::fmt::Debug {
    /// Called once per channel, before any message.
    fn advertise(&mut self, channel: &LiveChannel);
    /// A message just written to the file at `log_time_unix_ns`.
    fn publish(&mut self, topic: Topic, log_time_unix_ns: u64, data: &[u8]);
}
