//! Embree: bindings and a safe API. No RTC type leaves this module.
