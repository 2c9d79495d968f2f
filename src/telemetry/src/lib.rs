#![forbid(unsafe_code)]
//! gustrig-telemetry: the only crate that touches MCAP files.
//!
//! A session is one MCAP file with a fixed set of JSON channels (schemas in `schema.rs`), the
//! rig config, plan and DBC as attachments, and session metadata. The writer is meant to be
//! owned by one logger thread (`logger.rs`): `mcap::Writer` compresses in the caller's thread.

pub mod can_records;
pub mod columns;
pub mod foxglove_log;
pub mod live_tap;
pub mod logger;
pub mod messages;
pub mod reader;
pub mod recover;
mod scan;
pub mod schema;
pub mod signals;
pub mod utc;
pub mod wire;
pub mod writer;

pub use can_records::{
    CanFrameRecord, CanFramesRecord, HexData, RecordError, can_frames_json, decode_can,
};
pub use columns::{BLOCK_SCHEMA_NAME, Block, BlockError, Column, Encoding};
pub use live_tap::{LiveChannel, LiveTap};
pub use logger::{LogItem, Logger, LoggerHandle};
pub use messages::{
    MessageRef, SessionMessages, read_messages, read_messages_bytes, read_messages_where,
    visit_messages,
};
pub use reader::{
    ChannelInfo, SessionSummary, read_attachment, read_attachments, read_summary,
    read_summary_bytes,
};
pub use recover::{RecoverReport, recover, recover_bytes};
pub use schema::{
    FIRST_SCHEMA_VERSION, LOG_TIME_ORIGIN_KEY, SESSION_SCHEMA_VERSION, Topic, log_time_origin_of,
    schema_version_of,
};
pub use writer::{SessionInfo, SessionWriter, TelemetryError};
