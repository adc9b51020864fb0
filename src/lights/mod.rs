//! Lights: emissive triangles and punctual lights, and light samplers.
