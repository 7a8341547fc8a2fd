//! The render stage: images of terrains, deposits and (later) particles.

pub mod maps;
