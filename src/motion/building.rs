//! The building: a linear lumped-mass model of the 6-storey mass-timber specimen, integrated by
//! Newmark's average-acceleration method, and the absolute motion of any roof point.
//!
//! # Model
//!
//! Each floor is a rigid diaphragm with three degrees of freedom at its centre of mass: `x`, `y`
//! (metres, relative to the platen) and the rotation `θ` about Z (radians). DoF `3 f + c` is
//! component `c` (0 = x, 1 = y, 2 = θ) of floor `f` (0 = first suspended floor, `storeys - 1` =
//! roof). Masses are lumped: `m` in x and y, the polar inertia `J = m (a² + b²) / 12` of a uniform
//! `a × b` plate about its centre in θ ([`polar_inertia`]).
//!
//! Storey `s` (between floor `s - 1`, or the platen, and floor `s`) resists the relative
//! displacement `δ = u_s - u_{s-1}` with lateral stiffnesses `k_x`, `k_y` acting at its centre of
//! stiffness, offset by `(e_x, e_y)` from the centre of mass, and a torsional stiffness `k_θ`
//! about that centre. With `T = [[1, 0, -e_y], [0, 1, e_x], [0, 0, 1]]` (the motion of the centre
//! of stiffness) its stiffness is `Tᵀ diag(k_x, k_y, k_θ) T`; the eccentricity couples torsion
//! to both translations so that a uniform base motion excites torsion.
//!
//! The storey stiffnesses are `s_d · p_s` with a relative profile `p` per direction `d` and one
//! scale factor per direction. `K` is linear in `(s_x, s_y, s_θ)`, so the first three eigenvalues
//! are solved for exactly: Newton's method on `λ_i(s) = (2π / T_i)²` with the exact Jacobian
//! `∂λ_i / ∂s_d = φ_iᵀ K_d φ_i` (mass-normalised modes), started from the uncoupled solution.
//!
//! # Integration
//!
//! `M ü + C u̇ + K u = -M ι a_g` for the displacement `u` relative to the platen, with `ι` the
//! influence matrix (x and y columns). Newmark average acceleration (γ = 1/2, β = 1/4:
//! unconditionally stable, no numerical damping, period elongation `(ω h)² / 12`), on a step `h` =
//! the input step divided by [`NewmarkOptions::substeps`], the ground acceleration linear in
//! between. The recommended step for 256 Hz sensors is [`RECOMMENDED_STEP`] = 1/1024 s (four steps
//! per sensor sample); halving it changes the roof response by less than 1e-4 of its peak (see
//! the tests).
//!
//! # Roof kinematics
//!
//! The roof is a rigid body: a point at rest position `p₀` moves to
//! `p(t) = c + d(t) + R(t) (p₀ - c)`, with `c` the roof's centre of mass at rest,
//! `d = table + (u_x, u_y, uplift)` and `R = R_z(θ) R_y(φ_y) R_x(φ_x)`. The small tilts come from
//! rocking of the walls on their base (the specimen's lateral system is post-tensioned rocking
//! walls): a fraction [`BuildingParams::rocking_fraction`] of the roof drift is a rigid rotation
//! about the base, `φ_y = f u_x / H`, `φ_x = -f u_y / H`, and the rocking walls lift the roof by
//! `L (√(φ_x² + φ_y² + φ₀²) - φ₀)` ([`BuildingParams::uplift_lever`] `L`, a smoothed `L |φ|`).
//! Vertically the building is otherwise rigid: the roof follows the table's Z motion.

use nalgebra::{DMatrix, Rotation3, SymmetricEigen};

use crate::geometry::{Matrix3, Point3, Pose, Vector3};

/// The integration step recommended for 256 Hz sensors: 1/1024 s, four steps per sample.
pub const RECOMMENDED_STEP: f64 = 1.0 / 1024.0;

/// Standard gravity, m/s² (the unit `g` of ground-motion files).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Errors of the building model: bad parameters (the caller's), or a model that cannot be tuned.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BuildingError {
    /// A parameter that must be finite and positive is not.
    #[error("{what} must be finite and positive, got {value}")]
    NotPositive {
        /// Which parameter.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter that must be finite is not.
    #[error("{what} must be finite, got {value}")]
    NotFinite {
        /// Which parameter.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A list has the wrong length.
    #[error("{what}: expected {expected} values, got {found}")]
    WrongLength {
        /// Which list.
        what: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// Damping anchored at modes the model does not have (modes are numbered from 1).
    #[error("damping anchored at modes {first} and {second}, but the model has modes 1 to {modes}")]
    BadDampingModes {
        /// First anchor mode.
        first: usize,
        /// Second anchor mode.
        second: usize,
        /// Number of modes of the model.
        modes: usize,
    },
    /// The stiffness matrix is not positive definite.
    #[error("stiffness matrix is not positive definite: eigenvalue {eigenvalue} in mode {mode}")]
    NotPositiveDefinite {
        /// Mode (from 1) of the offending eigenvalue.
        mode: usize,
        /// The eigenvalue, 1/s².
        eigenvalue: f64,
    },
    /// The target periods are not in the order X-flexural > Y-flexural > torsional or cannot be met.
    #[error(
        "cannot tune storey stiffnesses to periods {targets:?} s: relative residual {residual:e} after {iterations} Newton steps"
    )]
    TuningFailed {
        /// The target periods.
        targets: [f64; 3],
        /// The largest relative eigenvalue residual reached.
        residual: f64,
        /// Newton steps taken.
        iterations: usize,
    },
    /// An input sample is not finite.
    #[error("input {what} sample {index} is not finite ({value})")]
    NonFiniteInput {
        /// Which series.
        what: &'static str,
        /// Sample index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The input series are too short or of unequal length.
    #[error("input {what} has {found} samples, expected {expected}")]
    InputLength {
        /// Which series.
        what: &'static str,
        /// Samples required.
        expected: usize,
        /// Samples given.
        found: usize,
    },
}

/// How the damping matrix is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Damping {
    /// `C = a₀ M + a₁ K` with ratio `ratio` in modes `modes.0` and `modes.1` (numbered from 1).
    Rayleigh {
        /// Damping ratio at both anchor modes (0.03 = 3 %).
        ratio: f64,
        /// The anchor modes, numbered from 1.
        modes: (usize, usize),
    },
    /// `C = M Φ diag(2 ζ ω) Φᵀ M`: the same ratio in every mode.
    Modal {
        /// Damping ratio in every mode.
        ratio: f64,
    },
}

impl Default for Damping {
    /// 3 % Rayleigh damping anchored at modes 1 and 3 (the X-flexural and torsional modes of the
    /// building; the same anchors as the OpenSees reference).
    fn default() -> Damping {
        Damping::Rayleigh {
            ratio: 0.03,
            modes: (1, 3),
        }
    }
}

/// Undamped modes of a model: `K φ = ω² M φ`, ascending frequency.
#[derive(Debug, Clone)]
pub struct Modes {
    /// Circular frequencies ω, rad/s, ascending.
    pub omegas: Vec<f64>,
    /// Periods `2π / ω`, s, descending.
    pub periods: Vec<f64>,
    /// Mode shapes as columns, mass-normalised (`Φᵀ M Φ = I`), sign fixed so that the largest
    /// component is positive.
    pub shapes: DMatrix<f64>,
}

/// A linear structural model with lumped (diagonal) mass.
#[derive(Debug, Clone)]
pub struct LinearModel {
    /// Lumped mass (kg) or rotational inertia (kg m²) per DoF.
    pub mass: Vec<f64>,
    /// Stiffness matrix (N/m, N m/rad), symmetric.
    pub stiffness: DMatrix<f64>,
    /// Damping matrix, symmetric.
    pub damping: DMatrix<f64>,
    /// Influence matrix, `ndof x 2`: the DoF displacement per unit ground displacement in X
    /// (column 0) and Y (column 1).
    pub influence: DMatrix<f64>,
}

/// How the first step starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InitialAcceleration {
    /// From rest with the relative acceleration in equilibrium with the first ground sample
    /// (`M a₀ = -M ι a_g(0)`).
    #[default]
    Equilibrium,
    /// From rest with zero relative acceleration (OpenSees' convention).
    Zero,
}

/// Options of the Newmark integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewmarkOptions {
    /// Integration steps per input sample (the input is linear between samples); 1 = the input step.
    pub substeps: usize,
    /// Newmark γ (1/2 for average acceleration).
    pub gamma: f64,
    /// Newmark β (1/4 for average acceleration).
    pub beta: f64,
    /// The initial relative acceleration.
    pub initial_acceleration: InitialAcceleration,
}

impl Default for NewmarkOptions {
    fn default() -> NewmarkOptions {
        NewmarkOptions {
            substeps: 1,
            gamma: 0.5,
            beta: 0.25,
            initial_acceleration: InitialAcceleration::Equilibrium,
        }
    }
}

/// Relative response of every DoF at every integration step.
#[derive(Debug, Clone)]
pub struct ResponseHistory {
    /// Integration step, s; sample `i` is at time `i · dt`.
    pub dt: f64,
    /// Number of DoFs.
    pub ndof: usize,
    /// Relative displacements, step-major (`[i * ndof + dof]`).
    pub displacement: Vec<f64>,
    /// Relative velocities, same layout.
    pub velocity: Vec<f64>,
    /// Relative accelerations, same layout.
    pub acceleration: Vec<f64>,
}

/// Displacement, velocity and acceleration of one DoF at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DofState {
    /// Displacement.
    pub displacement: f64,
    /// Velocity.
    pub velocity: f64,
    /// Acceleration.
    pub acceleration: f64,
}

