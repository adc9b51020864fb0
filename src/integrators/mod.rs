//! Integrators: the reference path tracer and the render loop.
