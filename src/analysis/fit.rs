//! The scaling law of the paper's eq. 7, `σ_t^p/σ_c = A I_n^β + B`, fitted by nonlinear least squares,
//! and the choice of `α` (in `I_n = √((σ_i + α σ_v)/σ_c)`) that collapses the impacts best.
//!
//! The fit is Levenberg–Marquardt on the three parameters (A, β, B) with the analytic Jacobian
//! `∂/∂A = I^β`, `∂/∂β = A I^β ln I`, `∂/∂B = 1`, started from the best of a scan over β in which (A, B)
//! is the linear least-squares solution (so no starting guess is asked of the user). Standard errors
//! come from the covariance `s² (JᵀJ)⁻¹` at the optimum, `s² = SSR/(n − 3)`. Three parameters do not
//! justify a solver crate (the one on crates.io pins an older nalgebra than the engine's).
//!
//! Paper (Vo 2021, eq. 7, α = 0.113): A = 3.1, β = 1.05, B = 0.115, R² = 0.9756.

use nalgebra::{Matrix3, Vector3};

/// The paper's values of eq. 7, for comparison.
pub const PAPER: Eq7 = Eq7 {
    a: 3.1,
    beta: 1.05,
    b: 0.115,
};

/// The paper's α.
pub const PAPER_ALPHA: f64 = 0.113;

/// The parameters of eq. 7.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eq7 {
    /// Prefactor A.
    pub a: f64,
    /// Exponent β.
    pub beta: f64,
    /// Offset B (the quasi-static strength).
    pub b: f64,
}

impl Eq7 {
    /// `A I^β + B`.
    pub fn eval(&self, i_n: f64) -> f64 {
        self.a * i_n.powf(self.beta) + self.b
    }
}

/// A fit of eq. 7 to `n` points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    /// The fitted parameters.
    pub params: Eq7,
    /// Their standard errors (NaN with fewer than four points).
    pub std_err: Eq7,
    /// `R² = 1 − SSR/SST`.
    pub r2: f64,
    /// Points fitted.
    pub n: usize,
}

/// Why there is no fit.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Eq. 7 has three parameters.
    #[error("eq. 7 has three parameters: {0} impact(s) cannot fix them; run at least 3")]
    TooFewPoints(usize),
    /// `I_n` must be positive (its logarithm enters the Jacobian).
    #[error("I_n = {0} at point {1}: the fit needs I_n > 0 and finite")]
    BadInertialNumber(f64, usize),
    /// A strength that is not finite.
    #[error("strength = {0} at point {1} is not finite")]
    BadStrength(f64, usize),
    /// Every `I_n` is the same: β is not determined.
    #[error("every impact has the same I_n = {0}: vary v0, σ_c or η to fit eq. 7")]
    Degenerate(f64),
}

fn check(points: &[(f64, f64)]) -> Result<(), FitError> {
    if points.len() < 3 {
        return Err(FitError::TooFewPoints(points.len()));
    }
    for (k, &(x, y)) in points.iter().enumerate() {
        if !(x.is_finite() && x > 0.0) {
            return Err(FitError::BadInertialNumber(x, k));
        }
        if !y.is_finite() {
            return Err(FitError::BadStrength(y, k));
        }
    }
    let x0 = points[0].0;
    if points.iter().all(|&(x, _)| (x - x0).abs() <= 1e-12 * x0) {
        return Err(FitError::Degenerate(x0));
    }
    Ok(())
}

fn ssr(points: &[(f64, f64)], p: &Eq7) -> f64 {
    points.iter().map(|&(x, y)| (y - p.eval(x)).powi(2)).sum()
}

/// (A, B) of the linear least squares at fixed β.
fn linear_at(points: &[(f64, f64)], beta: f64) -> Eq7 {
    let n = points.len() as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for &(x, y) in points {
        let u = x.powf(beta);
        sx += u;
        sy += y;
        sxx += u * u;
        sxy += u * y;
    }
    let det = n * sxx - sx * sx;
    let a = if det.abs() > 0.0 {
        (n * sxy - sx * sy) / det
    } else {
        0.0
    };
    Eq7 {
        a,
        beta,
        b: (sy - a * sx) / n,
    }
}