/// Locates `t` on a uniform grid of `n` samples at `dt`: the interval index and the fraction in it,
/// clamped to the grid.
fn locate(t: f64, dt: f64, n: usize) -> (usize, f64) {
    if n < 2 || t <= 0.0 || t.is_nan() {
        return (0, 0.0);
    }
    let x = t / dt;
    let last = (n - 1) as f64;
    if x >= last {
        return (n - 2, 1.0);
    }
    let i = x.floor() as usize;
    let i = i.min(n - 2);
    (i, x - i as f64)
}

/// Cubic Hermite interpolation on `[0, h]` at fraction `s` between `start` and `end`
/// (displacement, velocity, acceleration): value, derivative; the second derivative is the linear
/// interpolation of the given ones.
fn hermite(start: [f64; 3], end: [f64; 3], h: f64, s: f64) -> DofState {
    let [u0, v0, a0] = start;
    let [u1, v1, a1] = end;
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let d00 = (6.0 * s2 - 6.0 * s) / h;
    let d10 = 3.0 * s2 - 4.0 * s + 1.0;
    let d01 = (-6.0 * s2 + 6.0 * s) / h;
    let d11 = 3.0 * s2 - 2.0 * s;
    DofState {
        displacement: h00 * u0 + h10 * h * v0 + h01 * u1 + h11 * h * v1,
        velocity: d00 * u0 + d10 * v0 + d01 * u1 + d11 * v1,
        acceleration: a0 + s * (a1 - a0),
    }
}

impl ResponseHistory {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.displacement.len() / self.ndof.max(1)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Time of sample `i`, s.
    pub fn time(&self, i: usize) -> f64 {
        i as f64 * self.dt
    }

    /// Duration covered, s.
    pub fn duration(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.dt
    }

    /// Relative displacements of all DoFs at sample `i`.
    pub fn displacement_at(&self, i: usize) -> &[f64] {
        &self.displacement[i * self.ndof..(i + 1) * self.ndof]
    }

    /// The series of one DoF's relative displacement.
    pub fn displacement_series(&self, dof: usize) -> Vec<f64> {
        self.displacement
            .iter()
            .skip(dof)
            .step_by(self.ndof)
            .copied()
            .collect()
    }

    /// One DoF's state at any time `t` (s, clamped to the history): cubic Hermite displacement and
    /// velocity from the step's displacements and velocities, acceleration linear between steps.
    /// With Newmark average acceleration the Hermite cubic's second derivative is exactly the
    /// step's average acceleration, so the three are consistent.
    pub fn interpolate(&self, t: f64, dof: usize) -> DofState {
        self.interpolate_many(t, [dof])[0]
    }

    /// Several DoFs' states at time `t` (the step is located once).
    pub fn interpolate_many<const N: usize>(&self, t: f64, dofs: [usize; N]) -> [DofState; N] {
        let n = self.len();
        if n == 1 {
            return dofs.map(|dof| DofState {
                displacement: self.displacement[dof],
                velocity: self.velocity[dof],
                acceleration: self.acceleration[dof],
            });
        }
        let (i, s) = locate(t, self.dt, n);
        dofs.map(|dof| self.hermite_in_step(i, s, dof))
    }

    fn hermite_in_step(&self, i: usize, s: f64, dof: usize) -> DofState {
        let j0 = i * self.ndof + dof;
        let j1 = j0 + self.ndof;
        hermite(
            [
                self.displacement[j0],
                self.velocity[j0],
                self.acceleration[j0],
            ],
            [
                self.displacement[j1],
                self.velocity[j1],
                self.acceleration[j1],
            ],
            self.dt,
            s,
        )
    }
}

fn check_positive(what: &'static str, value: f64) -> Result<(), BuildingError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(BuildingError::NotPositive { what, value })
    }
}

fn check_finite(what: &'static str, value: f64) -> Result<(), BuildingError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(BuildingError::NotFinite { what, value })
    }
}

/// Undamped modes of `(K, diag(m))`.
fn solve_modes(mass: &[f64], stiffness: &DMatrix<f64>) -> Result<Modes, BuildingError> {
    let n = mass.len();
    let inv_sqrt: Vec<f64> = mass.iter().map(|m| 1.0 / m.sqrt()).collect();
    let a = DMatrix::from_fn(n, n, |i, j| {
        let v = stiffness[(i, j)] * inv_sqrt[i] * inv_sqrt[j];
        if i == j {
            v
        } else {
            0.5 * (v + stiffness[(j, i)] * inv_sqrt[i] * inv_sqrt[j])
        }
    });
    let eig = SymmetricEigen::new(a);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&p, &q| eig.eigenvalues[p].total_cmp(&eig.eigenvalues[q]));
    let mut omegas = Vec::with_capacity(n);
    let mut shapes = DMatrix::zeros(n, n);
    for (col, &k) in order.iter().enumerate() {
        let lambda = eig.eigenvalues[k];
        if lambda.is_nan() || lambda <= 0.0 {
            return Err(BuildingError::NotPositiveDefinite {
                mode: col + 1,
                eigenvalue: lambda,
            });
        }
        omegas.push(lambda.sqrt());
        // φ = M^{-1/2} ψ; ψ has unit norm, so φᵀ M φ = 1.
        let mut big = 0.0f64;
        for i in 0..n {
            let v = eig.eigenvectors[(i, k)] * inv_sqrt[i];
            shapes[(i, col)] = v;
            if v.abs() > big.abs() {
                big = v;
            }
        }
        if big < 0.0 {
            shapes.column_mut(col).neg_mut();
        }
    }
    let periods = omegas.iter().map(|w| std::f64::consts::TAU / w).collect();
    Ok(Modes {
        omegas,
        periods,
        shapes,
    })
}

impl LinearModel {
    /// A model from lumped masses, a stiffness matrix, an influence matrix (`ndof x 2`) and a
    /// damping specification (the damping matrix is built from the undamped modes).
    pub fn new(
        mass: Vec<f64>,
        stiffness: DMatrix<f64>,
        influence: DMatrix<f64>,
        damping: &Damping,
    ) -> Result<LinearModel, BuildingError> {
        let n = mass.len();
        for &m in &mass {
            check_positive("lumped mass", m)?;
        }
        for (what, rows, cols, expected) in [
            ("stiffness rows", stiffness.nrows(), stiffness.ncols(), n),
            ("influence rows", influence.nrows(), 2, n),
        ] {
            if rows != expected || (what == "stiffness rows" && cols != n) {
                return Err(BuildingError::WrongLength {
                    what,
                    expected,
                    found: rows,
                });
            }
        }
        if influence.ncols() != 2 {
            return Err(BuildingError::WrongLength {
                what: "influence columns",
                expected: 2,
                found: influence.ncols(),
            });
        }
        for v in stiffness.iter().chain(influence.iter()) {
            check_finite("matrix entry", *v)?;
        }
        let modes = solve_modes(&mass, &stiffness)?;
        let damping_matrix = match *damping {
            Damping::Rayleigh {
                ratio,
                modes: (p, q),
            } => {
                check_finite("damping ratio", ratio)?;
                if p == 0 || q == 0 || p > n || q > n || p == q {
                    return Err(BuildingError::BadDampingModes {
                        first: p,
                        second: q,
                        modes: n,
                    });
                }
                let (wi, wj) = (modes.omegas[p - 1], modes.omegas[q - 1]);
                let a0 = ratio * 2.0 * wi * wj / (wi + wj);
                let a1 = ratio * 2.0 / (wi + wj);
                DMatrix::from_fn(n, n, |i, j| {
                    a1 * stiffness[(i, j)] + if i == j { a0 * mass[i] } else { 0.0 }
                })
            }
            Damping::Modal { ratio } => {
                check_finite("damping ratio", ratio)?;
                // C = M Φ diag(2ζω) Φᵀ M
                let mphi = DMatrix::from_fn(n, n, |i, k| mass[i] * modes.shapes[(i, k)]);
                let scaled =
                    DMatrix::from_fn(n, n, |i, k| mphi[(i, k)] * 2.0 * ratio * modes.omegas[k]);
                &scaled * mphi.transpose()
            }
        };
        Ok(LinearModel {
            mass,
            stiffness,
            damping: damping_matrix,
            influence,
        })
    }

    /// A shear chain: one translational DoF (X) per floor, floor `i` of mass `masses[i]` joined to
    /// the floor below (the ground for `i = 0`) by a spring `stiffnesses[i]`.
    pub fn shear_chain(
        masses: &[f64],
        stiffnesses: &[f64],
        damping: &Damping,
    ) -> Result<LinearModel, BuildingError> {
        let n = masses.len();
        if stiffnesses.len() != n {
            return Err(BuildingError::WrongLength {
                what: "storey stiffnesses",
                expected: n,
                found: stiffnesses.len(),
            });
        }
        for &k in stiffnesses {
            check_positive("storey stiffness", k)?;
        }
        let mut k = DMatrix::zeros(n, n);
        for (s, &ks) in stiffnesses.iter().enumerate() {
            k[(s, s)] += ks;
            if s > 0 {
                k[(s - 1, s - 1)] += ks;
                k[(s - 1, s)] -= ks;
                k[(s, s - 1)] -= ks;
            }
        }
        let mut influence = DMatrix::zeros(n, 2);
        influence.column_mut(0).fill(1.0);
        LinearModel::new(masses.to_vec(), k, influence, damping)
    }

    /// Number of DoFs.
    pub fn ndof(&self) -> usize {
        self.mass.len()
    }

    /// Undamped modes.
    pub fn modes(&self) -> Result<Modes, BuildingError> {
        solve_modes(&self.mass, &self.stiffness)
    }

