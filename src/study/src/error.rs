use std::path::PathBuf;

/// Why a study's files could not be written, read or joined; each names the file or the
/// argument and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("{what} {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{what}: {source}")]
    Json {
        what: String,
        source: serde_json::Error,
    },
    #[error("{0}")]
    Invalid(String),
    #[error("{path}: {source}")]
    Figure {
        path: PathBuf,
        source: gustrig_report::ReportError,
    },
}

impl StudyError {
    pub(crate) fn writing(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            what: "writing",
            path: path.to_path_buf(),
            source,
        }
    }
}

/// `return Err(StudyError::Invalid(format!(...)))`: the checks read as the rules they are.
macro_rules! invalid {
    ($($t:tt)*) => {
        return Err($crate::StudyError::Invalid(format!($($t)*)))
    };
}
pub(crate) use invalid;
