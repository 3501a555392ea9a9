//! The separation bubble in the lee of a dune — `Separation` (DESIGN §2.1).
//!
//! From each brink a cubic streamline `s(x)` runs downwind to a reattachment point, matching
//! height and slope of the surface at both ends and never descending more steeply than 14°.
//! The envelope `h_sep = max(h, s)` is what the wind sees.
//!
//! Not implemented yet: this module is filled by the separation-bubble issue.
