//! The figure engine's errors, in the library's words; the CLI adds flag names.

use std::path::PathBuf;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum PlotError {
    /// The file name's extension picks no format we write.
    #[error("{path}: unknown figure format; name the file .png or .svg")]
    Format { path: PathBuf },
    /// The output's folder is missing; figures never create folders.
    #[error("cannot write {path}: the folder {folder} does not exist; create it first")]
    MissingFolder { path: PathBuf, folder: PathBuf },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A figure or Voronoi input that cannot be drawn as given. `place` says where
    /// (e.g. `panel 2 "STD vs N", series "V3"`), `message` what is wrong and how to fix it.
    #[error("{place}: {message}")]
    Input { place: String, message: String },
    /// A data table's column asked for that it does not have (the library's sweep tables).
    #[error("no column {column:?}; the columns are {columns}")]
    NoColumn { column: String, columns: String },
    /// The embedded font failed to load (a broken build, not bad input).
    #[error("the embedded font could not be loaded: {0}")]
    Font(String),
    /// The drawing library or the PNG encoder failed.
    #[error("drawing failed: {0}")]
    Draw(String),
}

impl PlotError {
    /// A [`PlotError::Write`] of `path`.
    pub fn write(path: &std::path::Path, source: std::io::Error) -> Self {
        PlotError::Write {
            path: path.into(),
            source,
        }
    }

    /// A [`PlotError::Input`] at `place`.
    pub fn input(place: impl Into<String>, message: impl Into<String>) -> Self {
        PlotError::Input {
            place: place.into(),
            message: message.into(),
        }
    }
}