/// `JᵀJ` and `Jᵀr` at `p` (residual `r = y − f`).
fn normal_equations(points: &[(f64, f64)], p: &Eq7) -> (Matrix3<f64>, Vector3<f64>) {
    let mut jtj = Matrix3::zeros();
    let mut jtr = Vector3::zeros();
    for &(x, y) in points {
        let u = x.powf(p.beta);
        let j = Vector3::new(u, p.a * u * x.ln(), 1.0);
        jtj += j * j.transpose();
        jtr += j * (y - (p.a * u + p.b));
    }
    (jtj, jtr)
}

/// Fits eq. 7 to `(I_n, σ_t^p/σ_c)` points.
pub fn fit(points: &[(f64, f64)]) -> Result<Fit, FitError> {
    check(points)?;
    // Start: the best linear fit over a scan of β in [0.05, 4].
    let mut p = (1..=80)
        .map(|k| linear_at(points, 0.05 * k as f64))
        .min_by(|a, b| ssr(points, a).total_cmp(&ssr(points, b)))
        .expect("a non-empty scan");
    let mut cost = ssr(points, &p);
    let mut lambda = 1e-3;
    for _ in 0..500 {
        let (jtj, jtr) = normal_equations(points, &p);
        let mut improved = false;
        while lambda < 1e12 {
            let damped = jtj + Matrix3::from_diagonal(&jtj.diagonal()) * lambda;
            let Some(step) = damped.lu().solve(&jtr) else {
                lambda *= 10.0;
                continue;
            };
            let trial = Eq7 {
                a: p.a + step[0],
                beta: p.beta + step[1],
                b: p.b + step[2],
            };
            let c = ssr(points, &trial);
            if c.is_finite() && c < cost {
                let converged = cost - c <= 1e-15 * cost.max(f64::MIN_POSITIVE);
                p = trial;
                cost = c;
                lambda = (lambda / 10.0).max(1e-12);
                improved = !converged;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let n = points.len();
    let mean = points.iter().map(|&(_, y)| y).sum::<f64>() / n as f64;
    let sst: f64 = points.iter().map(|&(_, y)| (y - mean).powi(2)).sum();
    let (jtj, _) = normal_equations(points, &p);
    let std_err = match (n > 3).then(|| jtj.try_inverse()).flatten() {
        Some(cov) => {
            let s2 = cost / (n - 3) as f64;
            Eq7 {
                a: (s2 * cov[(0, 0)]).sqrt(),
                beta: (s2 * cov[(1, 1)]).sqrt(),
                b: (s2 * cov[(2, 2)]).sqrt(),
            }
        }
        None => Eq7 {
            a: f64::NAN,
            beta: f64::NAN,
            b: f64::NAN,
        },
    };
    Ok(Fit {
        params: p,
        std_err,
        r2: if sst > 0.0 { 1.0 - cost / sst } else { 1.0 },
        n,
    })
}

/// What an impact contributes to the choice of α: `I_n(α) = √((σ_i + α σ_v)/σ_c)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollapsePoint {
    /// `σ_i` \[Pa\].
    pub sigma_i_pa: f64,
    /// `σ_v` \[Pa\].
    pub sigma_v_pa: f64,
    /// `σ_c` \[Pa\].
    pub sigma_c_pa: f64,
    /// `σ_t^p/σ_c`.
    pub strength: f64,
}

/// `I_n` at `alpha`.
pub fn inertial_number(p: &CollapsePoint, alpha: f64) -> f64 {
    ((p.sigma_i_pa + alpha * p.sigma_v_pa) / p.sigma_c_pa).sqrt()
}

/// The fit of eq. 7 at one α.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollapseAt {
    /// α.
    pub alpha: f64,
    /// The fit with `I_n(α)`.
    pub fit: Fit,
}

/// The α grid of the collapse scan: `ALPHA_SCAN_POINTS` values spaced evenly in log from
/// `ALPHA_SCAN_MIN` to `ALPHA_SCAN_MAX`.
pub const ALPHA_SCAN_MIN: f64 = 1e-3;
/// Upper end of the α scan.
pub const ALPHA_SCAN_MAX: f64 = 1e2;
/// Points of the α scan.
pub const ALPHA_SCAN_POINTS: usize = 51;

/// Eq. 7 fitted at every α of the scan; the collapse quality is each fit's R².
pub fn collapse_scan(points: &[CollapsePoint]) -> Result<Vec<CollapseAt>, FitError> {
    let span = (ALPHA_SCAN_MAX / ALPHA_SCAN_MIN).ln();
    (0..ALPHA_SCAN_POINTS)
        .map(|k| {
            fit_at(
                points,
                ALPHA_SCAN_MIN * (span * k as f64 / (ALPHA_SCAN_POINTS - 1) as f64).exp(),
            )
        })
        .collect()
}

/// Eq. 7 fitted with `I_n(alpha)`.
pub fn fit_at(points: &[CollapsePoint], alpha: f64) -> Result<CollapseAt, FitError> {
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (inertial_number(p, alpha), p.strength))
        .collect();
    Ok(CollapseAt {
        alpha,
        fit: fit(&xy)?,
    })
}

