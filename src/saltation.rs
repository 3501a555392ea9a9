//! Steady two-dimensional saltation transport with a saturation length — `Steady2D`
//! (DESIGN §2.3).
//!
//! ```text
//! div(ρ u) = Γ,   Γ = (ρ/Ts)(1 − ρ/ρs) · [Θ(h) if ρ < ρs, else 1],   q = ρ u
//! ```
//!
//! Not implemented yet: this module is filled by the saltation issue.