    /// Integrates the response to uniform ground acceleration `ground_x`, `ground_y` (m/s², sampled
    /// at `dt` from t = 0; `ground_y` may be empty for none), from rest.
    pub fn integrate(
        &self,
        dt: f64,
        ground_x: &[f64],
        ground_y: &[f64],
        options: &NewmarkOptions,
    ) -> Result<ResponseHistory, BuildingError> {
        check_positive("time step", dt)?;
        check_positive("Newmark beta", options.beta)?;
        check_positive("Newmark gamma", options.gamma)?;
        if options.substeps == 0 {
            return Err(BuildingError::NotPositive {
                what: "substeps",
                value: 0.0,
            });
        }
        let samples = ground_x.len();
        if samples == 0 {
            return Err(BuildingError::InputLength {
                what: "ground acceleration X",
                expected: 1,
                found: 0,
            });
        }
        if !ground_y.is_empty() && ground_y.len() != samples {
            return Err(BuildingError::InputLength {
                what: "ground acceleration Y",
                expected: samples,
                found: ground_y.len(),
            });
        }
        for (what, series) in [
            ("ground acceleration X", ground_x),
            ("ground acceleration Y", ground_y),
        ] {
            if let Some((index, &value)) = series.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(BuildingError::NonFiniteInput { what, index, value });
            }
        }
        let n = self.ndof();
        let sub = options.substeps;
        let h = dt / sub as f64;
        let steps = (samples - 1) * sub + 1;
        let ground = |k: usize| -> (f64, f64) {
            let i = k / sub;
            let r = (k % sub) as f64 / sub as f64;
            let gy = |i: usize| {
                if ground_y.is_empty() {
                    0.0
                } else {
                    ground_y[i]
                }
            };
            if r == 0.0 {
                (ground_x[i], gy(i))
            } else {
                (
                    ground_x[i] + r * (ground_x[i + 1] - ground_x[i]),
                    gy(i) + r * (gy(i + 1) - gy(i)),
                )
            }
        };
        let (g, b) = (options.gamma, options.beta);
        let c1 = 1.0 / (b * h * h);
        let c2 = 1.0 / (b * h);
        let c3 = 1.0 / (2.0 * b) - 1.0;
        let c4 = g / (b * h);
        let c5 = g / b - 1.0;
        let c6 = h * (g / (2.0 * b) - 1.0);
        let keff = DMatrix::from_fn(n, n, |i, j| {
            self.stiffness[(i, j)]
                + c4 * self.damping[(i, j)]
                + if i == j { c1 * self.mass[i] } else { 0.0 }
        });
        let kinv = match keff.clone().cholesky() {
            Some(ch) => ch.inverse(),
            None => {
                return Err(BuildingError::NotPositiveDefinite {
                    mode: 0,
                    eigenvalue: f64::NAN,
                });
            }
        };
        let kinv = kinv.as_slice();
        let cmat = self.damping.as_slice();
        let iota_x: Vec<f64> = (0..n).map(|i| self.influence[(i, 0)]).collect();
        let iota_y: Vec<f64> = (0..n).map(|i| self.influence[(i, 1)]).collect();

        let mut disp = vec![0.0; steps * n];
        let mut vel = vec![0.0; steps * n];
        let mut acc = vec![0.0; steps * n];
        let mut u = vec![0.0; n];
        let mut v = vec![0.0; n];
        let mut a = vec![0.0; n];
        if options.initial_acceleration == InitialAcceleration::Equilibrium {
            let (gx, gy) = ground(0);
            for i in 0..n {
                a[i] = -(iota_x[i] * gx + iota_y[i] * gy);
            }
        }
        acc[..n].copy_from_slice(&a);
        let mut tm = vec![0.0; n];
        let mut tc = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        let mut un = vec![0.0; n];
        for k in 1..steps {
            let (gx, gy) = ground(k);
            for i in 0..n {
                tm[i] = c1 * u[i] + c2 * v[i] + c3 * a[i];
                tc[i] = c4 * u[i] + c5 * v[i] + c6 * a[i];
                rhs[i] = self.mass[i] * (tm[i] - (iota_x[i] * gx + iota_y[i] * gy));
            }
            // rhs += C tc (column-major)
            for j in 0..n {
                let x = tc[j];
                let col = &cmat[j * n..(j + 1) * n];
                for i in 0..n {
                    rhs[i] += col[i] * x;
                }
            }
            un.fill(0.0);
            for j in 0..n {
                let x = rhs[j];
                let col = &kinv[j * n..(j + 1) * n];
                for i in 0..n {
                    un[i] += col[i] * x;
                }
            }
            for i in 0..n {
                let an = c1 * (un[i] - u[i]) - c2 * v[i] - c3 * a[i];
                v[i] += h * ((1.0 - g) * a[i] + g * an);
                a[i] = an;
                u[i] = un[i];
            }
            disp[k * n..(k + 1) * n].copy_from_slice(&u);
            vel[k * n..(k + 1) * n].copy_from_slice(&v);
            acc[k * n..(k + 1) * n].copy_from_slice(&a);
        }
        Ok(ResponseHistory {
            dt: h,
            ndof: n,
            displacement: disp,
            velocity: vel,
            acceleration: acc,
        })
    }
}

/// The polar moment of inertia of a uniform rectangular plate of mass `mass` and sides `a`, `b`
/// about its centre: `m (a² + b²) / 12`.
pub fn polar_inertia(mass: f64, a: f64, b: f64) -> f64 {
    mass * (a * a + b * b) / 12.0
}

/// Parameters of the 6-storey building model. Defaults follow the article (§2: 6 storeys, 20.73 m,
/// 10.52 m x 10.46 m plan; §2, Table 2 text: periods 1.14 s X-flexural, 0.95 s Y-flexural, 0.71 s
/// torsional); the rest are documented assumptions.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildingParams {
    /// Number of storeys (6).
    pub storeys: usize,
    /// Plan dimension along X, m (10.52).
    pub plan_x: f64,
    /// Plan dimension along Y, m (10.46).
    pub plan_y: f64,
    /// Height of the roof above the platen top, m (20.73).
    pub height: f64,
    /// Mass of each floor from the first suspended floor to the roof, kg. Default 60 t each
    /// (about 0.55 t/m² on the 110 m² plan: CLT/MPP floor panels with a thin concrete topping,
    /// glulam frame, rocking walls, stair tower and non-structural mass; an assumption, the
    /// article gives no masses).
    pub floor_masses: Vec<f64>,
    /// Relative storey stiffness profile per storey (bottom first), the same shape in x, y and θ
    /// (default uniform).
    pub stiffness_profile: Vec<f64>,
    /// Centre of stiffness minus centre of mass, (e_x, e_y), m, the same in every storey.
    /// Default (0.26, 0.21) m, about 2.5 % and 2 % of the plan.
    pub eccentricity: [f64; 2],
    /// Target periods of the first three modes, s: X-flexural, Y-flexural, torsional
    /// (1.14, 0.95, 0.71), in descending order.
    pub target_periods: [f64; 3],
    /// Damping (default 3 % Rayleigh at modes 1 and 3).
    pub damping: Damping,
    /// The centre of mass in plan, world (X, Y), m (default (0, 0): centred on the platen).
    pub centre_of_mass: [f64; 2],
    /// Fraction of the roof drift that is rigid rocking about the base (default 0.25): gives roof
    /// tilts `φ_y = f u_x / H`, `φ_x = -f u_y / H`. 0 turns tilt and uplift off.
    pub rocking_fraction: f64,
    /// Uplift of the roof per radian of rocking, m/rad (default 1.5 m, half the length of a
    /// rocking wall panel: 3 mm of uplift for 2 mrad of rocking, i.e. for a 17 cm roof drift).
    pub uplift_lever: f64,
    /// The rotation below which uplift is rounded (the `φ₀` of the smoothed `|φ|`), rad (1e-4).
    pub uplift_smoothing: f64,
}

impl Default for BuildingParams {
    fn default() -> BuildingParams {
        BuildingParams {
            storeys: 6,
            plan_x: 10.52,
            plan_y: 10.46,
            height: 20.73,
            floor_masses: vec![60.0e3; 6],
            stiffness_profile: vec![1.0; 6],
            eccentricity: [0.26, 0.21],
            target_periods: [1.14, 0.95, 0.71],
            damping: Damping::default(),
            centre_of_mass: [0.0, 0.0],
            rocking_fraction: 0.25,
            uplift_lever: 1.5,
            uplift_smoothing: 1e-4,
        }
    }
}

/// The tuned building: the model, the storey stiffnesses and its modes.
#[derive(Debug, Clone)]
pub struct Building {
    /// The parameters it was built from.
    pub params: BuildingParams,
    /// The 3-DoF-per-floor model (`3 · storeys` DoFs).
    pub model: LinearModel,
    /// Per storey (bottom first): `[k_x (N/m), k_y (N/m), k_θ (N m/rad)]`.
    pub storey_stiffness: Vec<[f64; 3]>,
    /// Polar inertia per floor, kg m².
    pub polar_inertia: Vec<f64>,
    /// The undamped modes.
    pub modes: Modes,
    /// Newton steps the tuning took.
    pub tuning_iterations: usize,
}

