//! `restir info`: a human-readable summary of a loaded scene.
