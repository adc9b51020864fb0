//! The film: per-pixel accumulation, AOVs, EXR and PNG output.
