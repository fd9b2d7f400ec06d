//! The per-pair kinematics record: geometry and relative motion at a contact, computed once per pair per
//! step and shared by every sub-law.
//!
//! Conventions (docs/MODEL.md, "Forces"): the normal `n` points from body j (or the wall) to body i; the gap
//! is `h = |x_i − x_j| − (R_i + R_j)` (for a wall: distance of the centre from the plane minus `R_i`),
//! negative in overlap. Velocities come in two flavours, because the integrator is second order for
//! velocity-dependent forces (see `engine::world`):
//!
//! - the *predicted end-of-step* velocities feed the normal dashpot (`gap_rate_m_s`): second order for
//!   damped normal motion,
//! - the *mid-step* velocities give the displacement increment over the step (`tangential_increment_m`),
//!   which is exactly the relative displacement of the contact points between the two position updates,
//!   and feed the tangential dashpot (`tangential_velocity_m_s`). A particle with many contacts sums their
//!   tangential dashpots on its rotation (twelve 0.6 mm contacts at the paper's γ_t give a damping rate of
//!   about 1/Δt); evaluated at the mid-step velocity this stays stable up to twice the rate that the
//!   predicted velocity allows (see `physics::stability`).
//!
//! The contact point sits at `arm_i_m = R_i − δ/2` from centre i and `arm_j_m = R_j − δ/2` from centre j
//! (δ the overlap, `arm_i + arm_j` = centre distance), so pair forces conserve angular momentum. For a wall,
//! the contact point is on the plane: `arm_i = R_i − δ`.

use nalgebra::Vector3;

/// The state of one body that a contact needs: position, radius, and velocities at the two instants the
/// scheme uses. A wall is `BodyMotion::at_rest`.
#[derive(Clone, Copy, Debug)]
pub struct BodyMotion {
    /// Centre position \[m\].
    pub pos_m: Vector3<f64>,
    /// Radius \[m\].
    pub radius_m: f64,
    /// Predicted end-of-step velocity [m/s].
    pub vel_m_s: Vector3<f64>,
    /// Predicted end-of-step angular velocity [rad/s].
    pub omega_rad_s: Vector3<f64>,
    /// Mid-step velocity [m/s].
    pub vel_half_m_s: Vector3<f64>,
    /// Mid-step angular velocity [rad/s].
    pub omega_half_rad_s: Vector3<f64>,
}

/// Geometry and relative motion of body i with respect to body j (or a wall) at their contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairKinematics {
    /// Unit normal from j (or the wall) to i.
    pub normal: Vector3<f64>,
    /// Centre-to-centre distance \[m\] (for a wall: centre-to-plane distance).
    pub distance_m: f64,
    /// Surface gap `h` \[m\]; negative in overlap.
    pub gap_m: f64,
    /// `dh/dt` [m/s] at the predicted end-of-step velocities; positive when the bodies separate.
    pub gap_rate_m_s: f64,
    /// Tangential velocity of i relative to j at the contact point [m/s] (mid-step).
    pub tangential_velocity_m_s: Vector3<f64>,
    /// Tangential displacement of i relative to j at the contact point over this step \[m\].
    pub tangential_increment_m: Vector3<f64>,
    /// Distance from centre i to the contact point \[m\].
    pub arm_i_m: f64,
    /// Distance from centre j to the contact point \[m\] (0 for a wall).
    pub arm_j_m: f64,
}

/// Relative velocity of the contact points, `v_i + ω_i × (−a_i n) − (v_j + ω_j × (a_j n))`.
#[inline]
fn contact_point_velocity(
    n: &Vector3<f64>,
    vi: &Vector3<f64>,
    wi: &Vector3<f64>,
    arm_i: f64,
    vj: &Vector3<f64>,
    wj: &Vector3<f64>,
    arm_j: f64,
) -> Vector3<f64> {
    vi - vj - (wi * arm_i + wj * arm_j).cross(n)
}

#[inline]
fn tangential_part(v: Vector3<f64>, n: &Vector3<f64>) -> Vector3<f64> {
    v - n * v.dot(n)
}

impl PairKinematics {
    /// Centre distance and gap of two spheres, the cheap test done for every listed pair every step.
    /// Returns `(x_i − x_j, distance, gap)`.
    #[inline]
    pub fn sphere_sphere_gap(
        xi: &Vector3<f64>,
        xj: &Vector3<f64>,
        ri: f64,
        rj: f64,
    ) -> (Vector3<f64>, f64, f64) {
        let d = xi - xj;
        let dist = d.norm();
        (d, dist, dist - (ri + rj))
    }

    /// Full kinematics of sphere i against sphere j. `dt_s` scales the mid-step velocity into the
    /// tangential increment. Coincident centres (distance 0) get an arbitrary but fixed normal `+z`.
    #[inline]
    pub fn sphere_sphere(i: &BodyMotion, j: &BodyMotion, dt_s: f64) -> Self {
        let gap = Self::sphere_sphere_gap(&i.pos_m, &j.pos_m, i.radius_m, j.radius_m);
        Self::sphere_sphere_at(gap, i, j, dt_s)
    }

