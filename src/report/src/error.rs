use std::path::PathBuf;

/// Why a report could not be made, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("reading {path}: {source}")]
    Read {
        path: PathBuf,
        source: Box<gustrig_session::ReadError>,
    },
    #[error("{path}: no {topic} messages: nothing to report")]
    NothingToReport { path: PathBuf, topic: &'static str },
    #[error("{path}: {message}")]
    Draw { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    ModelFit { path: PathBuf, message: String },
}