/// The stiffness of storeys with per-storey `(k_x, k_y, k_θ)` and a common eccentricity.
fn assemble_stiffness(storeys: &[[f64; 3]], ecc: [f64; 2]) -> DMatrix<f64> {
    let n = storeys.len() * 3;
    let t = Matrix3::new(1.0, 0.0, -ecc[1], 0.0, 1.0, ecc[0], 0.0, 0.0, 1.0);
    let mut k = DMatrix::zeros(n, n);
    for (s, ks) in storeys.iter().enumerate() {
        let ke = t.transpose() * Matrix3::from_diagonal(&Vector3::new(ks[0], ks[1], ks[2])) * t;
        for i in 0..3 {
            for j in 0..3 {
                let v = ke[(i, j)];
                k[(3 * s + i, 3 * s + j)] += v;
                if s > 0 {
                    k[(3 * (s - 1) + i, 3 * (s - 1) + j)] += v;
                    k[(3 * (s - 1) + i, 3 * s + j)] -= v;
                    k[(3 * s + i, 3 * (s - 1) + j)] -= v;
                }
            }
        }
    }
    k
}

impl Building {
    /// Builds the model and solves for the stiffness scale factors that give the target periods.
    pub fn new(params: BuildingParams) -> Result<Building, BuildingError> {
        let ns = params.storeys;
        check_positive("storeys", ns as f64)?;
        for (what, v) in [
            ("plan_x", params.plan_x),
            ("plan_y", params.plan_y),
            ("height", params.height),
            ("uplift_smoothing", params.uplift_smoothing),
        ] {
            check_positive(what, v)?;
        }
        for (what, v) in [
            ("eccentricity x", params.eccentricity[0]),
            ("eccentricity y", params.eccentricity[1]),
            ("centre of mass x", params.centre_of_mass[0]),
            ("centre of mass y", params.centre_of_mass[1]),
            ("rocking_fraction", params.rocking_fraction),
            ("uplift_lever", params.uplift_lever),
        ] {
            check_finite(what, v)?;
        }
        for (what, list) in [
            ("floor_masses", &params.floor_masses),
            ("stiffness_profile", &params.stiffness_profile),
        ] {
            if list.len() != ns {
                return Err(BuildingError::WrongLength {
                    what,
                    expected: ns,
                    found: list.len(),
                });
            }
            for &v in list.iter() {
                check_positive(what, v)?;
            }
        }
        let targets = params.target_periods;
        for &t in &targets {
            check_positive("target period", t)?;
        }
        let tuning_failed = |residual: f64, iterations: usize| BuildingError::TuningFailed {
            targets,
            residual,
            iterations,
        };
        if !(targets[0] > targets[1] && targets[1] > targets[2]) {
            return Err(tuning_failed(f64::INFINITY, 0));
        }
        let polar: Vec<f64> = params
            .floor_masses
            .iter()
            .map(|&m| polar_inertia(m, params.plan_x, params.plan_y))
            .collect();
        let mass: Vec<f64> = (0..ns)
            .flat_map(|f| [params.floor_masses[f], params.floor_masses[f], polar[f]])
            .collect();
        let lambda_target: Vec<f64> = targets
            .iter()
            .map(|t| (std::f64::consts::TAU / t).powi(2))
            .collect();
        let unit = |d: usize| -> Vec<[f64; 3]> {
            params
                .stiffness_profile
                .iter()
                .map(|&p| {
                    let mut k = [0.0; 3];
                    k[d] = p;
                    k
                })
                .collect()
        };
        let kd: Vec<DMatrix<f64>> = (0..3)
            .map(|d| assemble_stiffness(&unit(d), params.eccentricity))
            .collect();
        // Uncoupled start: each direction alone is a chain whose eigenvalues scale with s.
        let mut scale = [0.0f64; 3];
        for d in 0..3 {
            let m: Vec<f64> = (0..ns).map(|f| mass[3 * f + d]).collect();
            let chain = LinearModel::shear_chain(
                &m,
                &params.stiffness_profile,
                &Damping::Modal { ratio: 0.0 },
            )?;
            let w1 = chain.modes()?.omegas[0];
            scale[d] = lambda_target[d] / (w1 * w1);
        }
        let build_k = |s: &[f64; 3]| &kd[0] * s[0] + &kd[1] * s[1] + &kd[2] * s[2];
        let mut iterations = 0;
        loop {
            let modes = solve_modes(&mass, &build_k(&scale))?;
            let mut f = nalgebra::Vector3::zeros();
            let mut jac = Matrix3::zeros();
            let mut residual = 0.0f64;
            for i in 0..3 {
                let w = modes.omegas[i];
                f[i] = w * w - lambda_target[i];
                residual = residual.max((f[i] / lambda_target[i]).abs());
                let phi = modes.shapes.column(i);
                for d in 0..3 {
                    jac[(i, d)] = (phi.transpose() * &kd[d] * phi)[(0, 0)];
                }
            }
            // Newton converges quadratically to the eigen solver's noise floor (~2e-14 relative);
            // 1e-12 in λ is 5e-13 in period, far inside the 1e-9 s the tests ask for.
            if residual < 1e-12 {
                break;
            }
            if iterations >= 60 {
                return Err(tuning_failed(residual, iterations));
            }
            let Some(step) = jac.lu().solve(&f) else {
                return Err(tuning_failed(residual, iterations));
            };
            // Keep the scale factors positive: shorten a step that would cross zero.
            let mut alpha = 1.0;
            while (0..3).any(|d| scale[d] - alpha * step[d] <= 0.0) {
                alpha *= 0.5;
                if alpha < 1e-6 {
                    return Err(tuning_failed(residual, iterations));
                }
            }
            for d in 0..3 {
                scale[d] -= alpha * step[d];
            }
            iterations += 1;
        }
        let storey_stiffness: Vec<[f64; 3]> = params
            .stiffness_profile
            .iter()
            .map(|&p| [scale[0] * p, scale[1] * p, scale[2] * p])
            .collect();
        let stiffness = assemble_stiffness(&storey_stiffness, params.eccentricity);
        let mut influence = DMatrix::zeros(3 * ns, 2);
        for f in 0..ns {
            influence[(3 * f, 0)] = 1.0;
            influence[(3 * f + 1, 1)] = 1.0;
        }
        let model = LinearModel::new(mass, stiffness, influence, &params.damping)?;
        let modes = model.modes()?;
        Ok(Building {
            params,
            model,
            storey_stiffness,
            polar_inertia: polar,
            modes,
            tuning_iterations: iterations,
        })
    }

    /// The fraction of mode `mode`'s (0-based) kinetic energy `φᵀ M φ` in x, y and θ.
    pub fn mode_direction_fractions(&self, mode: usize) -> [f64; 3] {
        let mut e = [0.0; 3];
        for (i, m) in self.model.mass.iter().enumerate() {
            let v = self.modes.shapes[(i, mode)];
            e[i % 3] += m * v * v;
        }
        let total: f64 = e.iter().sum();
        e.map(|x| x / total)
    }

    /// The DoF index of floor `floor`'s (0-based, roof = `storeys - 1`) component `c`
    /// (0 = x, 1 = y, 2 = θ).
    pub fn dof(&self, floor: usize, component: usize) -> usize {
        3 * floor + component
    }

    /// Simulates the response to a table motion (X and Y accelerations drive the model; Z moves
    /// the roof rigidly) and returns the evaluator of roof motion. The integration step is
    /// `table.dt / options.substeps`: give the table at [`RECOMMENDED_STEP`] (or a coarser step with
    /// substeps) for 256 Hz sensors.
    pub fn simulate(
        &self,
        table: &TableMotion,
        options: &NewmarkOptions,
    ) -> Result<BuildingResponse, BuildingError> {
        let history = self.model.integrate(
            table.dt,
            &table.acceleration[0],
            &table.acceleration[1],
            options,
        )?;
        let p = &self.params;
        let roof = p.storeys - 1;
        Ok(BuildingResponse {
            table: table.clone(),
            history,
            roof_dofs: [3 * roof, 3 * roof + 1, 3 * roof + 2],
            roof_centre: Point3::new(p.centre_of_mass[0], p.centre_of_mass[1], p.height),
            height: p.height,
            rocking_fraction: p.rocking_fraction,
            uplift_lever: p.uplift_lever,
            uplift_smoothing: p.uplift_smoothing,
        })
    }
}

/// The motion of the platen: displacement, velocity and acceleration in X, Y, Z, sampled at `dt`
/// from t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct TableMotion {
    /// Sample step, s.
    pub dt: f64,
    /// Displacement per axis (X, Y, Z), m.
    pub displacement: [Vec<f64>; 3],
    /// Velocity per axis, m/s.
    pub velocity: [Vec<f64>; 3],
    /// Acceleration per axis, m/s².
    pub acceleration: [Vec<f64>; 3],
}

impl TableMotion {
    /// From consistent displacement, velocity and acceleration series (e.g. the input processing's
    /// baseline-corrected platen motion), all of the same length.
    pub fn new(
        dt: f64,
        displacement: [Vec<f64>; 3],
        velocity: [Vec<f64>; 3],
        acceleration: [Vec<f64>; 3],
    ) -> Result<TableMotion, BuildingError> {
        check_positive("table step", dt)?;
        let n = acceleration[0].len();
        if n == 0 {
            return Err(BuildingError::InputLength {
                what: "table acceleration X",
                expected: 1,
                found: 0,
            });
        }
        let names = [
            [
                "table displacement X",
                "table displacement Y",
                "table displacement Z",
            ],
            ["table velocity X", "table velocity Y", "table velocity Z"],
            [
                "table acceleration X",
                "table acceleration Y",
                "table acceleration Z",
            ],
        ];
        for (group, series) in [&displacement, &velocity, &acceleration].iter().enumerate() {
            for axis in 0..3 {
                let s = &series[axis];
                let what = names[group][axis];
                if s.len() != n {
                    return Err(BuildingError::InputLength {
                        what,
                        expected: n,
                        found: s.len(),
                    });
                }
                if let Some((index, &value)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(BuildingError::NonFiniteInput { what, index, value });
                }
            }
        }
        Ok(TableMotion {
            dt,
            displacement,
            velocity,
            acceleration,
        })
    }

