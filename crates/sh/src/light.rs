//! [`ShLight`]: band-limited RGB lighting, the one SH light type of the toolkit.
//!
//! A light is `n_bands` bands of RGB coefficients `L_i = ∫ L(ω) y_i(ω) dω`
//! (Sloan, Kautz, Snyder 2002, eq. 2) together with the [`Window`] applied to them.
//! `prt_envmap::project_sh` returns one unwindowed; [`ShLight::windowed`] applies a
//! window (SHEXP shades with [`Window::shexp_default`]).
//!
//! Storage is channel-major (`channel(c)[i]`) because every hot path works a channel at
//! a time: relighting is one dot product per channel, SHEXP multiplies one channel by a
//! visibility vector through the triple product, and rotation rotates one channel.
//! [`ShLight::rgb`] and [`ShLight::to_rgb`] give the per-coefficient RGB view.

use crate::{MAX_BANDS, MAX_COEFFS, ShRotation, Window, eval_basis, n_coeffs};

/// Band-limited RGB lighting: `n_bands` bands, `n_bands²` RGB coefficients, and the
/// window that was applied to them.
///
/// The unwindowed coefficients are kept too, so [`ShLight::windowed`] replaces the
/// window rather than compounding it: `l.windowed(a).windowed(b) == l.windowed(b)`.
#[derive(Clone, Debug, PartialEq)]
pub struct ShLight {
    n_bands: usize,
    window: Window,
    /// Unwindowed coefficients, channel-major.
    raw: [Vec<f32>; 3],
    /// `raw` with `window` applied (what every accessor returns).
    coeffs: [Vec<f32>; 3],
}

impl ShLight {
    /// An unwindowed light from per-coefficient RGB triples `rgb[i] = [r, g, b]`.
    ///
    /// # Panics
    /// If `rgb.len()` is not `n²` for some `n ≤ MAX_BANDS`.
    pub fn from_rgb(rgb: &[[f32; 3]]) -> Self {
        Self::from_channels(std::array::from_fn(|c| rgb.iter().map(|v| v[c]).collect()))
    }

    /// An unwindowed light from three channel vectors (`channels[c][i]`: channel `c` of
    /// coefficient `i`).
    ///
    /// # Panics
    /// If the three lengths differ or are not `n²` for some `n ≤ MAX_BANDS`.
    pub fn from_channels(channels: [Vec<f32>; 3]) -> Self {
        let len = channels[0].len();
        let n_bands = (len as f64).sqrt().round() as usize;
        assert!(
            n_coeffs(n_bands) == len && n_bands <= MAX_BANDS,
            "an SH light needs n² ≤ {MAX_COEFFS} coefficients, got {len}"
        );
        assert!(
            channels.iter().all(|c| c.len() == len),
            "the three channels of an SH light must have the same length"
        );
        ShLight {
            n_bands,
            window: Window::None,
            coeffs: channels.clone(),
            raw: channels,
        }
    }

    /// The zero light on `n_bands ≤ MAX_BANDS` bands.
    pub fn zero(n_bands: usize) -> Self {
        Self::from_channels(std::array::from_fn(|_| vec![0.0; n_coeffs(n_bands)]))
    }

    /// This light with `window` applied to its unwindowed coefficients (replacing any
    /// window applied before; [`Window::None`] gives the unwindowed light back).
    pub fn windowed(&self, window: Window) -> Self {
        let mut coeffs = self.raw.clone();
        for ch in &mut coeffs {
            window.apply(ch);
        }
        ShLight {
            n_bands: self.n_bands,
            window,
            raw: self.raw.clone(),
            coeffs,
        }
    }

    /// The first `n_bands` bands of this light (same window).
    ///
    /// # Panics
    /// If the light has fewer than `n_bands` bands.
    pub fn truncated(&self, n_bands: usize) -> Self {
        assert!(
            n_bands <= self.n_bands,
            "cannot truncate a {}-band light to {n_bands} bands",
            self.n_bands
        );
        let nc = n_coeffs(n_bands);
        let cut = |chs: &[Vec<f32>; 3]| -> [Vec<f32>; 3] {
            std::array::from_fn(|c| chs[c][..nc].to_vec())
        };
        ShLight {
            n_bands,
            window: self.window,
            raw: cut(&self.raw),
            coeffs: cut(&self.coeffs),
        }
    }

    /// Band count.
    #[inline]
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Coefficient count per channel: `n_bands²`.
    #[inline]
    pub fn n_coeffs(&self) -> usize {
        n_coeffs(self.n_bands)
    }

    /// The window applied to the coefficients ([`Window::None`] if unwindowed).
    #[inline]
    pub fn window(&self) -> Window {
        self.window
    }

    /// Channel `c` (0 red, 1 green, 2 blue) of the windowed coefficients, `n_bands²` long.
    #[inline]
    pub fn channel(&self, c: usize) -> &[f32] {
        &self.coeffs[c]
    }

    /// The three channels of the windowed coefficients.
    #[inline]
    pub fn channels(&self) -> &[Vec<f32>; 3] {
        &self.coeffs
    }

    /// The windowed RGB coefficient `i`.
    #[inline]
    pub fn rgb(&self, i: usize) -> [f32; 3] {
        std::array::from_fn(|c| self.coeffs[c][i])
    }

    /// The windowed coefficients as per-coefficient RGB triples.
    pub fn to_rgb(&self) -> Vec<[f32; 3]> {
        (0..self.n_coeffs()).map(|i| self.rgb(i)).collect()
    }

