//! Wind shear stress over the surface and its separation bubble — `WengFourier` (DESIGN §2.2).
//!
//! The first-order Weng et al. (1991) / Kroy et al. (2002) perturbation of the shear stress,
//! computed in Fourier space on the separation envelope `h_sep`:
//!
//! ```text
//! τ̂x(k) = ĥ(k) · kx²/|k| · 2/U(l)² · [1 + (2 ln(L|kx|) + 4γE + 1 + i sign(kx) π) / ln(l/z0)]
//! τ̂y(k) = ĥ(k) · kx ky/|k| · 2/U(l)²
//! τx = τ0 (1 + τx'),  τy = τ0 τy',  τ0 = ρair u*²
//! ```
//!
//! Not implemented yet: this module is filled by the shear-stress issue.