    /// From accelerations alone (empty = zero on that axis), integrated from rest with the
    /// trapezoidal (average-acceleration) rule. No baseline correction: a record's residual
    /// velocity makes the table drift; use [`TableMotion::new`] with processed kinematics for that.
    pub fn from_acceleration(
        dt: f64,
        acceleration: [&[f64]; 3],
    ) -> Result<TableMotion, BuildingError> {
        let n = acceleration.iter().map(|a| a.len()).max().unwrap_or(0);
        let names = [
            "table acceleration X",
            "table acceleration Y",
            "table acceleration Z",
        ];
        for (what, series) in names.into_iter().zip(acceleration) {
            if !series.is_empty() && series.len() != n {
                return Err(BuildingError::InputLength {
                    what,
                    expected: n,
                    found: series.len(),
                });
            }
            if let Some((index, &value)) = series.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(BuildingError::NonFiniteInput { what, index, value });
            }
        }
        let mut acc: [Vec<f64>; 3] = Default::default();
        let mut vel: [Vec<f64>; 3] = Default::default();
        let mut disp: [Vec<f64>; 3] = Default::default();
        for axis in 0..3 {
            let a = if acceleration[axis].is_empty() {
                vec![0.0; n]
            } else {
                acceleration[axis].to_vec()
            };
            let mut v = vec![0.0; a.len()];
            let mut u = vec![0.0; a.len()];
            for i in 1..a.len() {
                v[i] = v[i - 1] + 0.5 * dt * (a[i - 1] + a[i]);
                u[i] = u[i - 1] + dt * v[i - 1] + 0.25 * dt * dt * (a[i - 1] + a[i]);
            }
            acc[axis] = a;
            vel[axis] = v;
            disp[axis] = u;
        }
        TableMotion::new(dt, disp, vel, acc)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.acceleration[0].len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Displacement, velocity, acceleration at time `t` (clamped), per axis: Hermite in
    /// displacement and velocity, linear in acceleration.
    pub fn at(&self, t: f64) -> [DofState; 3] {
        let n = self.len();
        let (i, s) = locate(t, self.dt, n);
        std::array::from_fn(|axis| {
            if n == 1 {
                return DofState {
                    displacement: self.displacement[axis][0],
                    velocity: self.velocity[axis][0],
                    acceleration: self.acceleration[axis][0],
                };
            }
            let sample = |j: usize| {
                [
                    self.displacement[axis][j],
                    self.velocity[axis][j],
                    self.acceleration[axis][j],
                ]
            };
            hermite(sample(i), sample(i + 1), self.dt, s)
        })
    }
}

/// The roof's rigid-body state at one instant (relative to the platen, except `table`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoofState {
    /// Table X, Y, Z.
    pub table: [DofState; 3],
    /// Roof centre-of-mass drift x, y (m) and twist θ (rad) relative to the table.
    pub drift: [DofState; 3],
    /// Tilt about X (φ_x) and about Y (φ_y), rad, from rocking.
    pub tilt: [DofState; 2],
    /// Rocking uplift of the roof, m.
    pub uplift: DofState,
}

/// Absolute (world) position, velocity and acceleration of a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMotion {
    /// Position, m.
    pub position: Point3,
    /// Velocity, m/s.
    pub velocity: Vector3,
    /// Acceleration, m/s².
    pub acceleration: Vector3,
}

/// A simulated response: the table motion, the relative response history and what is needed to
/// evaluate any roof point's absolute motion at any time.
#[derive(Debug, Clone)]
pub struct BuildingResponse {
    /// The table motion that drove it.
    pub table: TableMotion,
    /// The relative response of every DoF.
    pub history: ResponseHistory,
    /// DoFs of the roof's x, y, θ.
    pub roof_dofs: [usize; 3],
    /// The roof's centre of mass at rest, world, m.
    pub roof_centre: Point3,
    /// Building height (rocking lever), m.
    pub height: f64,
    /// Fraction of drift that is rocking.
    pub rocking_fraction: f64,
    /// Uplift per radian of rocking, m.
    pub uplift_lever: f64,
    /// Rounding of `|φ|` near zero, rad.
    pub uplift_smoothing: f64,
}

/// An elementary rotation about world axis `axis` (0 = X, 1 = Y, 2 = Z) by angle `q` and its
/// first and second time derivatives (`Ṙ = R' α̇`, `R̈ = R'' α̇² + R' α̈`).
fn elementary_rotation(axis: usize, q: &DofState, derivatives: bool) -> [Matrix3; 3] {
    let (s, c) = q.displacement.sin_cos();
    let r = match axis {
        0 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        1 => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        _ => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    };
    if !derivatives {
        return [r, Matrix3::zeros(), Matrix3::zeros()];
    }
    let (d1, d2) = match axis {
        0 => (
            Matrix3::new(0.0, 0.0, 0.0, 0.0, -s, -c, 0.0, c, -s),
            Matrix3::new(0.0, 0.0, 0.0, 0.0, -c, s, 0.0, -s, -c),
        ),
        1 => (
            Matrix3::new(-s, 0.0, c, 0.0, 0.0, 0.0, -c, 0.0, -s),
            Matrix3::new(-c, 0.0, -s, 0.0, 0.0, 0.0, s, 0.0, -c),
        ),
        _ => (
            Matrix3::new(-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0),
            Matrix3::new(-c, s, 0.0, -s, -c, 0.0, 0.0, 0.0, 0.0),
        ),
    };
    [
        r,
        d1 * q.velocity,
        d2 * (q.velocity * q.velocity) + d1 * q.acceleration,
    ]
}

/// The roof's rigid motion at one instant: `p(t) = c + d + R (p₀ - c)` with the derivatives of
/// `R` and `d`. Evaluate once per instant, then [`RoofKinematics::point`] per point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoofKinematics {
    /// The roof's centre of mass at rest, world, m.
    pub centre: Point3,
    /// `R`, `Ṙ`, `R̈` (zero when derivatives were not asked for).
    pub rotation: [Matrix3; 3],
    /// `d`, `ḋ`, `d̈` (the translation of the centre), m, m/s, m/s².
    pub translation: [Vector3; 3],
}

impl RoofKinematics {
    /// The absolute motion of the roof point at rest position `rest`.
    pub fn point(&self, rest: &Point3) -> PointMotion {
        let [r, rd, rdd] = &self.rotation;
        let [d, dd, ddd] = &self.translation;
        let lever = rest - self.centre;
        PointMotion {
            position: self.centre + d + r * lever,
            velocity: dd + rd * lever,
            acceleration: ddd + rdd * lever,
        }
    }

    /// The rigid transform `world_from_rest`.
    pub fn pose(&self) -> Pose {
        let c = self.centre.coords;
        let rotation = Rotation3::from_matrix_unchecked(self.rotation[0]);
        Pose::new(rotation, c + self.translation[0] - rotation * c)
    }
}

impl BuildingResponse {
    /// Duration of the response, s.
    pub fn duration(&self) -> f64 {
        self.history.duration()
    }

    /// The roof's rigid-body state at time `t` (s, clamped to the simulated interval).
    pub fn roof_state(&self, t: f64) -> RoofState {
        let drift = self.history.interpolate_many(t, self.roof_dofs);
        let f = self.rocking_fraction / self.height;
        let scaled = |q: &DofState, c: f64| DofState {
            displacement: c * q.displacement,
            velocity: c * q.velocity,
            acceleration: c * q.acceleration,
        };
        let tilt = [scaled(&drift[1], -f), scaled(&drift[0], f)];
        // uplift = L (sqrt(|φ|² + φ₀²) - φ₀)
        let (l, p0) = (self.uplift_lever, self.uplift_smoothing);
        let phi = [tilt[0].displacement, tilt[1].displacement];
        let dphi = [tilt[0].velocity, tilt[1].velocity];
        let ddphi = [tilt[0].acceleration, tilt[1].acceleration];
        let s = (phi[0] * phi[0] + phi[1] * phi[1] + p0 * p0).sqrt();
        let grad = [phi[0] / s, phi[1] / s];
        let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
        let gdot = dot(grad, dphi);
        let uplift = DofState {
            displacement: l * (s - p0),
            velocity: l * gdot,
            acceleration: l * (dot(grad, ddphi) + (dot(dphi, dphi) - gdot * gdot) / s),
        };
        RoofState {
            table: self.table.at(t),
            drift,
            tilt,
            uplift,
        }
    }

    /// The roof's rigid motion at time `t`: `R = R_z(θ) R_y(φ_y) R_x(φ_x)`,
    /// `d = table + (u_x, u_y, uplift)`, and (with `derivatives`) their first two time derivatives.
    pub fn roof_kinematics(&self, t: f64, derivatives: bool) -> RoofKinematics {
        let state = self.roof_state(t);
        let [a, ad, add] = elementary_rotation(2, &state.drift[2], derivatives);
        let [b, bd, bdd] = elementary_rotation(1, &state.tilt[1], derivatives);
        let [c, cd, cdd] = elementary_rotation(0, &state.tilt[0], derivatives);
        let bc = b * c;
        let r = a * bc;
        let rotation = if derivatives {
            let rd = ad * bc + a * (bd * c + b * cd);
            let rdd =
                add * bc + a * (bdd * c + b * cdd + (bd * cd) * 2.0) + ad * (bd * c + b * cd) * 2.0;
            [r, rd, rdd]
        } else {
            [r, Matrix3::zeros(), Matrix3::zeros()]
        };
        let g = |f: fn(&DofState) -> f64| {
            Vector3::new(
                f(&state.table[0]) + f(&state.drift[0]),
                f(&state.table[1]) + f(&state.drift[1]),
                f(&state.table[2]) + f(&state.uplift),
            )
        };
        RoofKinematics {
            centre: self.roof_centre,
            rotation,
            translation: [
                g(|q| q.displacement),
                g(|q| q.velocity),
                g(|q| q.acceleration),
            ],
        }
    }

