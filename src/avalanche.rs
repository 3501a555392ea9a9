//! Avalanches: relaxation of the surface to the angle of repose — `Bouchaud` (DESIGN §2.5).
//!
//! Where `|∇h| > tan 34°` sand flows down the steepest descent until the surface is stable.
//!
//! Not implemented yet: this module is filled by the avalanche issue.
