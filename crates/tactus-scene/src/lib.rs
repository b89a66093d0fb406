//! TOML scene files -> tactus-core descriptions. (Being written.)
pub mod mesh;