    /// The rigid transform `world_from_rest` of the roof at time `t`: maps a roof point's rest
    /// position (world) to its current position.
    pub fn roof_pose(&self, t: f64) -> Pose {
        self.roof_kinematics(t, false).pose()
    }

    /// The roof's rotation at time `t` (world, relative to rest).
    pub fn roof_rotation_at(&self, t: f64) -> Rotation3<f64> {
        Rotation3::from_matrix_unchecked(self.roof_kinematics(t, false).rotation[0])
    }

    /// The absolute motion at time `t` of the roof point at rest position `rest` (world).
    pub fn roof_point(&self, t: f64, rest: &Point3) -> PointMotion {
        self.roof_kinematics(t, true).point(rest)
    }

    /// The absolute positions at time `t` of roof points at rest positions `rest` (world), without
    /// derivatives (the roof state is evaluated once).
    pub fn roof_positions(&self, t: f64, rest: &[Point3], out: &mut Vec<Point3>) {
        let pose = self.roof_pose(t);
        out.clear();
        out.extend(rest.iter().map(|p| pose.transform_point(p)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed OpenSees references, driven by records the project may copy
    /// (`tests/fixtures/opensees/README.md`).
    const OPENSEES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/opensees");

    /// The project's shared folder, named by `SHAKETRACK_SHARED` (the same opt-in as the
    /// integration tests' `tests/data_support`): `None` after one line naming the test and `what`
    /// it skips. A variable that names no folder panics.
    fn shared(what: &str) -> Option<String> {
        use std::io::Write;
        const VAR: &str = "SHAKETRACK_SHARED";
        match std::env::var(VAR) {
            Ok(dir) if !dir.is_empty() => {
                assert!(
                    std::path::Path::new(&dir).is_dir(),
                    "{VAR}={dir} is not a folder (it must name the project's shared folder)"
                );
                Some(dir)
            }
            _ => {
                let thread = std::thread::current();
                let test = thread.name().unwrap_or("test");
                // Straight to the process's stderr: the harness captures `eprintln!`.
                let _ = writeln!(
                    std::io::stderr(),
                    "skipped: {test}: needs {VAR}=<path to the shared folder> ({what})"
                );
                None
            }
        }
    }

    /// (time, ground acceleration in g, OpenSees roof displacement relative to the ground, the
    /// reference's NumPy Newmark solution started from equilibrium).
    fn read_opensees(path: &str) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let (mut t, mut ag, mut roof, mut numpy) = (vec![], vec![], vec![], vec![]);
        for line in text.lines() {
            if line.starts_with('#') || line.starts_with("time_s") || line.trim().is_empty() {
                continue;
            }
            let f: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
            t.push(f[0]);
            ag.push(f[1]);
            roof.push(f[2]);
            numpy.push(f[3]);
        }
        (t, ag, roof, numpy)
    }

    fn opensees_json(path: &str) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    /// The reduced model (one X DoF per floor) against the committed OpenSees roof responses (El
    /// Centro 180, Corralitos 000).
    #[test]
    fn shear_chain_matches_opensees_roof_responses() {
        check_shear_chain_against_opensees(
            OPENSEES,
            &[
                (
                    "CLS000",
                    "opensees_roof_CLS000.csv",
                    "opensees_model_params_CLS000.json",
                ),
                (
                    "ELC180",
                    "opensees_roof_ELC180.csv",
                    "opensees_model_params_ELC180.json",
                ),
            ],
        );
    }

    /// The same against the OpenSees responses to the records that may not be copied.
    #[test]
    fn shear_chain_matches_the_shared_opensees_roof_responses() {
        let Some(shared) = shared(
            "OpenSees references driven by records marked \"no\" in shared/ground_motions: \
             Ferndale 2022 Fortuna 180 and 90, Arleta 360, Cape Mendocino Fortuna 090",
        ) else {
            return;
        };
        check_shear_chain_against_opensees(
            &format!("{shared}/reference/opensees"),
            &[
                ("FER180", "opensees_roof.csv", "opensees_model_params.json"),
                (
                    "ARL360",
                    "other/opensees_roof_ARL360.csv",
                    "other/opensees_model_params_ARL360.json",
                ),
                (
                    "CE89486_ch2_090",
                    "other/opensees_roof_CE89486_ch2_090.csv",
                    "other/opensees_model_params_CE89486_ch2_090.json",
                ),
                (
                    "FOR090",
                    "other/opensees_roof_FOR090.csv",
                    "other/opensees_model_params_FOR090.json",
                ),
            ],
        );
    }

    /// Periods, the roof response from zero acceleration against OpenSees and from equilibrium
    /// against the NumPy solution, for each `(tag, csv, json)` in `dir`.
    fn check_shear_chain_against_opensees(dir: &str, cases: &[(&str, &str, &str)]) {
        for &(tag, csv, json) in cases {
            let p = opensees_json(&format!("{dir}/{json}"));
            let n = p["n_story"].as_u64().unwrap() as usize;
            let m = p["floor_mass_kg"].as_f64().unwrap();
            let k = p["story_stiffness_N_per_m"].as_f64().unwrap();
            let zeta = p["zeta_target"].as_f64().unwrap();
            let dt = p["dt_s"].as_f64().unwrap();
            let model = LinearModel::shear_chain(
                &vec![m; n],
                &vec![k; n],
                &Damping::Rayleigh {
                    ratio: zeta,
                    modes: (1, 3),
                },
            )
            .unwrap();
            // Our periods against OpenSees' eigen analysis.
            let modes = model.modes().unwrap();
            for (i, tp) in p["periods_s"].as_array().unwrap().iter().enumerate() {
                let tp = tp.as_f64().unwrap();
                assert!(
                    (modes.periods[i] - tp).abs() < 1e-9 * tp,
                    "{tag} period {i}"
                );
            }
            let (t, ag_g, roof_ref, numpy_ref) = read_opensees(&format!("{dir}/{csv}"));
            assert!((t[1] - t[0] - dt).abs() < 1e-9);
            let ag: Vec<f64> = ag_g.iter().map(|a| a * STANDARD_GRAVITY).collect();
            let opts = NewmarkOptions {
                initial_acceleration: InitialAcceleration::Zero,
                ..NewmarkOptions::default()
            };
            let h = model.integrate(dt, &ag, &[], &opts).unwrap();
            let roof = h.displacement_series(n - 1);
            assert_eq!(roof.len(), roof_ref.len());
            let peak = |x: &[f64]| x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let (pk, pk_ref) = (peak(&roof), peak(&roof_ref));
            let rms = (roof
                .iter()
                .zip(&roof_ref)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                / roof.len() as f64)
                .sqrt();
            let peak_err = (pk - pk_ref) / pk_ref * 100.0;
            let rms_pct = rms / pk_ref * 100.0;
            eprintln!(
                "{tag}: peak {pk:.7} m vs OpenSees {pk_ref:.7} m ({peak_err:+.2e} %), RMS diff {rms:.3e} m = {rms_pct:.2e} % of peak"
            );
            assert!(peak_err.abs() < 1.0, "{tag}: peak error {peak_err} %");
            assert!(rms_pct < 0.5, "{tag}: RMS difference {rms_pct} % of peak");
            // Far tighter in fact: the CSV's 7 significant digits are the limit.
            assert!(rms < 2e-8, "{tag}: RMS difference {rms} m");
            // The other convention (start in equilibrium with the first ground sample) against
            // the reference's NumPy solution, which uses it.
            let eq = model
                .integrate(dt, &ag, &[], &NewmarkOptions::default())
                .unwrap();
            let d = eq
                .displacement_series(n - 1)
                .iter()
                .zip(&numpy_ref)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                d < 2e-7,
                "{tag}: equilibrium start vs NumPy reference {d:e} m"
            );
            let json_peak = p["peak_roof_rel_disp_m"].as_f64().unwrap();
            assert!((pk_ref - json_peak).abs() < 1e-6 * json_peak);
        }
    }

    /// Undamped SDOF under a constant ground acceleration: u = -a/ω² (1 - cos ω t).
    #[test]
    fn sdof_step_response_is_analytic() {
        let (m, k): (f64, f64) = (1000.0, 4.0e5);
        let w = (k / m).sqrt();
        let model = LinearModel::shear_chain(&[m], &[k], &Damping::Modal { ratio: 0.0 }).unwrap();
        let dt = 1e-3;
        let ag = vec![2.0; 5001];
        let h = model
            .integrate(dt, &ag, &[], &NewmarkOptions::default())
            .unwrap();
        let (mut worst, mut worst_discrete) = (0.0f64, 0.0f64);
        // The average-acceleration rule reproduces the free oscillation exactly at the discrete
        // frequency ω̃ with ω̃ dt = 2 atan(ω dt / 2) (period elongation ≈ (ω dt)²/12).
        let w_discrete = 2.0 * (w * dt / 2.0).atan() / dt;
        for i in 0..h.len() {
            let t = h.time(i);
            let exact = -2.0 / (w * w) * (1.0 - (w * t).cos());
            let discrete = -2.0 / (w * w) * (1.0 - (w_discrete * t).cos());
            worst = worst.max((h.displacement[i] - exact).abs());
            worst_discrete = worst_discrete.max((h.displacement[i] - discrete).abs());
        }
        assert!(
            worst_discrete < 1e-12,
            "discrete solution off by {worst_discrete}"
        );
        // Against the continuous solution: phase error ω t (ω dt)²/12 = 3.3e-3 rad at 5 s on an
        // amplitude of 5e-3 m, i.e. 1.67e-5 m.
        assert!(worst < 1.7e-5, "worst {worst}");
        // Energy: the average-acceleration rule adds no numerical damping.
        let last = h.len() - 1;
        let e = 0.5 * k * (h.displacement[last] + 2.0 / (w * w)).powi(2)
            + 0.5 * m * h.velocity[last].powi(2);
        let e0 = 0.5 * k * (2.0 / (w * w)).powi(2);
        assert!((e / e0 - 1.0).abs() < 1e-9, "energy ratio {}", e / e0);
    }

    #[test]
    fn building_periods_hit_targets_and_modes_are_orthogonal() {
        let b = Building::new(BuildingParams::default()).unwrap();
        let targets = b.params.target_periods;
        for (i, target) in targets.iter().enumerate() {
            assert!(
                (b.modes.periods[i] - target).abs() < 1e-9,
                "mode {} period {} vs {target}",
                i + 1,
                b.modes.periods[i],
            );
        }
        // Mode characters: X, Y, torsion dominant in that order.
        for (mode, dir) in [(0, 0), (1, 1), (2, 2)] {
            let f = b.mode_direction_fractions(mode);
            assert!(f[dir] > 0.9, "mode {} fractions {f:?}", mode + 1);
            // Eccentricity couples: the mode is not purely one direction.
            assert!(f[dir] < 1.0 - 1e-6, "mode {} uncoupled {f:?}", mode + 1);
        }
        let n = b.model.ndof();
        let phi = &b.modes.shapes;
        let m = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(b.model.mass.clone()));
        let gm = phi.transpose() * &m * phi;
        let gk = phi.transpose() * &b.model.stiffness * phi;
        for i in 0..n {
            for j in 0..n {
                let id = if i == j { 1.0 } else { 0.0 };
                assert!(
                    (gm[(i, j)] - id).abs() < 1e-9,
                    "ΦᵀMΦ[{i},{j}] = {}",
                    gm[(i, j)]
                );
                let w2 = if i == j {
                    b.modes.omegas[i].powi(2)
                } else {
                    0.0
                };
                assert!(
                    (gk[(i, j)] - w2).abs() < 1e-9 * b.modes.omegas[n - 1].powi(2),
                    "ΦᵀKΦ[{i},{j}]"
                );
            }
        }
        // Rayleigh: 3 % at the anchor modes 1 and 3, less in between.
        let gc = phi.transpose() * &b.model.damping * phi;
        let zeta = |i: usize| gc[(i, i)] / (2.0 * b.modes.omegas[i]);
        assert!((zeta(0) - 0.03).abs() < 1e-12);
        assert!((zeta(2) - 0.03).abs() < 1e-12);
        assert!(zeta(1) < 0.03);
        // Masses and inertia as documented.
        assert_eq!(b.model.mass[0], 60.0e3);
        let j = 60.0e3 * (10.52f64.powi(2) + 10.46f64.powi(2)) / 12.0;
        assert!((b.model.mass[2] - j).abs() < 1e-6);
        eprintln!(
            "periods {:?}\nstorey k_x {:.6e} N/m, k_y {:.6e} N/m, k_θ {:.6e} N m/rad, J {:.6e} kg m², {} Newton steps",
            &b.modes.periods[..6],
            b.storey_stiffness[0][0],
            b.storey_stiffness[0][1],
            b.storey_stiffness[0][2],
            b.polar_inertia[0],
            b.tuning_iterations
        );
        for mode in 0..3 {
            eprintln!(
                "mode {} x/y/θ fractions {:?}",
                mode + 1,
                b.mode_direction_fractions(mode)
            );
        }
    }

