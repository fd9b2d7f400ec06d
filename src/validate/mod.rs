//! Verification cases: the engine against closed-form answers (`agglo validate`, and the same cases as
//! integration tests). Each case builds a small scene, runs the real engine and compares one measured number
//! with its closed form. Pure functions: no I/O, no printing; the CLI formats the results.
//!
//! To add a case: a function returning `Vec<CaseResult>` in the file of its group, and a line in [`CASES`].

use serde::Serialize;

pub mod benchmarks;
pub mod capillary;
pub mod collision;
pub mod convergence;
pub mod determinism;
pub mod energy;
pub mod free_fall;
pub mod friction;
pub mod lubrication;
pub mod scenes;
pub mod stability;
pub mod wet;

/// How a tolerance is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tolerance {
    /// `|measured − expected| ≤ tolerance × |expected|`.
    Relative,
    /// `|measured − expected| ≤ tolerance`.
    Absolute,
    /// `measured ≥ expected − tolerance` (a lower bound, e.g. an order of convergence).
    AtLeast,
}

/// One measured number against its closed form.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CaseResult {
    /// Stable identifier, e.g. `restitution_sphere_sphere_0.6_1.2mm`.
    pub name: String,
    /// What was measured, how, and which closed form it is compared with.
    pub description: String,
    /// Unit of `measured` and `expected` (`"1"` for dimensionless).
    pub unit: &'static str,
    /// The engine's value.
    pub measured: f64,
    /// The closed-form value.
    pub expected: f64,
    /// Allowed deviation, read as `tolerance_kind` says.
    pub tolerance: f64,
    /// Relative or absolute.
    pub tolerance_kind: Tolerance,
    /// Whether the deviation is within the tolerance.
    pub passed: bool,
}

impl CaseResult {
    /// A result; `passed` is computed here.
    pub fn new(
        name: impl Into<String>,
        description: impl Into<String>,
        unit: &'static str,
        measured: f64,
        expected: f64,
        tolerance: f64,
        tolerance_kind: Tolerance,
    ) -> Self {
        let dev = match tolerance_kind {
            Tolerance::AtLeast => (expected - measured).max(0.0),
            _ => (measured - expected).abs(),
        };
        let allowed = match tolerance_kind {
            Tolerance::Relative => tolerance * expected.abs(),
            Tolerance::Absolute | Tolerance::AtLeast => tolerance,
        };
        CaseResult {
            name: name.into(),
            description: description.into(),
            unit,
            measured,
            expected,
            tolerance,
            tolerance_kind,
            passed: dev <= allowed && measured.is_finite(),
        }
    }

    /// The deviation, relative to `expected` where that is not zero.
    pub fn deviation(&self) -> f64 {
        let dev = (self.measured - self.expected).abs();
        match self.tolerance_kind {
            Tolerance::Relative if self.expected != 0.0 => dev / self.expected.abs(),
            Tolerance::AtLeast => (self.expected - self.measured).max(0.0),
            _ => dev,
        }
    }
}

/// A group of verification cases that share a scene.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    /// Group name, usable as a filter on the command line.
    pub name: &'static str,
    /// One line on what the group checks.
    pub summary: &'static str,
    /// Runs the group.
    pub run: fn() -> Vec<CaseResult>,
}

/// Every verification group, in the order `agglo validate` runs them.
pub const CASES: &[Case] = &[
    Case {
        name: "collision",
        summary: "normal restitution and contact duration, sphere–sphere and sphere–plane",
        run: collision::run,
    },
    Case {
        name: "friction",
        summary: "Coulomb cap while sliding, sliding time, 5/7 rolling speed, rolling off a sphere",
        run: friction::run,
    },
    Case {
        name: "benchmarks",
        summary: "Chung & Ooi (2011) particle-impact benchmarks 1–8: normal, oblique, spin, two spheres",
        run: benchmarks::run,
    },
    Case {
        name: "free_fall",
        summary: "ballistic flight under gravity",
        run: free_fall::run,
    },
    Case {
        name: "energy",
        summary: "energy conservation without damping, momentum conservation with it",
        run: energy::run,
    },
    Case {
        name: "convergence",
        summary: "second-order convergence in Δt of a damped contact oscillator",
        run: convergence::run,
    },
    Case {
        name: "stability",
        summary: "the time-step limit of the scheme, found by running the engine",
        run: stability::run,
    },
    Case {
        name: "capillary",
        summary: "capillary force against gap (eq. A2–A4), rupture at δ_max, re-formation on contact",
        run: capillary::run,
    },
    Case {
        name: "lubrication",
        summary: "approach under lubrication (eq. A5) vs its exact integral; implicit vs explicit",
        run: lubrication::run,
    },
    Case {
        name: "wet",
        summary: "stability at η = 3 Pa s, the virial check, the corners of the paper's parameter box",
        run: wet::run,
    },
    Case {
        name: "determinism",
        summary: "identical bits on 1 and 2 threads for a dense colliding packing",
        run: determinism::run,
    },
];