    /// [`PairKinematics::sphere_sphere`] from the separation `(x_i − x_j, distance, gap)` that
    /// [`PairKinematics::sphere_sphere_gap`] gave (the same operations, none of them twice).
    #[inline(always)]
    pub fn sphere_sphere_at(
        (d, dist, gap): (Vector3<f64>, f64, f64),
        i: &BodyMotion,
        j: &BodyMotion,
        dt_s: f64,
    ) -> Self {
        let n = if dist > 0.0 { d / dist } else { Vector3::z() };
        let overlap = (-gap).max(0.0);
        let arm_i = i.radius_m - 0.5 * overlap;
        let arm_j = j.radius_m - 0.5 * overlap;
        let v_end = contact_point_velocity(
            &n,
            &i.vel_m_s,
            &i.omega_rad_s,
            arm_i,
            &j.vel_m_s,
            &j.omega_rad_s,
            arm_j,
        );
        let v_mid = contact_point_velocity(
            &n,
            &i.vel_half_m_s,
            &i.omega_half_rad_s,
            arm_i,
            &j.vel_half_m_s,
            &j.omega_half_rad_s,
            arm_j,
        );
        PairKinematics {
            normal: n,
            distance_m: dist,
            gap_m: gap,
            gap_rate_m_s: v_end.dot(&n),
            tangential_velocity_m_s: tangential_part(v_mid, &n),
            tangential_increment_m: tangential_part(v_mid, &n) * dt_s,
            arm_i_m: arm_i,
            arm_j_m: arm_j,
        }
    }

    /// Full kinematics of sphere i against a fixed plane through `point_m` with unit normal `normal`
    /// (pointing to the side where the sphere is).
    #[inline]
    pub fn sphere_plane(
        i: &BodyMotion,
        point_m: &Vector3<f64>,
        normal: &Vector3<f64>,
        dt_s: f64,
    ) -> Self {
        let dist = (i.pos_m - point_m).dot(normal);
        let gap = dist - i.radius_m;
        let overlap = (-gap).max(0.0);
        let arm_i = i.radius_m - overlap;
        let zero = Vector3::zeros();
        let v_end =
            contact_point_velocity(normal, &i.vel_m_s, &i.omega_rad_s, arm_i, &zero, &zero, 0.0);
        let v_mid = contact_point_velocity(
            normal,
            &i.vel_half_m_s,
            &i.omega_half_rad_s,
            arm_i,
            &zero,
            &zero,
            0.0,
        );
        PairKinematics {
            normal: *normal,
            distance_m: dist,
            gap_m: gap,
            gap_rate_m_s: v_end.dot(normal),
            tangential_velocity_m_s: tangential_part(v_mid, normal),
            tangential_increment_m: tangential_part(v_mid, normal) * dt_s,
            arm_i_m: arm_i,
            arm_j_m: 0.0,
        }
    }

    /// Overlap δ = max(−h, 0) \[m\].
    #[inline]
    pub fn overlap_m(&self) -> f64 {
        (-self.gap_m).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(pos: Vector3<f64>, r: f64) -> BodyMotion {
        BodyMotion {
            pos_m: pos,
            radius_m: r,
            vel_m_s: Vector3::zeros(),
            omega_rad_s: Vector3::zeros(),
            vel_half_m_s: Vector3::zeros(),
            omega_half_rad_s: Vector3::zeros(),
        }
    }

    #[test]
    fn arms_add_up_to_the_centre_distance() {
        let a = still(Vector3::new(0.0, 0.0, 0.0), 1.0);
        let b = still(Vector3::new(1.9, 0.0, 0.0), 1.0);
        let k = PairKinematics::sphere_sphere(&a, &b, 1e-3);
        assert!((k.arm_i_m + k.arm_j_m - k.distance_m).abs() < 1e-15);
        assert_eq!(k.normal, Vector3::new(-1.0, 0.0, 0.0));
        assert!((k.gap_m + 0.1).abs() < 1e-15);
    }

    #[test]
    fn rolling_without_slip_has_no_tangential_velocity() {
        // A sphere of radius 1 rolling in +x on the plane z = 0: v = ω × (R n) with n = +z, ω along +y.
        let mut s = still(Vector3::new(0.0, 0.0, 1.0), 1.0);
        s.vel_m_s = Vector3::new(2.0, 0.0, 0.0);
        s.omega_rad_s = Vector3::new(0.0, 2.0, 0.0);
        s.vel_half_m_s = s.vel_m_s;
        s.omega_half_rad_s = s.omega_rad_s;
        let k = PairKinematics::sphere_plane(&s, &Vector3::zeros(), &Vector3::z(), 1e-3);
        assert!(k.tangential_velocity_m_s.norm() < 1e-15);
        assert!(k.tangential_increment_m.norm() < 1e-18);
    }
}