    #[test]
    fn tuning_is_exact_for_a_tapered_profile_and_large_eccentricity() {
        let params = BuildingParams {
            stiffness_profile: vec![1.6, 1.4, 1.2, 1.0, 0.8, 0.6],
            floor_masses: vec![70e3, 65e3, 65e3, 65e3, 65e3, 50e3],
            eccentricity: [0.8, -0.5],
            ..BuildingParams::default()
        };
        let b = Building::new(params).unwrap();
        for i in 0..3 {
            assert!((b.modes.periods[i] - b.params.target_periods[i]).abs() < 1e-9);
        }
        // Periods out of order cannot be tuned.
        let bad = BuildingParams {
            target_periods: [0.9, 1.0, 0.7],
            ..BuildingParams::default()
        };
        assert!(matches!(
            Building::new(bad),
            Err(BuildingError::TuningFailed { .. })
        ));
    }

    /// A smooth bidirectional table acceleration (m/s²) sampled at `dt` for `duration` s.
    fn smooth_table(dt: f64, duration: f64) -> TableMotion {
        let n = (duration / dt).round() as usize + 1;
        let f = |t: f64, phase: f64| {
            let env = (std::f64::consts::PI * t / duration).sin().powi(2);
            env * (3.0 * (5.1 * t + phase).sin()
                + 2.0 * (8.3 * t + 2.0 * phase).sin()
                + 1.5 * (17.0 * t).cos())
        };
        let ax: Vec<f64> = (0..n).map(|i| f(i as f64 * dt, 0.0)).collect();
        let ay: Vec<f64> = (0..n).map(|i| f(i as f64 * dt, 1.0)).collect();
        let az: Vec<f64> = (0..n).map(|i| 0.3 * f(i as f64 * dt, 2.0)).collect();
        TableMotion::from_acceleration(dt, [&ax, &ay, &az]).unwrap()
    }

    /// Halving the step from the recommended 1/1024 s changes the roof response by < 1e-4 of peak.
    #[test]
    fn integration_converges_at_the_recommended_step() {
        let b = Building::new(BuildingParams::default()).unwrap();
        let duration = 20.0;
        let mut roofs = vec![];
        for div in [1usize, 2, 4] {
            let dt = RECOMMENDED_STEP * 2.0 / div as f64;
            let r = b
                .simulate(&smooth_table(dt, duration), &NewmarkOptions::default())
                .unwrap();
            // Sample on the coarse grid.
            let coarse: Vec<[f64; 3]> = (0..=(duration / (2.0 * RECOMMENDED_STEP)) as usize)
                .map(|i| {
                    let k = i * div;
                    let d = r.history.displacement_at(k);
                    [d[15], d[16], d[17]]
                })
                .collect();
            roofs.push(coarse);
        }
        let peak: f64 = roofs[2]
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = |a: &[[f64; 3]], b: &[[f64; 3]], c: usize| {
            a.iter()
                .zip(b)
                .fold(0.0f64, |m, (x, y)| m.max((x[c] - y[c]).abs()))
        };
        for c in 0..3 {
            let scale = roofs[2].iter().fold(0.0f64, |m, v| m.max(v[c].abs()));
            let d1 = diff(&roofs[0], &roofs[1], c); // 1/512 vs 1/1024
            let d2 = diff(&roofs[1], &roofs[2], c); // 1/1024 vs 1/2048
            eprintln!(
                "roof dof {c}: peak {scale:.4e}; |1/512 - 1/1024| = {:.3e} of peak, |1/1024 - 1/2048| = {:.3e} of peak, ratio {:.2}",
                d1 / scale,
                d2 / scale,
                d1 / d2
            );
            assert!(d2 / scale < 1e-4, "dof {c}: {}", d2 / scale);
            // Second order: halving the step divides the change by about four.
            assert!((d1 / d2 - 4.0).abs() < 0.5, "dof {c}: ratio {}", d1 / d2);
        }
        assert!(peak > 0.01);
    }

    #[test]
    fn roof_points_move_rigidly_and_derivatives_are_consistent() {
        let b = Building::new(BuildingParams {
            rocking_fraction: 0.4,
            ..BuildingParams::default()
        })
        .unwrap();
        let r = b
            .simulate(
                &smooth_table(RECOMMENDED_STEP, 10.0),
                &NewmarkOptions::default(),
            )
            .unwrap();
        let p = [
            Point3::new(5.0, 5.0, 20.73),
            Point3::new(-5.1, 4.9, 20.73),
            Point3::new(-5.0, -5.2, 21.5),
        ];
        let mut max_uplift = 0.0f64;
        let mut max_tilt = 0.0f64;
        for k in 0..200 {
            let t = 0.5 + k as f64 * 0.04321;
            let m: Vec<PointMotion> = p.iter().map(|q| r.roof_point(t, q)).collect();
            for i in 0..3 {
                for j in 0..i {
                    let d0 = (p[i] - p[j]).norm();
                    let d1 = (m[i].position - m[j].position).norm();
                    assert!((d0 - d1).abs() < 1e-12, "rigidity {d0} {d1}");
                }
            }
            // Pose agrees with the point evaluation.
            let pose = r.roof_pose(t);
            assert!((pose.transform_point(&p[0]) - m[0].position).norm() < 1e-12);
            // Central differences (Hermite is C¹; compare well inside a step).
            let e = 1e-6;
            for q in &p {
                let a = r.roof_point(t - e, q);
                let c = r.roof_point(t + e, q);
                let v_fd = (c.position - a.position) / (2.0 * e);
                let v = r.roof_point(t, q).velocity;
                assert!(
                    (v_fd - v).norm() < 1e-5 * (1.0 + v.norm()),
                    "velocity {v_fd} {v}"
                );
            }
            let s = r.roof_state(t);
            max_uplift = max_uplift.max(s.uplift.displacement);
            max_tilt = max_tilt.max(
                s.tilt[0]
                    .displacement
                    .abs()
                    .max(s.tilt[1].displacement.abs()),
            );
        }
        // Acceleration of a point = table + drift + rotation terms; check against the numerical
        // second derivative of position on the step grid average (Hermite's second derivative is
        // the step-average acceleration, which the linear interpolation matches at mid-step).
        let q = p[1];
        for k in 1000..1010 {
            let h = r.history.dt;
            let t = (k as f64 + 0.5) * h;
            let e = 0.25 * h;
            let a_fd = (r.roof_point(t + e, &q).position.coords
                - 2.0 * r.roof_point(t, &q).position.coords
                + r.roof_point(t - e, &q).position.coords)
                / (e * e);
            let a = r.roof_point(t, &q).acceleration;
            assert!(
                (a_fd - a).norm() < 1e-4 * (1.0 + a.norm()),
                "acceleration {a_fd} {a}"
            );
        }
        assert!(max_uplift > 0.0 && max_tilt > 0.0);
        // Uplift = L (√(φ²+φ₀²) − φ₀) ≤ L |φ|√2.
        assert!(max_uplift <= 1.5 * max_tilt * 2f64.sqrt() + 1e-12);
    }