/// The best collapse of the α scan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BestCollapse {
    /// The fit at the best α.
    pub at: CollapseAt,
    /// The best α of the grid is its first or last value: the collapse might improve beyond the scan,
    /// and α is not identified by these runs (for example when η is not varied).
    pub on_scan_edge: bool,
}

/// The α of the scan with the best collapse (highest R²), refined by golden-section search between
/// its neighbours on the grid (in log α).
pub fn best_alpha(points: &[CollapsePoint], scan: &[CollapseAt]) -> Result<BestCollapse, FitError> {
    let k = (0..scan.len())
        .max_by(|&i, &j| scan[i].fit.r2.total_cmp(&scan[j].fit.r2))
        .ok_or(FitError::TooFewPoints(0))?;
    let on_scan_edge = k == 0 || k + 1 == scan.len();
    let at = |log_alpha: f64| fit_at(points, log_alpha.exp());
    let (mut lo, mut hi) = (
        scan[k.saturating_sub(1)].alpha.ln(),
        scan[(k + 1).min(scan.len() - 1)].alpha.ln(),
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..40 {
        let (m1, m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if at(m1)?.fit.r2 >= at(m2)?.fit.r2 {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let refined = at(0.5 * (lo + hi))?;
    Ok(BestCollapse {
        at: if refined.fit.r2 >= scan[k].fit.r2 {
            refined
        } else {
            scan[k]
        },
        on_scan_edge,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on `A I^β + B` with a deterministic ±`noise` relative scatter.
    fn synthetic(p: Eq7, noise: f64) -> Vec<(f64, f64)> {
        (0..40)
            .map(|k| {
                let x = 0.05 * 1.12f64.powi(k);
                let wiggle = noise * ((k * 7919 % 13) as f64 / 6.0 - 1.0);
                (x, p.eval(x) * (1.0 + wiggle))
            })
            .collect()
    }

    #[test]
    fn the_papers_law_is_recovered_from_its_own_points_within_one_percent() {
        for truth in [
            PAPER,
            Eq7 {
                a: 0.8,
                beta: 0.5,
                b: 1.2,
            },
            Eq7 {
                a: 5.0,
                beta: 2.0,
                b: 0.0,
            },
        ] {
            // Exact points: every parameter within 1 % (in fact to rounding).
            let f = fit(&synthetic(truth, 0.0)).unwrap();
            let rel = |got: f64, want: f64| (got - want).abs() / want.abs().max(0.1);
            assert!(rel(f.params.a, truth.a) < 1e-6, "{truth:?}: {f:?}");
            assert!(rel(f.params.beta, truth.beta) < 1e-6, "{truth:?}: {f:?}");
            assert!(rel(f.params.b, truth.b) < 1e-6, "{truth:?}: {f:?}");
            assert!(f.r2 > 1.0 - 1e-12 && f.std_err.a < 1e-6, "{f:?}");
            // ±1 % scatter: each parameter within three of its reported standard errors.
            let f = fit(&synthetic(truth, 0.01)).unwrap();
            for (got, want, se) in [
                (f.params.a, truth.a, f.std_err.a),
                (f.params.beta, truth.beta, f.std_err.beta),
                (f.params.b, truth.b, f.std_err.b),
            ] {
                assert!(
                    se > 0.0 && (got - want).abs() < 3.0 * se,
                    "{truth:?}: {f:?}"
                );
            }
            assert!(f.r2 > 0.999, "{f:?}");
        }
    }

    #[test]
    fn the_standard_errors_match_the_scatter_of_repeated_noisy_fits() {
        // Different noise patterns around the paper's law: the spread of the fitted β over the
        // patterns is of the order of the standard error each fit reports.
        let fits: Vec<Fit> = (1..=12)
            .map(|seed| {
                let pts: Vec<(f64, f64)> = (0..30)
                    .map(|k| {
                        let x = 0.1 * 1.1f64.powi(k);
                        let u = ((k as u64 + 1) * 2654435761 * seed % 1000) as f64 / 1000.0;
                        (x, PAPER.eval(x) + 0.05 * (u - 0.5))
                    })
                    .collect();
                fit(&pts).unwrap()
            })
            .collect();
        let mean = fits.iter().map(|f| f.params.beta).sum::<f64>() / 12.0;
        let spread = (fits
            .iter()
            .map(|f| (f.params.beta - mean).powi(2))
            .sum::<f64>()
            / 11.0)
            .sqrt();
        let reported = fits.iter().map(|f| f.std_err.beta).sum::<f64>() / 12.0;
        assert!(
            spread > reported / 4.0 && spread < reported * 4.0,
            "spread {spread}, reported {reported}"
        );
    }

    #[test]
    fn bad_points_are_refused_with_the_reason() {
        assert_eq!(
            fit(&[(1.0, 1.0), (2.0, 2.0)]),
            Err(FitError::TooFewPoints(2))
        );
        assert_eq!(
            fit(&[(1.0, 1.0), (0.0, 2.0), (3.0, 3.0)]),
            Err(FitError::BadInertialNumber(0.0, 1))
        );
        assert_eq!(
            fit(&[(1.0, 1.0), (1.0, 2.0), (1.0, 3.0)]),
            Err(FitError::Degenerate(1.0))
        );
        assert!(matches!(
            fit(&[(1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)]),
            Err(FitError::BadStrength(_, 0))
        ));
    }

    #[test]
    fn the_collapse_is_best_at_the_alpha_that_made_the_data() {
        // Strengths made with α = 0.5 from scattered σ_i, σ_v: the scan's best α is near 0.5 and the
        // fit there is the law that made them.
        let alpha_true = 0.5;
        let points: Vec<CollapsePoint> = (0..36)
            .map(|k| {
                let sigma_i = 10.0 * 1.3f64.powi(k % 9);
                let sigma_v = 5.0 * 1.7f64.powi(k / 9 * 2 + k % 3);
                let mut p = CollapsePoint {
                    sigma_i_pa: sigma_i,
                    sigma_v_pa: sigma_v,
                    sigma_c_pa: 1000.0,
                    strength: 0.0,
                };
                p.strength = PAPER.eval(inertial_number(&p, alpha_true));
                p
            })
            .collect();
        let scan = collapse_scan(&points).unwrap();
        assert_eq!(scan.len(), ALPHA_SCAN_POINTS);
        let best = best_alpha(&points, &scan).unwrap();
        assert!(!best.on_scan_edge, "{best:?}");
        let best = best.at;
        assert!((best.alpha / alpha_true - 1.0).abs() < 0.01, "{best:?}");
        assert!(
            (best.fit.params.beta / PAPER.beta - 1.0).abs() < 0.01,
            "{best:?}"
        );
        assert!(best.fit.r2 > 0.99999, "{best:?}");
        let far = scan.iter().find(|c| c.alpha > 50.0).unwrap();
        assert!(far.fit.r2 < best.fit.r2, "{far:?}");
    }

    #[test]
    fn a_best_alpha_at_the_end_of_the_scan_is_flagged() {
        // σ_v = 0 everywhere except one run that only a large α can bring onto the law: the best α is the
        // scan's largest, and the result says so.
        let mut points: Vec<CollapsePoint> = (0..12)
            .map(|k| {
                let mut p = CollapsePoint {
                    sigma_i_pa: 10.0 * 1.5f64.powi(k),
                    sigma_v_pa: 0.0,
                    sigma_c_pa: 1000.0,
                    strength: 0.0,
                };
                p.strength = PAPER.eval(inertial_number(&p, 1.0));
                p
            })
            .collect();
        let mut odd = points[0];
        odd.sigma_v_pa = 1.0;
        odd.strength = PAPER.eval(((odd.sigma_i_pa + 1e4) / odd.sigma_c_pa).sqrt());
        points.push(odd);
        let scan = collapse_scan(&points).unwrap();
        let best = best_alpha(&points, &scan).unwrap();
        assert!(best.on_scan_edge, "{best:?}");
        assert!(best.at.alpha > 0.5 * ALPHA_SCAN_MAX, "{best:?}");
    }
}