    /// Radiance of the (windowed) band-limited light in the unit direction `dir`:
    /// `Σ_i L_i y_i(dir)` per channel.
    pub fn eval(&self, dir: [f32; 3]) -> [f32; 3] {
        let mut y = [0.0f32; MAX_COEFFS];
        eval_basis(self.n_bands, dir, &mut y);
        let y = &y[..self.n_coeffs()];
        std::array::from_fn(|c| crate::dot(&self.coeffs[c], y))
    }

    /// Whether every coefficient is finite (a map with inf or NaN texels, or one whose
    /// sum overflows f32, projects to a light that is not).
    pub fn is_finite(&self) -> bool {
        self.raw
            .iter()
            .chain(&self.coeffs)
            .flatten()
            .all(|x| x.is_finite())
    }

    /// The light rotated by `rotation` (`L'(ω) = L(Rᵀω)`; see [`crate::rotate`]), with
    /// the same window (rotation commutes with band-wise windows).
    ///
    /// # Panics
    /// If `rotation` is not built for the light's band count.
    pub fn rotated(&self, rotation: &ShRotation) -> Self {
        assert!(
            rotation.n_bands() == self.n_bands,
            "rotation has {} bands, the light {}",
            rotation.n_bands(),
            self.n_bands
        );
        let rot = |chs: &[Vec<f32>; 3]| -> [Vec<f32>; 3] {
            std::array::from_fn(|c| {
                let mut out = vec![0.0; self.n_coeffs()];
                rotation.apply(&chs[c], &mut out);
                out
            })
        };
        ShLight {
            n_bands: self.n_bands,
            window: self.window,
            raw: rot(&self.raw),
            coeffs: rot(&self.coeffs),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SQRT_4PI;

    fn light(n_bands: usize) -> ShLight {
        let rgb: Vec<[f32; 3]> = (0..n_coeffs(n_bands))
            .map(|i| {
                let x = (i as f32 * 0.754_877_7).fract() - 0.5;
                [1.0 + x, 2.0 - x, 0.5 * x]
            })
            .collect();
        ShLight::from_rgb(&rgb)
    }

    #[test]
    fn rgb_and_channel_views_agree() {
        let l = light(3);
        assert_eq!(l.n_bands(), 3);
        assert_eq!(l.window(), Window::None);
        for i in 0..9 {
            for c in 0..3 {
                assert_eq!(l.rgb(i)[c], l.channel(c)[i]);
            }
        }
        assert_eq!(ShLight::from_rgb(&l.to_rgb()), l);
    }

    #[test]
    fn constant_light_evaluates_to_its_value_everywhere() {
        let mut rgb = vec![[0.0f32; 3]; 4];
        rgb[0] = [SQRT_4PI as f32, 2.0 * SQRT_4PI as f32, 0.0];
        let l = ShLight::from_rgb(&rgb);
        for d in [[0.0, 0.0, 1.0], [0.6, 0.0, -0.8], [0.0, -1.0, 0.0]] {
            let v = l.eval(d);
            assert!((v[0] - 1.0).abs() < 1e-6 && (v[1] - 2.0).abs() < 1e-6 && v[2] == 0.0);
        }
    }

    #[test]
    fn windowing_replaces_rather_than_compounds() {
        let l = light(4);
        let w = Window::shexp_default(4);
        let a = l.windowed(Window::Hanning { width: 3.0 }).windowed(w);
        assert_eq!(a, l.windowed(w));
        assert_eq!(a.window(), w);
        assert_eq!(a.windowed(Window::None), l);
        let weight = w.weight(2) as f32;
        assert_eq!(a.channel(1)[5], l.channel(1)[5] * weight);
        // DC is never windowed.
        assert_eq!(a.channel(0)[0], l.channel(0)[0]);
    }

    #[test]
    fn truncation_keeps_the_leading_bands_and_the_window() {
        let w = Window::shexp_default(4);
        let l = light(4).windowed(w);
        let t = l.truncated(2);
        assert_eq!((t.n_bands(), t.window()), (2, w));
        assert_eq!(t.channel(2), &l.channel(2)[..4]);
        assert_eq!(t.windowed(Window::None), light(4).truncated(2));
    }

    #[test]
    fn non_finite_coefficients_are_reported() {
        assert!(light(2).is_finite());
        let mut rgb = light(2).to_rgb();
        rgb[3][1] = f32::NAN;
        assert!(!ShLight::from_rgb(&rgb).is_finite());
        rgb[3][1] = f32::INFINITY;
        assert!(!ShLight::from_rgb(&rgb).windowed(Window::None).is_finite());
    }

    #[test]
    fn rotation_moves_the_light_as_eval_sees_it() {
        let l = light(3).windowed(Window::shexp_default(3));
        // +90° about z: x → y.
        let r = ShRotation::from_matrix(3, [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        let rl = l.rotated(&r);
        assert_eq!(rl.window(), l.window());
        let a = l.eval([1.0, 0.0, 0.0]);
        let b = rl.eval([0.0, 1.0, 0.0]);
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() < 1e-5, "{a:?} vs {b:?}");
        }
    }

    #[test]
    #[should_panic(expected = "n² ≤ 64")]
    fn non_square_coefficient_counts_are_refused() {
        ShLight::from_rgb(&[[0.0; 3]; 5]);
    }
}