    #[test]
    fn roof_point_without_rocking_is_table_plus_translation_plus_twist() {
        let b = Building::new(BuildingParams {
            rocking_fraction: 0.0,
            ..BuildingParams::default()
        })
        .unwrap();
        let r = b
            .simulate(
                &smooth_table(RECOMMENDED_STEP, 6.0),
                &NewmarkOptions::default(),
            )
            .unwrap();
        let k = 3000;
        let t = r.history.time(k);
        let d = r.history.displacement_at(k);
        let (ux, uy, th) = (d[15], d[16], d[17]);
        let q = Point3::new(4.0, -3.0, 20.73);
        let m = r.roof_point(t, &q);
        let tab = [
            r.table.displacement[0][k],
            r.table.displacement[1][k],
            r.table.displacement[2][k],
        ];
        let expected = Point3::new(
            q.x + tab[0] + ux + (th.cos() - 1.0) * q.x - th.sin() * q.y,
            q.y + tab[1] + uy + th.sin() * q.x + (th.cos() - 1.0) * q.y,
            q.z + tab[2],
        );
        assert!(
            (m.position - expected).norm() < 1e-12,
            "{} vs {}",
            m.position,
            expected
        );
        assert!(
            th.abs() > 1e-6,
            "torsion is excited by the eccentricity: θ = {th}"
        );
        // At a step, the acceleration is the table's plus the relative one (+ centripetal).
        let a = r.history.acceleration[k * 18 + 15] + r.table.acceleration[0][k];
        let v_th = r.history.velocity[k * 18 + 17];
        let a_th = r.history.acceleration[k * 18 + 17];
        let lever = Vector3::new(q.x, q.y, 0.0);
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), th) * lever;
        let ax = a + (-a_th * rot.y - v_th * v_th * rot.x);
        assert!(
            (m.acceleration.x - ax).abs() < 1e-10,
            "{} {}",
            m.acceleration.x,
            ax
        );
        assert!((m.acceleration.z - r.table.acceleration[2][k]).abs() < 1e-12);
    }

    #[test]
    fn table_motion_integrates_constant_acceleration_exactly_and_rejects_bad_input() {
        let a = vec![1.5; 101];
        let t = TableMotion::from_acceleration(0.01, [&a, &[], &[]]).unwrap();
        assert!((t.displacement[0][100] - 0.5 * 1.5 * 1.0).abs() < 1e-12);
        assert!((t.velocity[0][100] - 1.5).abs() < 1e-12);
        let s = t.at(0.555);
        assert!((s[0].displacement - 0.5 * 1.5 * 0.555f64.powi(2)).abs() < 1e-12);
        assert_eq!(s[1].displacement, 0.0);
        let mut bad = a.clone();
        bad[7] = f64::NAN;
        assert!(matches!(
            TableMotion::from_acceleration(0.01, [&bad, &[], &[]]),
            Err(BuildingError::NonFiniteInput {
                what: "table acceleration X",
                index: 7,
                ..
            })
        ));
        let m = LinearModel::shear_chain(&[1.0, 1.0], &[1.0], &Damping::default());
        assert!(matches!(m, Err(BuildingError::WrongLength { .. })));
        let m = LinearModel::shear_chain(
            &[1.0, 1.0],
            &[1.0, 1.0],
            &Damping::Rayleigh {
                ratio: 0.05,
                modes: (1, 3),
            },
        );
        assert!(matches!(
            m,
            Err(BuildingError::BadDampingModes { modes: 2, .. })
        ));
    }

    #[test]
    fn position_only_pose_matches_full_kinematics_and_modal_damping_is_uniform() {
        let b = Building::new(BuildingParams::default()).unwrap();
        let r = b
            .simulate(
                &smooth_table(RECOMMENDED_STEP, 4.0),
                &NewmarkOptions::default(),
            )
            .unwrap();
        let pts = [Point3::new(5.2, -5.1, 20.73), Point3::new(-3.0, 2.0, 20.0)];
        let mut out = vec![];
        for k in 0..50 {
            let t = 0.077 * k as f64;
            r.roof_positions(t, &pts, &mut out);
            for (p, q) in pts.iter().zip(&out) {
                assert!((r.roof_point(t, p).position - q).norm() < 1e-13);
            }
        }
        let modal = Building::new(BuildingParams {
            damping: Damping::Modal { ratio: 0.03 },
            ..BuildingParams::default()
        })
        .unwrap();
        let phi = &modal.modes.shapes;
        let gc = phi.transpose() * &modal.model.damping * phi;
        for i in 0..modal.model.ndof() {
            let zeta = gc[(i, i)] / (2.0 * modal.modes.omegas[i]);
            assert!((zeta - 0.03).abs() < 1e-9, "mode {}: {zeta}", i + 1);
            for j in 0..i {
                assert!(gc[(i, j)].abs() < 1e-6 * gc[(i, i)].abs());
            }
        }
    }

    /// Ferndale 2022 (CSMIP 89486, the record of MID 12 and 15) scaled to Table 1's X and Y peak
    /// input accelerations, against Table 2 (peak absolute roof acceleration; the linear model's
    /// relative roof displacement, which excludes the table's stroke). Same order of magnitude is
    /// all a linear 3 %-damped model of a rocking-wall building can promise.
    #[test]
    fn ferndale_scaled_to_table_1_is_of_the_order_of_table_2() {
        let Some(shared) = shared(
            "the Ferndale 2022 Fortuna record, marked \"no\" in shared/ground_motions, as its \
             OpenSees references embed it",
        ) else {
            return;
        };
        let dir = format!("{shared}/reference/opensees");
        let (_, x_g, _, _) = read_opensees(&format!("{dir}/opensees_roof.csv"));
        let (_, y_g, _, _) =
            read_opensees(&format!("{dir}/other/opensees_roof_CE89486_ch2_090.csv"));
        let peak = |x: &[f64]| x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let b = Building::new(BuildingParams::default()).unwrap();
        // MID, PIA X, PIA Y (g); Table 2: roof acceleration X, Y (g), displacement X, Y (cm).
        for (mid, pia, table2) in [
            (12, [0.38, 0.41], [0.74, 0.83, 20.84, 15.99]),
            (15, [0.59, 0.63], [0.91, 1.11, 29.16, 24.19]),
        ] {
            let sx = pia[0] / peak(&x_g) * STANDARD_GRAVITY;
            let sy = pia[1] / peak(&y_g) * STANDARD_GRAVITY;
            let ax: Vec<f64> = x_g.iter().map(|a| a * sx).collect();
            let ay: Vec<f64> = y_g.iter().map(|a| a * sy).collect();
            let table = TableMotion::from_acceleration(0.01, [&ax, &ay, &[]]).unwrap();
            let opts = NewmarkOptions {
                substeps: 10,
                ..NewmarkOptions::default()
            };
            let r = b.simulate(&table, &opts).unwrap();
            let c = r.roof_centre;
            let (mut acc, mut rel) = ([0.0f64; 2], [0.0f64; 2]);
            for i in 0..r.history.len() {
                let t = r.history.time(i);
                let m = r.roof_point(t, &c);
                let d = r.history.displacement_at(i);
                for a in 0..2 {
                    acc[a] = acc[a].max(m.acceleration[a].abs() / STANDARD_GRAVITY);
                    rel[a] = rel[a].max(d[15 + a].abs() * 100.0);
                }
            }
            eprintln!(
                "MID {mid}: roof acceleration X {:.2} g (Table 2: {}), Y {:.2} g ({}); relative roof displacement X {:.1} cm, Y {:.1} cm (Table 2 absolute: {}, {})",
                acc[0], table2[0], acc[1], table2[1], rel[0], rel[1], table2[2], table2[3]
            );
            for a in 0..2 {
                let ratio = acc[a] / table2[a];
                assert!(
                    (0.33..3.0).contains(&ratio),
                    "MID {mid} axis {a}: acceleration ratio {ratio}"
                );
                let ratio = rel[a] / table2[2 + a];
                assert!(
                    (0.2..3.0).contains(&ratio),
                    "MID {mid} axis {a}: displacement ratio {ratio}"
                );
            }
        }
    }
}
